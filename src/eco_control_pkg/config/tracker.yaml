# eco_tracker_node: every parameter (the ParamSpec table in eco_control_pkg/parameters.py
# describes each, with its range). Defaults are tuned for dbw_can_bridge vehicle "default";
# docs/packages/eco_control_pkg.md gives the figures they were tuned for.
eco_tracker_node:
  ros__parameters:
    # Timing: control rate and delay compensation
    control_rate_hz: 50.0
    delay_compensation_s: 0.2
    command_on_state: true
    min_command_interval_s: 0.016
    command_fallback_periods: 2.0
    # Gains (tuned on dbw_can_bridge vehicle "default": 0.05 s + 0.25 s powertrain, 0.03 s + 0.15 s brake)
    kff: 1.0
    kp_s: 0.8
    kp_v: 1.5
    ki_s: 0.05
    integral_limit: 0.5
    integral_min_speed: 0.5
    hold_kp_v: 1.0
    a_min: -4.0
    a_max: 2.0
    # Lifecycle
    entry_speed: 5.0
    engage_s: 0.0
    # Smooth stop and standstill hold
    standstill_speed: 0.1
    stop_ref_speed: 0.1
    go_ref_speed: 0.2
    go_ref_accel: 0.1
    hold_brake_decel: 1.5
    smooth_stop_speed: 0.5
    smooth_stop_decel: 0.4
    # Safety
    plan_timeout_s: 0.5
    state_timeout_s: 0.2
    emergency_decel: 3.0
    tracking_error_limit_m: 3.0
    stop_line: 160.0
    comfort_brake_decel: 3.0
    overshoot_tolerance_m: 0.5
    # Safety envelope: speed governor and stop-line guard (eco_control_pkg/envelope.py)
    v_max: 11.0
    speed_margin: 0.5
    governor_time_s: 1.5
    guard_decel: 2.5
    guard_max_decel: 4.0
    guard_margin_m: 1.0
    guard_delay_s: 0.3
    guard_green_margin_s: 0.0
    signal_group_id: 0
    spat_max_bytes: 65536           # bytes; a larger /spat document is rejected unparsed
    spat_fault_hold: 2.0            # s; SPaT trust fault (2nd publisher, inconsistency) shown
    # Pedal mapping
    pedal_map: model
    vehicle: default
    throttle_map_csv: throttle_map_default.csv
    brake_map_csv: brake_map_default.csv
    throttle_max_pct: 100.0
    brake_max_decel: 8.0
    throttle_rate_up: 60.0
    throttle_rate_down: 150.0
    brake_rate_up: 12.0
    brake_rate_down: 15.0
    to_brake_below: -0.08
    to_throttle_above: 0.08
    grade_compensation: false
    grade_profile_s: [0.0]
    grade_profile_pct: [0.0]
    # CAN and vehicle-state I/O
    can_interface: ''
    can_channel: ''
    state_source: odom
    system_heartbeat: false
    system_cmd_period_s: 0.1
    enable_retry_s: 1.0
    auto_enable: true
    dbw_profile: eco_dbw            # eco_dbw (bench), pacmod3, ... (the card's vehicle.dbw_profile)
    auth_key_file: ''               # '': commands not authenticated; else the key shared with the ECU
