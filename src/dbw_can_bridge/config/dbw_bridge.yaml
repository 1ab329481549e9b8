# dbw_bridge_node parameters (ros2 run dbw_can_bridge dbw_bridge_node --ros-args --params-file ...)
dbw_bridge:
  ros__parameters:
    can_interface: ''               # '' -> ECO_CAN_INTERFACE, else socketcan on vcan0 if present, else udp_multicast
    can_channel: ''                 # '' -> ECO_CAN_CHANNEL, else vcan0 / 239.74.163.2
    distance_offset_m: 0.0          # added to the ECU distance for pose.position.x
    frame_id: approach
    child_frame_id: base_link
    status_rate_hz: 10.0            # /dbw/status
    vehicle_state_timeout_s: 0.05   # 5 VEHICLE_STATE periods without a frame -> ERROR
    system_report_timeout_s: 0.5    # 5 SYSTEM_RPT periods without a frame -> ERROR
    enable_timeout_s: 1.0           # /dbw/enable waits at most this long
