# The scripted vehicles ahead (issue 23), one campaign: the hard-braking lead of
# cards/lead-hard-braking.yaml, a cut-in and a vehicle standing in the queue (the same
# scripts as cards/lead-cut-in.yaml and cards/lead-queue.yaml, as overrides of it). No SUMO.
name: vehicles-ahead
kind: resilience
description: scripted lead braking hard, cutting in, standing in the queue
base_card: ../cards/lead-hard-braking.yaml
planners: [optimization, analytical, stop_and_go]
seed: 1
tests:
  - id: hard-braking
    label: lead brakes at 4 m/s² to a stop
    overrides: {}
  - id: cut-in
    label: cut-in at a 0.5 s time gap
    overrides: {scenario.lead.script.appear_s: 12.0, scenario.lead.script.gap_m: 2.0,
                scenario.lead.script.gap_time_s: 0.5, scenario.lead.script.speed: 0.0,
                scenario.lead.script.speed_share: 0.8, scenario.lead.script.change1_s: 12.0,
                scenario.lead.script.change1_speed: 10.0, scenario.lead.script.change1_rate: 1.0,
                scenario.lead.script.change2_s: -1.0}
  - id: queue
    label: a vehicle standing in the queue
    overrides: {scenario.lead.script.placement: position, scenario.lead.script.position_m: 151.0,
                scenario.lead.script.speed: 0.0, scenario.lead.script.change1_s: 36.8,
                scenario.lead.script.change1_speed: 10.0, scenario.lead.script.change1_rate: 1.5,
                scenario.lead.script.change2_s: -1.0}
