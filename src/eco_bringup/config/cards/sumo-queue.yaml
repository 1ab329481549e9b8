# sumo-actuated with traffic on the ego's own movement (issue 23): the vehicles that reach
# the approach before the ego queue at the red and discharge at green, and the nearest one
# ahead of the ego is the lead on /perception/lead (spat_sim.sumo: SumoIntersection.lead).
# Planners of API 3 plan behind it; the tracker's gap layer holds every planner off it;
# the monitor FAILs a collision (exit 11). The queue level (eco-sweep --queue) is
# signal.sumo.queue_vph. Needs make setup-sumo.
name: sumo-queue
description: SUMO actuated intersection, 600 veh/h on the ego's movement, optimization planner
scenario:
  stop_line: 160.0
  exit_distance: 30.0
  signal:
    source: sumo
    yellow_s: 3.2
    sumo:
      demand: {N-S: 450, S-N: 450, E-W: 60}
      queue_vph: 600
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
  lead:
    source: sumo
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
