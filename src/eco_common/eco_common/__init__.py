"""The bench's shared ROS contract: topic names, QoS profiles, parameters, node entry point."""
