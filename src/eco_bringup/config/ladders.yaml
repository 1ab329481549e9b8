# Disturbance ladders: the one definition of every named disturbance step. Each step is a
# set of card overrides (dotted paths, as in a campaign test). eco-sweep --disturbance STEP,
# a campaign's `disturbance:` and a campaign test's `disturbance:` all read this file
# (eco_bringup.ladders). docs/METHOD.md "Disturbance ladders" gives the calibration.
#
# bench: the original robustness ladder (docs/packages/eco_bringup.md). On top of the
# vehicle model's own powertrain lag 0.25 s and dead time 0.05 s, one error source grows
# per step: dead time, lag, a weak actuator gain (under-calibrated pedal map), sensor noise
# of a wheel-speed estimate (0.02-0.1 m/s) and an IMU (0.05-0.2 m/s²), and in the heavy
# step an acceleration bias and a 1 % grade the tracker does not know about. Position RMSE
# 0.03-0.4 m: gentle against the reference vehicle.
bench:
  light:
    vehicle.disturbance.actuator_delay_s: 0.1
    vehicle.disturbance.speed_noise: 0.02
    vehicle.disturbance.accel_noise: 0.05
  medium:
    vehicle.disturbance.actuator_delay_s: 0.2
    vehicle.disturbance.actuator_lag_s: 0.3
    vehicle.disturbance.gain_error: -0.05
    vehicle.disturbance.speed_noise: 0.05
    vehicle.disturbance.accel_noise: 0.1
  heavy:
    vehicle.disturbance.actuator_delay_s: 0.3
    vehicle.disturbance.actuator_lag_s: 0.6
    vehicle.disturbance.gain_error: -0.10
    vehicle.disturbance.speed_noise: 0.1
    vehicle.disturbance.accel_noise: 0.2
    vehicle.disturbance.accel_bias: -0.05
    vehicle.disturbance.grade_pct: 1.0

# paper-vehicle: calibrated so that the optimization planner's position RMSE spans the
# reference vehicle's 0.7-2.5 m (docs/METHOD.md "Disturbance ladders": measured 1.2, 1.9,
# 2.2 m, seed 1). Each step widens the planner's continuity tolerance to 5 m / 3 m/s: with
# the default 1 m a plan restarts from the measured state whenever the vehicle falls 1 m
# behind, which caps RMSE near 0.4 m whatever the disturbance (measured: 0.42, 0.37, 0.32 m
# for growing steps). The disturbances: dead time, extra actuator lag, a weak actuator gain
# (pedal-map mismatch), an unmodelled uphill grade, speed and IMU noise, an IMU bias.
paper-vehicle:
  paper-vehicle-1:
    planner.params.continuity.max_position_error: 5.0
    planner.params.continuity.max_speed_error: 3.0
    vehicle.disturbance.actuator_delay_s: 0.3
    vehicle.disturbance.actuator_lag_s: 0.6
    vehicle.disturbance.gain_error: -0.10
    vehicle.disturbance.grade_pct: 1.0
    vehicle.disturbance.speed_noise: 0.1
    vehicle.disturbance.accel_noise: 0.2
    vehicle.disturbance.accel_bias: -0.05
  paper-vehicle-2:
    planner.params.continuity.max_position_error: 5.0
    planner.params.continuity.max_speed_error: 3.0
    vehicle.disturbance.actuator_delay_s: 0.6
    vehicle.disturbance.actuator_lag_s: 1.0
    vehicle.disturbance.gain_error: -0.20
    vehicle.disturbance.grade_pct: 2.0
    vehicle.disturbance.speed_noise: 0.1
    vehicle.disturbance.accel_noise: 0.3
    vehicle.disturbance.accel_bias: -0.10
  paper-vehicle-3:
    planner.params.continuity.max_position_error: 5.0
    planner.params.continuity.max_speed_error: 3.0
    vehicle.disturbance.actuator_delay_s: 1.0
    vehicle.disturbance.actuator_lag_s: 1.5
    vehicle.disturbance.gain_error: -0.25
    vehicle.disturbance.grade_pct: 3.0
    vehicle.disturbance.speed_noise: 0.15
    vehicle.disturbance.accel_noise: 0.4
    vehicle.disturbance.accel_bias: -0.15
