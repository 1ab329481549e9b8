# Resilience behind a queue at SUMO's actuated intersection (issue 23): vehicles on the
# ego's own movement at three levels (veh/h, W-E); the nearest one ahead is the lead every
# planner is told of (API 3) and the tracker's gap layer keeps. J^B follows the same lead.
# Each run yields G; with --repeat N the report gives E[G] with its interval per level, and
# the collisions and minimum time gaps. Needs make setup-sumo.
name: sumo-queue
kind: resilience
description: SUMO queue on the ego's movement at 300/600/900 veh/h, G per run
base_card: ../cards/sumo-queue.yaml
planners: [optimization, analytical]
seed: 1
tests:
  - id: q300
    label: queue 300 veh/h
    overrides: {scenario.signal.sumo.queue_vph: 300}
  - id: q600
    label: queue 600 veh/h
    overrides: {scenario.signal.sumo.queue_vph: 600}
  - id: q900
    label: queue 900 veh/h
    overrides: {scenario.signal.sumo.queue_vph: 900}
