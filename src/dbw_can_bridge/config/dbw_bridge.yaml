# GENERATED from the ParamSpecs of dbw_bridge (dbw_can_bridge.bridge_node:PARAMS): do not edit. To
# change a default, description or range, edit the spec and run
#   eco-params --write
# (`eco-params --check`, run by tests/test_param_files.py, fails while this file is not what the
# specs generate).
# Above each parameter: its description; [min, max]; choices; read-only.
dbw_bridge:
  ros__parameters:
    # DBW profile: the CAN interface of the vehicle (entry-point group eco_bench.dbw_profiles:
    #   eco_dbw, pacmod3, ...); read-only
    dbw_profile: eco_dbw
    # position s where the vehicle is when by-wire control is first enabled, for profiles that
    #   report no position (pacmod3), m; [-1000000.0, 1000000.0]; read-only
    start_position_m: -10.0
    # CAN interface; empty: ECO_CAN_INTERFACE, else socketcan on vcan0 where it exists, else
    #   udp_multicast; one of: '', socketcan, udp_multicast, virtual; read-only
    can_interface: ''
    # CAN channel; empty: ECO_CAN_CHANNEL, else the interface default (vcan0, 239.74.163.2);
    #   read-only
    can_channel: ''
    # added to the ECU distance for pose.position.x, m; [-1000000.0, 1000000.0]
    distance_offset_m: 0.0
    # header.frame_id of /vehicle/odom and accel
    frame_id: approach
    # child_frame_id of /vehicle/odom
    child_frame_id: base_link
    # /dbw/status publication rate, Hz; [0.5, 100.0]; read-only
    status_rate_hz: 10.0
    # the speed report (eco_dbw VEHICLE_STATE, 10 ms) older than this is a report timeout (ERROR);
    #   0: 5 periods of the profile; [0.0, 10.0]
    vehicle_state_timeout_s: 0.0
    # the status report (eco_dbw SYSTEM_RPT, 100 ms) older than this is a report timeout (ERROR);
    #   0: 5 periods of the profile; [0.0, 10.0]
    system_report_timeout_s: 0.0
    # SCHED_RR priority of the node's Python threads (the CAN receive thread on the odometry path,
    #   the executor and its workers), kept where the process already runs higher; without the
    #   privilege a log line and the inherited scheduling; 0: inherit; [0, 49]; read-only
    rx_rt_priority: 11
    # /dbw/enable waits at most this long for the ECU, s; [0.1, 10.0]
    enable_timeout_s: 1.0
    # shared key file of authenticated commands (eco_dbw MAC, the ECU's and the tracker's
    #   auth_key_file): /dbw/enable signs its SYSTEM_CMD and only authentic SYSTEM_CMD frames set
    #   the counter it continues; '': off; read-only
    auth_key_file: ''
