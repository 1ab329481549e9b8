# A vehicle cuts in (issue 23): 12 s after t0 it appears 2 m + 0.5 s x the ego's speed
# ahead, at 80 % of the ego's speed, and speeds up to 10 m/s at 1 m/s². The time gap starts
# below the floor (1 s); the gap layer must restore it within
# eco_common.gap_judge.RESTORE_S (5 s). Times are after t0.
name: lead-cut-in
description: Scripted cut-in at a 0.5 s time gap, optimization planner
scenario:
  stop_line: 160.0          # m from the zone entry
  exit_distance: 30.0       # m past the stop line: the end of the test and of the window
  signal:
    red_s: 34.8
    green_s: 55.1
    yellow_s: 3.2
    anchor: t0              # red begins as the vehicle crosses s = 0
  red_extension:
    seconds: 0.0
    trigger: arrival        # revealed as the vehicle arrives ...
    distance: 50.0          # ... within 50 m of the stop line
  v2x:
    period_s: 0.1
  lead:
    source: script
    period_s: 0.1
    script:
      appear_s: 12.0
      placement: gap
      gap_m: 2.0
      gap_time_s: 0.5
      speed: 0.0
      speed_share: 0.8
      change1_s: 12.0
      change1_speed: 10.0
      change1_rate: 1.0
      length: 4.6
vehicle:
  entry_speed: 5.0
  start_s: -10.0
planner:
  plugin: optimization
can:
  interface: ''             # auto: vcan0 if present, else UDP multicast (isolated netns)
  channel: ''
run:
  kind: resilience
  seed: 1
  limits:
    time_s: 120.0
    ready_s: 60.0
evaluation:
  w1: 1.0
  w2: 1.0
