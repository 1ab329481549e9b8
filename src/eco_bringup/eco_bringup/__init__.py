"""Test cards, the eco-run process supervisor, campaigns and the launch file."""
