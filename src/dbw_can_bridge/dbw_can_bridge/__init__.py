"""DBC and CAN codec (counters, CRC-8), simulated drive-by-wire ECU with longitudinal vehicle model, CAN-to-ROS bridge."""
