# Resilience at SUMO's actuated intersection (issue 22): the ego's red is the major road's
# green, extended by its cross traffic at three demand levels (veh/h through the major road,
# both directions). The extension is whatever SUMO's controller dealt: the realised
# extensions are in the rows (realised_extension_s) and the lockstep summary. Each run
# yields G, judged by the signal SUMO showed. Needs make setup-sumo.
name: sumo-actuated
kind: resilience
description: SUMO actuated intersection, major road demand 300/900/1500 veh/h, G per run
base_card: ../cards/sumo-actuated.yaml
planners: [optimization, analytical]
seed: 1
tests:
  - id: d300
    label: 300 veh/h
    overrides: {scenario.signal.sumo.major_vph: 300}
  - id: d900
    label: 900 veh/h
    overrides: {scenario.signal.sumo.major_vph: 900}
  - id: d1500
    label: 1500 veh/h
    overrides: {scenario.signal.sumo.major_vph: 1500}
