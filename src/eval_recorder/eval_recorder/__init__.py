"""rosbag2-compatible MCAP recorder, offline R/G evaluator with tables and plots, replay."""
