# A scripted vehicle ahead brakes hard (issue 23): it drives 10 m ahead of the ego at the
# entry speed, brakes at 4 m/s² to a stop 6 s after t0, stands 3 s, and drives on to
# 8 m/s. The tracker's gap layer (eco_control_pkg.gap) must keep every planner off it; the
# monitor FAILs a collision (exit 11). Times are after t0 (the ego at s = 0).
name: lead-hard-braking
description: Scripted lead braking at 4 m/s² to a stop, optimization planner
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
      appear_s: 0.0
      placement: gap
      gap_m: 10.0
      speed: 5.0
      change1_s: 6.0
      change1_speed: 0.0
      change1_rate: 4.0
      change2_s: 10.25
      change2_speed: 8.0
      change2_rate: 1.5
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
