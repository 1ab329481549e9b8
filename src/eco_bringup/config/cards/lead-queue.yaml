# A vehicle standing in the queue at the red (issue 23): its rear 9 m before the stop line
# from t0 on; it starts 2 s after the red's end (a start-up lost time) and drives off at
# 1.5 m/s² to 10 m/s. Planners of API 3 plan their arrival behind its discharge.
name: lead-queue
description: Scripted queued vehicle at the stop line, optimization planner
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
      placement: position
      position_m: 151.0
      speed: 0.0
      change1_s: 36.8
      change1_speed: 10.0
      change1_rate: 1.5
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
