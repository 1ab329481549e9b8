# Resilience campaign of the reference experiment (METHOD.md): scenarios 1-4, the actuated
# signal extends the red by 0, 2, 4 and 6 s (MUTCD range), revealed as the vehicle arrives
# (50 m before the stop line), each run with both eco planners. Every run yields G.
name: paper-resilience
kind: resilience
description: Scenarios 1-4, red extension 0/2/4/6 s revealed on arrival, G per run
base_card: ../cards/default.yaml
planners: [optimization, analytical]
# One seed for the whole campaign: both planners face the same draws in each scenario.
seed: 1
tests:
  - id: s1
    label: Scenario 1 (+0 s)
    overrides: {scenario.red_extension.seconds: 0.0}
  - id: s2
    label: Scenario 2 (+2 s)
    overrides: {scenario.red_extension.seconds: 2.0}
  - id: s3
    label: Scenario 3 (+4 s)
    overrides: {scenario.red_extension.seconds: 4.0}
  - id: s4
    label: Scenario 4 (+6 s)
    overrides: {scenario.red_extension.seconds: 6.0}
