"""ROS-free rosbag2 MCAP library: write, read, check, recover; QoS YAML, message definitions, CDR."""
