# Robustness campaign of the reference experiment (METHOD.md): the signal stays as
# planned (no extension, clean V2X) and the execution is disturbed inside the vehicle,
# with a ladder of growing internal disturbance. Every run yields R.
#
# The ladder (added on top of the vehicle model's own powertrain lag of 0.25 s and dead
# time of 0.05 s) moves each internal error source one step at a time, so R can be read
# against a known cause:
#   test 1  light:  +0.1 s actuator dead time, small sensor noise. A well-tuned
#           delay-compensating tracker should keep R close to 1.
#   test 2  medium: +0.2 s dead time, +0.3 s actuator lag, 5 % weak actuator gain
#           (under-calibrated pedal map), more noise.
#   test 3  heavy:  +0.3 s dead time, +0.6 s lag, 10 % weak gain, more noise, a -0.05 m/s²
#           bias on the reported acceleration and a 1 % uphill grade the tracker does not
#           know about (an unmodelled force its integrator has to find). Tracking error
#           and pedal activity grow; R shows how much of the planned gain survives.
# A weak (not strong) gain is used because it makes the vehicle lag the plan, which is
# the direction that costs time and makes the tracker work; the noise levels are those
# of a wheel-speed based speed estimate (0.02-0.1 m/s) and an IMU (0.05-0.2 m/s²).
name: paper-robustness
kind: robustness
description: Tests 1-3, fixed signal, internal disturbance ladder, R per run
base_card: ../cards/default.yaml
planners: [optimization, analytical]
seed: 1
base_overrides:
  run.kind: robustness
  scenario.red_extension.seconds: 0.0
tests:
  - id: t1
    label: Test 1 (light)
    overrides:
      vehicle.disturbance.actuator_delay_s: 0.1
      vehicle.disturbance.speed_noise: 0.02
      vehicle.disturbance.accel_noise: 0.05
  - id: t2
    label: Test 2 (medium)
    overrides:
      vehicle.disturbance.actuator_delay_s: 0.2
      vehicle.disturbance.actuator_lag_s: 0.3
      vehicle.disturbance.gain_error: -0.05
      vehicle.disturbance.speed_noise: 0.05
      vehicle.disturbance.accel_noise: 0.1
  - id: t3
    label: Test 3 (heavy)
    overrides:
      vehicle.disturbance.actuator_delay_s: 0.3
      vehicle.disturbance.actuator_lag_s: 0.6
      vehicle.disturbance.gain_error: -0.10
      vehicle.disturbance.speed_noise: 0.1
      vehicle.disturbance.accel_noise: 0.2
      vehicle.disturbance.accel_bias: -0.05
      vehicle.disturbance.grade_pct: 1.0
