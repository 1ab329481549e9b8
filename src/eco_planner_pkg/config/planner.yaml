# Defaults of eco_planner_node (every value is a ParamSpec in eco_planner_pkg/node.py and
# the plugins' `parameters`; ranges and descriptions are there).
eco_planner_node:
  ros__parameters:
    planner: optimization        # stop_and_go | analytical | optimization
    replan_period: 0.1           # δ (s)
    dt: 0.1                      # Δt (s)
    spat_timeout: 1.0            # s; older SPaT (by stamp) -> stop at the line
    spat_max_bytes: 65536        # bytes; a larger /spat document is rejected unparsed
    spat_fault_hold: 2.0         # s; SPaT trust fault (2nd publisher, inconsistency) -> stop
    ego_timeout: 0.5             # s; older ego state -> no plan, ERROR
    signal_group: -1             # -1: first group of the document
    conservative: false          # true: red until max_end, green until min_end
    stop_dwell: 2.0              # s at the line on flashing red / dark
    green_start_margin: 0.3      # s: cross no earlier than this after green begins
    continuity.enabled: true     # start each plan on the previous one while it is followed
    continuity.max_position_error: 1.0   # m; further off: restart from the measured state
    continuity.max_speed_error: 1.0      # m/s
    v_exp: 10.0
    v_max: -1.0                  # <= 0: v_exp + 1
    a_min: -2.0
    a_max: 2.0
    j_min: -0.5
    j_max: 0.5
    stop_line: 160.0
    exit_s: 190.0
    optimization:
      horizon_steps: 360          # 36 s: the reference arrival (34.8 s + green_start_margin) from t0 fits
      qp_solver: hpipm
      tol: 3.0e-4
      iter_max: 50
      deadline_ms: 25.0
      free_arrival_margin: 1.0
      w_speed: 0.05
      w_jerk: 1.0e-6
      cost_scale: 1.0e+4       # the exponent sign: YAML 1.1 (PyYAML) reads 1.0e4 as a string
      arrival_speed_tolerance: 100.0
      w_arrival_speed: 0.1
      mu0: 0.0
      window_margin: 0.0
      alpha: 0.15
      beta: 0.0025
      gamma: 0.00006
      theta: 0.00035
      eta: 0.0004
    analytical:
      horizon: 60.0
      window_margin: 0.0
    stop_and_go:
      horizon: 60.0
      comfort_decel: 1.5
      stop_dwell: 2.0
