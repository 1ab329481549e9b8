# Soak test (eco-soak): the full graph with the recorder on for 10 minutes, for the timing
# figures of docs/benchmarks/eco_bringup.md. The reference approach under the optimization
# planner, but the test ends on the time limit, not at the exit point: after ~50 s the
# vehicle has passed the intersection and the plan holds it stopped past the exit, while
# every node keeps its full rate (VEHICLE_STATE 100 Hz, commands 50 Hz, plans and SPaT
# 10 Hz, the recorder on all of it). A far stop line would keep the vehicle moving, but the
# eco planners plan to a stop line inside their horizon and fall back beyond it.
name: soak
description: 10-minute soak, reference approach, optimization planner, recorder on
planner:
  plugin: optimization
run:
  kind: resilience
  seed: 1
  limits:
    time_s: 600.0
    end_on_exit: false
evaluation:
  enabled: false
