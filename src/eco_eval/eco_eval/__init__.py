"""Offline evaluation of recorded runs (U, R, G, RMSE, reports, plots) and open-loop re-planning."""
