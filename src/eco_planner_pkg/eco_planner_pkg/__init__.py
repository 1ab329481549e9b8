"""Rolling-horizon eco-driving planner node with plugins: stop-and-go benchmark, analytical (cubic), optimization (CasADi)."""
