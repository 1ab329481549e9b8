# GENERATED from the ParamSpecs of spat_sim_node (spat_sim.node:PARAMS): do not edit. To change a
# default, description or range, edit the spec and run
#   eco-params --write
# (`eco-params --check`, run by tests/test_param_files.py, fails while this file is not what the
# specs generate).
# Above each parameter: its description; [min, max]; choices; read-only.
# The defaults are the reference experiment of docs/METHOD.md (NGSIM Peachtree Street): red begins
# at t0 (the vehicle crossing s = 0); the actuated red extension fires once, 50 m before the stop
# line; the resilience campaign sets red_extension_s to 0, 2, 4 and 6.
spat_sim_node:
  ros__parameters:
    # plan: the fixed-time plan and red extension below; sumo: SUMO's actuated intersection with
    #   traffic (the sumo_* parameters); one of: plan, sumo; read-only
    source: plan
    # red duration (s); [0.1, 3600.0]; read-only
    red_s: 34.8
    # yellow duration (s); [0.1, 3600.0]; read-only
    yellow_s: 3.2
    # green duration (s); [0.1, 3600.0]; read-only
    green_s: 55.1
    # red begins this long after the anchor (s); [-3600.0, 3600.0]; read-only
    red_offset: 0.0
    # stop line position s (m); [0.0, 100000.0]; read-only
    stop_line: 160.0
    # intersection id in the document; [0, 2147483647]; read-only
    intersection_id: 1
    # signal group id of the approach; [0, 2147483647]; read-only
    group_id: 1
    # YAML signal plan (eco_signal_plan/1); empty: use the plan parameters above; read-only
    plan_file: ''
    # vehicle_entry: cycle anchored at t0 (s = 0 crossing on /vehicle/odom); absolute: anchored at
    #   cycle_start; one of: vehicle_entry, absolute; read-only
    anchor: vehicle_entry
    # ROS time (s) of the anchor when anchor is 'absolute'; [-1000000000000.0, 1000000000000.0];
    #   read-only
    cycle_start: 0.0
    # a measured t0 within this of the provisional anchor keeps the plan (and revision); [0.0,
    #   1.0]; read-only
    anchor_tolerance_s: 0.001
    # the predicted t0 must move by more than this to change the provisional plan; [0.0, 10.0];
    #   read-only
    provisional_anchor_tolerance_s: 0.05
    # cycles covered after stamp; [2, 20]; read-only
    horizon_cycles: 2
    # distance: vehicle reaches stop_line - trigger_distance_m; time: at anchor + trigger_time_s;
    #   none; one of: distance, time, none; read-only
    trigger_mode: distance
    # distance before the stop line that triggers the extension (m); [0.0, 100000.0]; read-only
    trigger_distance_m: 50.0
    # time after the anchor that triggers the extension (s); [0.0, 1000000.0]; read-only
    trigger_time_s: 25.0
    # red extension when triggered (s); reference 0/2/4/6; [0.0, 30.0]; read-only
    red_extension_s: 0.0
    # actuated upper bound carried in red max_end (s); [0.0, 30.0]; read-only
    max_extension_s: 6.0
    # fire once per cycle (time) or per approach pass (distance) instead of once per test;
    #   read-only
    extension_repeat: false
    # period of SPaT generation (s); 0.1 = 10 Hz; [0.005, 10.0]; read-only
    publish_period_s: 0.1
    # added delivery latency (s); stamp keeps generation time; [0.0, 10.0]
    latency_s: 0.0
    # extra uniform [0, jitter] latency per message (s); [0.0, 10.0]
    latency_jitter_s: 0.0
    # probability that a publication is dropped; [0.0, 1.0]
    loss_probability: 0.0
    # std dev of noise on future likely_end (s), clipped to [min_end, max_end]; [0.0, 60.0]
    likely_end_noise_s: 0.0
    # stop publishing this long after start (s); 0 = never; [0.0, 1000000.0]; read-only
    stale_after_s: 0.0
    # runtime switch: true stops publishing (stale SPaT)
    stale: false
    # ros: publish /spat; etsi_spatem: send each delivered document as an ETSI SPATEM datagram to
    #   rsu_address:rsu_port; j2735: as a SAE J2735 MessageFrame, encoded with rsu_j2735_asn1; one
    #   of: ros, etsi_spatem, j2735; read-only
    v2x_transport: ros
    # v2x_transport j2735: the J2735 ASN.1 files (SAE licenses them; the bench cannot ship them);
    #   read-only
    rsu_j2735_asn1: ['']
    # where the RSU emulator sends (the bridge); read-only
    rsu_address: 127.0.0.1
    # the bridge's UDP port; [1, 65535]; read-only
    rsu_port: 4400
    # the emulated RSU's ITS station id; [0, 4294967295]; read-only
    rsu_station_id: 1001
    # the RSU's clock reads this much less than the bench's: a receiver clock that is off, for the
    #   bridge to measure; [-60.0, 60.0]; read-only
    rsu_clock_offset_s: 0.0
    # seed of the degradation random streams and of SUMO's traffic; [0, 2147483647]; read-only
    seed: 0
    # veh/h per movement, MOVEMENT=veh/h (FROM-TO of the arms N/E/S/W); read-only
    sumo_demand: [E-W=60, N-S=450, S-N=450]
    # lanes of the major road each way; [1, 4]; read-only
    sumo_major_lanes: 2
    # major road speed limit (m/s); [1.0, 40.0]; read-only
    sumo_major_speed: 13.89
    # the ego road's speed limit (m/s); [1.0, 40.0]; read-only
    sumo_minor_speed: 13.89
    # minDur of the major green (s); [0.1, 600.0]; read-only
    sumo_major_green_min_s: 27.6
    # maxDur of the major green (s); [0.1, 600.0]; read-only
    sumo_major_green_max_s: 33.6
    # minDur of the ego's green (s); [0.1, 600.0]; read-only
    sumo_minor_green_min_s: 15.0
    # maxDur of the ego's green (s); [0.1, 600.0]; read-only
    sumo_minor_green_max_s: 55.1
    # all-red after each yellow (s); [0.0, 10.0]; read-only
    sumo_all_red_s: 2.0
    # passing time that extends a green (s); [0.1, 30.0]; read-only
    sumo_max_gap_s: 3.0
    # detector distance ahead of the stop line, in s of travel; [0.1, 30.0]; read-only
    sumo_detector_gap_s: 2.0
    # SUMO's step (s); [0.01, 1.0]; read-only
    sumo_step_s: 0.1
    # where the ego enters (bench s, m); [-1000.0, 1000.0]; read-only
    sumo_start_s: -10.0
    # SUMO runs alone this long first (s); [0.0, 3600.0]; read-only
    sumo_warmup_s: 300.0
    # where the SUMO network is written (the run directory); empty: a temporary directory;
    #   read-only
    sumo_dir: ''
    # a SPaT tick (SUMO step and document) still running after this long ends the node
    #   (faulthandler: "Timeout", where it hung, exit 1): a hung SUMO must not freeze the SPaT
    #   silently (s); [0.1, 60.0]; read-only
    sumo_stall_s: 2.0
    # fault injection (tests): SUMO fails this long after the start (s); 0 = never; [0.0,
    #   1000000.0]; read-only
    sumo_fault_after_s: 0.0
    # fault injection (tests): stop (the simulation is gone) or stall (its step never returns); one
    #   of: stop, stall; read-only
    sumo_fault: stop
    # none: no vehicle ahead; script: the lead_* script below (spat_sim.lead_script); sumo: the
    #   nearest SUMO vehicle ahead of the ego; one of: none, script, sumo; read-only
    lead_source: none
    # lead publication period (s); [0.01, 1.0]; read-only
    lead_period_s: 0.1
    # lead script: appear_s (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_appear_s: 0.0
    # lead script: placement (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); one of: gap, position; read-only
    lead_placement: gap
    # lead script: gap_m (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a change
    #   at -1 s: none); read-only
    lead_gap_m: 25.0
    # lead script: gap_time_s (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_gap_time_s: 0.0
    # lead script: position_m (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_position_m: 150.0
    # lead script: speed (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a change
    #   at -1 s: none); read-only
    lead_speed: 10.0
    # lead script: speed_share (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_speed_share: 0.0
    # lead script: change1_s (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_change1_s: -1.0
    # lead script: change1_speed (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²;
    #   a change at -1 s: none); read-only
    lead_change1_speed: 0.0
    # lead script: change1_rate (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_change1_rate: 4.0
    # lead script: change2_s (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_change2_s: -1.0
    # lead script: change2_speed (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²;
    #   a change at -1 s: none); read-only
    lead_change2_speed: 10.0
    # lead script: change2_rate (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_change2_rate: 1.5
    # lead script: length (spat_sim.lead_script; times after t0, s; speeds m/s; rates m/s²; a
    #   change at -1 s: none); read-only
    lead_length: 4.6
