# spat_sim_node reference defaults: NGSIM Peachtree Street, the reference experiment of
# docs/METHOD.md. Red begins at t0 (the vehicle crossing s = 0); the actuated red
# extension fires once, when the vehicle is 50 m before the stop line. Scenarios 1-4 of
# the resilience campaign set red_extension_s to 0, 2, 4 and 6.
spat_sim_node:
  ros__parameters:
    red_s: 34.8
    yellow_s: 3.2
    green_s: 55.1
    red_offset: 0.0
    stop_line: 160.0
    intersection_id: 1
    group_id: 1
    plan_file: ''
    anchor: vehicle_entry
    cycle_start: 0.0
    anchor_tolerance_s: 0.001
    provisional_anchor_tolerance_s: 0.05
    horizon_cycles: 2
    trigger_mode: distance
    trigger_distance_m: 50.0
    trigger_time_s: 25.0
    red_extension_s: 0.0
    max_extension_s: 6.0
    extension_repeat: false
    publish_period_s: 0.1
    latency_s: 0.0
    latency_jitter_s: 0.0
    loss_probability: 0.0
    likely_end_noise_s: 0.0
    stale_after_s: 0.0
    stale: false
    seed: 0
