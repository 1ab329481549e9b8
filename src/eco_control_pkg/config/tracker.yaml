# GENERATED from the ParamSpecs of eco_tracker_node (eco_control_pkg.parameters:SPECS): do not
# edit. To change a default, description or range, edit the spec and run
#   eco-params --write
# (`eco-params --check`, run by tests/test_param_files.py, fails while this file is not what the
# specs generate).
# Above each parameter: its description; [min, max]; choices; read-only.
# The gains are tuned for dbw_can_bridge vehicle "default" (0.05 s + 0.25 s powertrain, 0.03 s +
# 0.15 s brake); docs/packages/eco_control_pkg.md gives the figures.
eco_tracker_node:
  ros__parameters:
    # control loop and command frame rate (Hz); [10.0, 100.0]; read-only
    control_rate_hz: 50.0
    # reference taken at now + this; the state is predicted as far ahead with the commands still in
    #   the actuator pipe (s); [0.0, 1.0]; read-only
    delay_compensation_s: 0.2
    # also compute and send right after a fresh vehicle state (lowest state age); the timer then
    #   only fills gaps
    command_on_state: true
    # never send pedal frames closer than this (s); [0.005, 0.05]
    min_command_interval_s: 0.016
    # with command_on_state: the timer steps when no state-triggered step happened for this many
    #   control periods (a late state usually arrives first); [1.0, 4.0]
    command_fallback_periods: 2.0
    # feed-forward gain on the planned acceleration; [0.0, 2.0]
    kff: 1.0
    # position error gain ((m/s²)/m); [0.0, 5.0]
    kp_s: 0.8
    # speed error gain ((m/s²)/(m/s)); [0.0, 10.0]
    kp_v: 1.5
    # position error integral gain ((m/s²)/(m·s)); [0.0, 2.0]
    ki_s: 0.05
    # clamp of the integral term (m/s²); [0.0, 3.0]
    integral_limit: 0.5
    # no integration while both reference and vehicle are slower (m/s); [0.0, 5.0]
    integral_min_speed: 0.5
    # entry-speed hold P gain ((m/s²)/(m/s)); [0.0, 10.0]
    hold_kp_v: 1.0
    # lowest acceleration command (m/s²); [-8.0, 0.0]
    a_min: -4.0
    # highest acceleration command (m/s²); [0.0, 5.0]
    a_max: 2.0
    # speed held until s reaches engage_s (m/s); [0.0, 30.0]
    entry_speed: 5.0
    # position from which the plans are followed (m); [-1000.0, 1000.0]
    engage_s: 0.0
    # the vehicle counts as stopped below this (m/s); [0.0, 1.0]
    standstill_speed: 0.1
    # the reference counts as stopped below this (m/s); [0.0, 1.0]
    stop_ref_speed: 0.1
    # leave the standstill hold when the reference exceeds this speed (m/s); [0.0, 2.0]
    go_ref_speed: 0.2
    # ... or plans this acceleration (m/s²); [0.0, 2.0]
    go_ref_accel: 0.1
    # brake held at standstill (m/s²); [0.0, 8.0]
    hold_brake_decel: 1.5
    # on a planned stop below this speed: no throttle, at least smooth_stop_decel (m/s); [0.0, 3.0]
    smooth_stop_speed: 0.5
    # minimum decel in the last part of a stop (m/s²); [0.0, 3.0]
    smooth_stop_decel: 0.4
    # a plan older than this triggers the emergency stop (s); [0.05, 10.0]
    plan_timeout_s: 0.5
    # a vehicle state older than this triggers the emergency stop (s); [0.02, 5.0]
    state_timeout_s: 0.2
    # brake decel of the emergency stop (m/s²); [0.5, 8.0]
    emergency_decel: 3.0
    # |s_ref − s| above this is an ERROR (m); [0.1, 100.0]
    tracking_error_limit_m: 3.0
    # stop-line position (m); [0.0, 10000.0]
    stop_line: 160.0
    # a_brake_max_comfort of the overshoot prediction (m/s²); [0.5, 8.0]
    comfort_brake_decel: 3.0
    # predicted stop beyond the line by more than this on red is an ERROR (m); [0.0, 10.0]
    overshoot_tolerance_m: 0.5
    # speed limit the speed governor holds (m/s; eco-run gives the planner's effective v_max);
    #   [0.5, 70.0]
    v_max: 11.0
    # allowance above v_max a run is judged against (m/s); [0.0, 5.0]
    speed_margin: 0.5
    # the governor approaches v_max no faster than over this time (s): the actuator response the
    #   delay model does not know; [0.1, 10.0]
    governor_time_s: 1.5
    # stop-line guard: the braking envelope kept before the line while a red would meet the vehicle
    #   (m/s²); [0.5, 8.0]
    guard_decel: 2.5
    # stop-line guard: strongest braking it commands; needing more is the dilemma zone (m/s²);
    #   [0.5, 8.0]
    guard_max_decel: 4.0
    # stop-line guard: stop this far before the line (m); [0.0, 10.0]
    guard_margin_m: 1.0
    # stop-line guard: the actuator response time (dead time + lag) over which the vehicle keeps
    #   its measured acceleration (s); [0.0, 5.0]
    guard_delay_s: 0.3
    # stop-line guard: the time envelope asks the vehicle to reach the line this long after the
    #   red's end (s); [0.0, 5.0]
    guard_green_margin_s: 0.0
    # gap layer: the gap to the vehicle ahead never given up, standing or moving (m); [0.5, 20.0]
    gap_min_m: 2.0
    # gap layer: the time gap its ACC law holds (s); above the judged floor, below the planned gap;
    #   [0.3, 5.0]
    gap_time_s: 1.3
    # gap layer: ACC gain on the gap error ((m/s²)/m); [0.01, 5.0]
    gap_k_gap: 0.3
    # gap layer: ACC gain on the speed difference ((m/s²)/(m/s)); [0.0, 5.0]
    gap_k_speed: 0.8
    # gap layer: the braking envelope kept behind the lead (m/s²); [0.5, 8.0]
    gap_brake_decel: 3.0
    # gap layer: the strongest braking it commands (m/s²; the command is then clamped at a_min
    #   too); [0.5, 8.0]
    gap_max_decel: 4.0
    # gap layer: how hard the lead is assumed able to brake (m/s²); [0.5, 12.0]
    gap_lead_decel: 8.0
    # a lead not reported again within this is lost and assumed braking at lead_lost_decel from its
    #   last state (s); [0.05, 5.0]; read-only
    lead_timeout_s: 0.5
    # the braking a lost lead is assumed to do (m/s²); [0.5, 12.0]; read-only
    lead_lost_decel: 8.0
    # uninterrupted free-road reports needed before a lost lead is let go (s); [0.0, 30.0];
    #   read-only
    lead_clear_after_s: 1.0
    # SPaT signal group of the approach (0: the first); [0, 255]; read-only
    signal_group_id: 0
    # a /spat document larger than this (bytes, UTF-8) is rejected before parsing; [1024,
    #   16777216]; read-only
    spat_max_bytes: 65536
    # a SPaT trust fault (a second publisher, an inconsistent document) holds this long after its
    #   last evidence (s); shown in /control/status spat_trust; [0.1, 60.0]; read-only
    spat_fault_hold: 2.0
    # acceleration to pedals: inverse vehicle model or calibrated CSV maps; one of: model,
    #   calibrated; read-only
    pedal_map: model
    # dbw_can_bridge vehicle parameter set of the inverse model; read-only
    vehicle: default
    # calibrated throttle map; a relative path is in the package config dir; read-only
    throttle_map_csv: throttle_map_default.csv
    # calibrated brake map; a relative path is in the package config dir; read-only
    brake_map_csv: brake_map_default.csv
    # throttle command ceiling (%); [0.0, 100.0]; read-only
    throttle_max_pct: 100.0
    # brake command ceiling (m/s²); [0.0, 8.0]; read-only
    brake_max_decel: 8.0
    # throttle rise rate limit (%/s); [1.0, 1000.0]
    throttle_rate_up: 60.0
    # throttle fall rate limit (%/s); [1.0, 1000.0]
    throttle_rate_down: 150.0
    # brake rise rate limit (m/s³); [0.1, 100.0]
    brake_rate_up: 12.0
    # brake fall rate limit (m/s³); [0.1, 100.0]
    brake_rate_down: 15.0
    # hysteresis: go to the brake side below this net pedal demand (m/s²); [-2.0, 0.0]
    to_brake_below: -0.08
    # hysteresis: back to throttle above this (m/s²); [0.0, 2.0]
    to_throttle_above: 0.08
    # add the grade of grade_profile to the feed-forward; read-only
    grade_compensation: false
    # grade profile positions (m); read-only
    grade_profile_s: [0.0]
    # grade in percent (+ uphill) at grade_profile_s; read-only
    grade_profile_pct: [0.0]
    # python-can interface ( : ECO_CAN_INTERFACE, else vcan0 if present, else udp_multicast);
    #   read-only
    can_interface: ''
    # python-can channel ( : the transport default); read-only
    can_channel: ''
    # vehicle state from /vehicle/odom + /vehicle/accel ('odom') or straight from the ECU's
    #   VEHICLE_STATE/ODOMETRY frames ('can'); one of: odom, can; read-only
    state_source: odom
    # send SYSTEM_CMD REQUEST=NONE every period (only for an ECU with require_system_heartbeat; the
    #   ID is shared with /dbw/enable); read-only
    system_heartbeat: false
    # SYSTEM_CMD period (s); [0.02, 0.2]; read-only
    system_cmd_period_s: 0.1
    # time between enable attempts while READY (s); [0.1, 10.0]; read-only
    enable_retry_s: 1.0
    # run the enable handshake on start-up; read-only
    auto_enable: true
    # the vehicle's DBW profile (entry-point group eco_bench.dbw_profiles: eco_dbw, pacmod3, ...);
    #   it sets the command frames, their rate (control_rate_hz is capped at it) and the report
    #   frames; read-only
    dbw_profile: eco_dbw
    # shared key file of authenticated commands (eco_dbw MAC, the ECU's auth_key_file); '': off;
    #   read-only
    auth_key_file: ''
