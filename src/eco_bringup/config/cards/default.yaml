# The reference experiment (METHOD.md), scenario 1: NGSIM Peachtree geometry and timing,
# no red extension, the optimization planner. `make demo` runs this card.
# Every field and its default: docs/packages/eco_bringup.md, or `eco-run --schema`.
name: default
description: Reference scenario 1 (no red extension), optimization planner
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
