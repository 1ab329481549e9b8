"""The recorder node (every topic to a rosbag2 MCAP, CAN trace beside it) and the replay node."""
