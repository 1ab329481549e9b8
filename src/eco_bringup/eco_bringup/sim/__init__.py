"""The lockstep simulator (the full graph's cores on one simulated clock, no ROS graph) and its Monte-Carlo sweeps."""
