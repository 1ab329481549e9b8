# The whole V2X chain (issue 24): spat_sim is the RSU, sending each SPaT as an ETSI SPATEM
# datagram over UDP; v2x_bridge_node decodes it and publishes /spat; the planner and the
# tracker take it from there. The RSU's clock reads 0.8 s behind the vehicle's, so the
# bridge measures that offset from the messages' times and corrects it (/v2x/status says
# what it measured). A 4 s red extension is revealed on arrival, so G measures the chain.
# The same run without the chain: eco-run this card with
#   --set scenario.v2x.transport=ros --set scenario.v2x.clock_offset_s=0
name: v2x-spatem
description: SPaT through ETSI SPATEM over UDP and the V2X bridge, 0.8 s clock offset, 4 s red extension
scenario:
  stop_line: 160.0          # m from the zone entry
  exit_distance: 30.0       # m past the stop line: the end of the test and of the window
  signal:
    red_s: 34.8
    green_s: 55.1
    yellow_s: 3.2
    anchor: t0              # red begins as the vehicle crosses s = 0
  red_extension:
    seconds: 4.0
    trigger: arrival        # revealed as the vehicle arrives ...
    distance: 50.0          # ... within 50 m of the stop line
  v2x:
    period_s: 0.1
    transport: etsi_spatem  # spat_sim -> UDP -> v2x_bridge_node -> /spat
    station_id: 1001
    clock_offset_s: 0.8     # the RSU's clock is 0.8 s behind the vehicle's
    clock_mode: measured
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
