# Robustness campaign of the reference experiment (METHOD.md): the signal stays as
# planned (no extension, clean V2X) and the execution is disturbed inside the vehicle,
# with the paper-vehicle ladder of growing internal disturbance (config/ladders.yaml, the
# one definition of every ladder step; METHOD.md "Disturbance ladders" gives its
# calibration: optimization-planner position RMSE 1.2 / 1.9 / 2.2 m against the reference
# vehicle's 0.7-2.5 m). Each step grows every source together: dead time, actuator lag, a
# weak actuator gain (pedal-map mismatch), an unmodelled uphill grade, sensor noise and an
# IMU bias. The gentler original ladder is `bench` (light, medium, heavy): run it with
# tests' `disturbance: light|medium|heavy`. Every run yields R.
name: paper-robustness
kind: robustness
description: Tests 1-3, fixed signal, paper-vehicle disturbance ladder, R per run
base_card: ../cards/default.yaml
planners: [optimization, analytical]
seed: 1
base_overrides:
  run.kind: robustness
  scenario.red_extension.seconds: 0.0
tests:
  - id: t1
    label: Test 1 (paper-vehicle-1)
    disturbance: paper-vehicle-1
  - id: t2
    label: Test 2 (paper-vehicle-2)
    disturbance: paper-vehicle-2
  - id: t3
    label: Test 3 (paper-vehicle-3)
    disturbance: paper-vehicle-3
