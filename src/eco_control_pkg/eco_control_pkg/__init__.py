"""Longitudinal tracker (feed-forward + PID, delay compensation, pedal mapping, safe stop) sending throttle/brake over python-can."""
