# GENERATED from the ParamSpecs of eco_planner_node (eco_planner_pkg.parameters:NODE_PARAMS,
# eco_planner_pkg.plugins.analytical:AnalyticalPlanner.parameters,
# eco_planner_pkg.plugins.external:ExternalPlanner.parameters,
# eco_planner_pkg.plugins.optimization:OptimizationPlanner.parameters,
# eco_planner_pkg.plugins.stop_and_go:StopAndGoPlanner.parameters): do not edit. To change a
# default, description or range, edit the spec and run
#   eco-params --write
# (`eco-params --check`, run by tests/test_param_files.py, fails while this file is not what the
# specs generate).
# Above each parameter: its description; [min, max]; choices; read-only.
eco_planner_node:
  ros__parameters:
    # planner plugin (entry point in eco_planner.planners); read-only
    planner: optimization
    # δ: time between two plans (s); [0.01, 10.0]; read-only
    replan_period: 0.1
    # Δt: sample step of the plans (s); [0.01, 1.0]; read-only
    dt: 0.1
    # a SPaT document older than this (s, by its stamp) is stale; [0.05, 60.0]
    spat_timeout: 1.0
    # a /spat document larger than this (bytes, UTF-8) is rejected before parsing; [1024,
    #   16777216]; read-only
    spat_max_bytes: 65536
    # a SPaT trust fault (a second publisher, an inconsistent document) holds this long after its
    #   last evidence (s): a stop is planned meanwhile; [0.1, 60.0]
    spat_fault_hold: 2.0
    # a plugin call slower than this (ms, wall time) is not used: the bench's fallback plan is
    #   published for that cycle; [1.0, 60000.0]
    plan_deadline_ms: 80.0
    contract:
      # a plan must cover this much time (s) or reach the exit point, else the bench's fallback is
      #   published (eco_planner_pkg.contract); [0.1, 600.0]; read-only
      min_horizon_s: 2.0
    # an ego state older than this (s) gives no plan; [0.01, 10.0]
    ego_timeout: 0.5
    # SPaT signal group of the approach (-1: the first group); [-1, 1000000]
    signal_group: -1
    # plan with max_end of red and min_end of green
    conservative: false
    # wait at the line on flashing red / dark (s); [0.0, 60.0]
    stop_dwell: 2.0
    continuity:
      # start each plan on the previous one while the vehicle follows it (else from the measured
      #   state)
      enabled: true
      # measured s further than this from the previous plan (m) restarts from the measurement;
      #   [0.01, 100.0]
      max_position_error: 1.0
      # measured v further than this from the previous plan (m/s) restarts from the measurement;
      #   [0.01, 100.0]
      max_speed_error: 1.0
    # plan to cross no earlier than this after green begins (s): keeps a tracking lead from
    #   crossing on red; [0.0, 5.0]
    green_start_margin: 0.3
    # a lead not reported again within this is lost and assumed braking at lead_lost_decel from its
    #   last state (s); [0.05, 5.0]; read-only
    lead_timeout_s: 0.5
    # the braking a lost lead is assumed to do (m/s²); [0.5, 12.0]; read-only
    lead_lost_decel: 8.0
    # uninterrupted free-road reports needed before a lost lead is let go (s); [0.0, 30.0];
    #   read-only
    lead_clear_after_s: 1.0
    # expected (cruise) speed (m/s); [0.5, 60.0]; read-only
    v_exp: 10.0
    # speed limit (m/s); <= 0 means v_exp + 1; [-1.0, 70.0]; read-only
    v_max: -1.0
    # deceleration limit (m/s²); [-10.0, -0.1]; read-only
    a_min: -2.0
    # acceleration limit (m/s²); [0.1, 10.0]; read-only
    a_max: 2.0
    # jerk lower limit (m/s³); [-20.0, -0.01]; read-only
    j_min: -0.5
    # jerk upper limit (m/s³); [0.01, 20.0]; read-only
    j_max: 0.5
    # stop line position s (m); [1.0, 10000.0]; read-only
    stop_line: 160.0
    # end of the test (s of the far side, m); [1.0, 10000.0]; read-only
    exit_s: 190.0
    analytical:
      # plan length (s); the plan also ends past exit_s; [5.0, 600.0]; read-only
      horizon: 60.0
      # an arrival must leave this much green before the window ends (s); [0.0, 30.0]; read-only
      window_margin: 0.0
    external:
      # an external plan older than this at the call (s, by its stamp) is not used: the bench falls
      #   back; [0.05, 5.0]; read-only
      max_age: 0.3
    optimization:
      # fixed horizon N (steps of dt); the solver is built once for it; [20, 2000]; read-only
      horizon_steps: 360
      # the first stages of the horizon are steps of dt, this many of them (the plan that is
      #   executed); horizon_steps or more: a uniform grid; [1, 2000]; read-only
      fine_steps: 10
      # after the fine ones, the stages are this many steps of dt long, one of them shortened so
      #   that a node is on the arrival (1: a uniform grid); [1, 10]; read-only
      coarse_steps: 5
      # solver: hpipm (structure-exploiting IPM, default), osqp, or ipopt (built-once NLP, for
      #   comparison); one of: hpipm, osqp, ipopt; read-only
      qp_solver: hpipm
      # residual tolerance of the QP solver; [1e-10, 0.01]; read-only
      tol: 0.0003
      # iteration cap of the solver (bounds the solve time); [5, 5000]; read-only
      iter_max: 50
      # HPIPM initial barrier parameter (0: HPIPM default); [0.0, 1000000.0]; read-only
      mu0: 0.0
      # a solve slower than this is discarded for the analytical plan (flagged fallback); [0.1,
      #   10000.0]; read-only
      deadline_ms: 25.0
      # when t_p - t_e is below this (s) the arrival time is left free (no terminal condition at
      #   the edge of feasibility); [0.0, 30.0]; read-only
      free_arrival_margin: 1.0
      # weight of (v - v_exp)² after the departure step, per (m/s)² s; [0.0, 100.0]; read-only
      w_speed: 0.05
      # weight of j², per (m/s³)²; [0.0, 1.0]; read-only
      w_jerk: 1.0e-06
      # objective scaling for the solver; [1.0, 100000000.0]; read-only
      cost_scale: 10000.0
      # the arrival speed may be this much below v_p (m/s) when v_p is not reachable; 0 is the hard
      #   terminal condition of METHOD.md (infeasible QP -> fallback); [0.0, 100.0]; read-only
      arrival_speed_tolerance: 100.0
      # reward per m/s of arrival speed (keeps it at v_p when reachable); [0.0, 1000.0]; read-only
      w_arrival_speed: 0.1
      # an arrival must leave this much green before the window ends (s); [0.0, 30.0]; read-only
      window_margin: 0.0
      # fuel model α; [0.0, 10.0]; read-only
      alpha: 0.15
      # fuel model β; [0.0, 10.0]; read-only
      beta: 0.0025
      # fuel model γ; [0.0, 10.0]; read-only
      gamma: 6.0e-05
      # fuel model θ; [-10.0, 10.0]; read-only
      theta: 0.00035
      # fuel model η; [0.0, 10.0]; read-only
      eta: 0.0004
    stop_and_go:
      # plan length (s); the plan also ends past exit_s; [5.0, 600.0]; read-only
      horizon: 60.0
      # deceleration (m/s², positive) at which the driver starts braking for a red; the stop itself
      #   may use up to |a_min|; [0.1, 10.0]; read-only
      comfort_decel: 1.5
      # wait at the line for flashing red / dark (s); [0.0, 30.0]; read-only
      stop_dwell: 2.0
