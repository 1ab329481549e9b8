# dbw_ecu_sim configuration. Every key is optional; command-line flags override them.
vehicle: default            # config/vehicle_<name>.yaml, or a path to a vehicle YAML
can_interface: ''           # '' -> ECO_CAN_INTERFACE, else socketcan on vcan0 if it exists, else udp_multicast
can_channel: ''             # '' -> ECO_CAN_CHANNEL, else vcan0 / 239.74.163.2
status_period_s: 1.0        # one status line on stdout per period (0: never)
dbw_profile: eco_dbw        # the DBW profile emulated: eco_dbw (bench), pacmod3 (PACMod 3), ...
auth_key_file: ''           # '': no authentication; else the shared key (eco_dbw MAC on commands)
ecu:
  command_timeout_s: 0.100        # THROTTLE_CMD / BRAKE_CMD older than this disengage
  system_cmd_timeout_s: 0.250     # SYSTEM_CMD timeout, used only with require_system_heartbeat
  require_system_heartbeat: false
  fault_after_rejections: 3       # rejected input frames in a row that latch FAULT
  safe_stop_decel: 2.0            # m/s^2: the vehicle deceleration a safe stop never exceeds
  safe_stop_jerk: 4.0             # m/s^3: brake ramp-up of a safe stop
  conflict_hold_s: 1.0            # a CLEAR is refused this long after a counter conflict
  auth_failure: fault             # a command with a wrong MAC: fault (latch FAULT) or reject (drop, count)
  standstill_hold_decel: 2.0      # m/s^2 of brake holding the stopped car
  hold_until_active: true         # freeze the car at (s0, v0) until the ECU first becomes ACTIVE
  physics_dt_s: 0.01              # 100 Hz vehicle model
  s0: -10.0                       # start position along the approach, m
  v0: 5.0                         # start (run-up) speed, m/s
  driver_speed_gain: 0.5          # 1/s: the simulated driver's speed hold in MANUAL
  driver_max_accel: 1.0           # m/s^2
  override_at_s: null             # assert the driver override this long after start (null: never)
  max_report_lag_s: 0.05          # reports later than this (stalled host) are dropped, not burst
disturbances:                     # internal-disturbance knobs, all seeded
  extra_delay_s: 0.0              # added to both actuator dead times
  throttle_tau_s: null            # override the vehicle's powertrain lag (null: vehicle value)
  brake_tau_s: null               # override the vehicle's brake lag
  gain_error: 0.0                 # actuators deliver (1 + gain_error) x the request
  speed_noise_std: 0.0            # m/s, Gaussian, on VEHICLE_STATE.SPEED
  speed_bias: 0.0                 # m/s
  accel_noise_std: 0.0            # m/s^2, on VEHICLE_STATE.ACCEL
  accel_bias: 0.0                 # m/s^2
  report_drop_prob: 0.0           # each report frame is lost with this probability
  report_jitter_s: 0.0            # each report is delayed by U(0, jitter)
  seed: 0
