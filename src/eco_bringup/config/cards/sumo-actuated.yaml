# The reference approach at an actuated intersection with traffic (issue 22): SUMO's
# controller decides the ego's red from the cross traffic (the major road's green is
# extended, up to 6 s, while its vehicles keep coming), the SPaT is SUMO's own schedule,
# and the judge, eco-eval and J^B use the signal SUMO really showed. Needs make setup-sumo.
# The demand level (the sweeps' --demand) is the major road's through flow, N-S + S-N.
name: sumo-actuated
description: SUMO actuated intersection, 900 veh/h on the major road, optimization planner
scenario:
  stop_line: 160.0
  exit_distance: 30.0
  signal:
    source: sumo
    yellow_s: 3.2
    sumo:
      demand: {N-S: 450, S-N: 450, E-W: 60}
      major_lanes: 2
      major_green: {min_s: 27.6, max_s: 33.6}   # with 3.2 s yellow and 2 x 2 s all-red: the ego's red is 34.8-40.8 s
      minor_green: {min_s: 15.0, max_s: 55.1}
      all_red_s: 2.0
      max_gap_s: 3.0
      detector_gap_s: 2.0
  red_extension:
    seconds: 0.0
    trigger: none
  v2x:
    period_s: 0.1
vehicle:
  entry_speed: 5.0
  start_s: -10.0
planner:
  plugin: optimization
run:
  kind: resilience
  seed: 1
  limits:
    time_s: 180.0
    ready_s: 60.0
evaluation:
  w1: 1.0
  w2: 1.0
