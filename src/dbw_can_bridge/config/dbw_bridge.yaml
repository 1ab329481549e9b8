# dbw_bridge_node parameters (ros2 run dbw_can_bridge dbw_bridge_node --ros-args --params-file ...)
dbw_bridge:
  ros__parameters:
    dbw_profile: eco_dbw            # the vehicle's CAN interface: eco_dbw (bench), pacmod3, ...
    start_position_m: -10.0         # s at the first enable, for profiles without a position report (pacmod3)
    can_interface: ''               # '' -> ECO_CAN_INTERFACE, else socketcan on vcan0 if present, else udp_multicast
    can_channel: ''                 # '' -> ECO_CAN_CHANNEL, else vcan0 / 239.74.163.2
    distance_offset_m: 0.0          # added to the ECU distance for pose.position.x
    frame_id: approach
    child_frame_id: base_link
    status_rate_hz: 10.0            # /dbw/status
    vehicle_state_timeout_s: 0.0    # 0: 5 periods of the profile's speed report (eco_dbw 50 ms)
    system_report_timeout_s: 0.0    # 0: 5 periods of the profile's status report (eco_dbw 0.5 s)
    rx_rt_priority: 11              # SCHED_RR of the receive thread and the executor (0: inherit)
    enable_timeout_s: 1.0           # /dbw/enable waits at most this long
