"""eco_planner_node's parameters: one ParamSpec table, the one place their defaults are written.

The node declares them, and the chosen plugin's `parameters` (read-only ParamSpec rows too)
under '<plugin>.'; the ROS-free planner cycle (cycle.py) and the lockstep simulator read the
same tables, so a setting means the same thing with and without ROS. config/planner.yaml is
generated from NODE_PARAMS and the shipped plugins' tables (`eco-params --write`).
"""
from __future__ import annotations

from eco_common.lead_params import LEAD_INPUT_PARAMS
from eco_common.params import ParamSpec
from eco_common.spat_codec import MAX_DOCUMENT_BYTES
from eco_common.spat_trust import DEFAULT_CLEAR_AFTER_S

from eco_planner_pkg.plugin_api import DEFAULT_GREEN_START_MARGIN, PlannerLimits

NODE_NAME = 'eco_planner_node'

# The limits' defaults are PlannerLimits' (METHOD.md), which a plugin built without the node
# gets too; v_max is -1.0 here (a ROS parameter cannot be None), meaning v_exp + 1 as there.
NODE_PARAMS = (
    ParamSpec('planner', 'optimization', 'planner plugin (entry point in eco_planner.planners)',
              read_only=True),
    ParamSpec('replan_period', 0.1, 'δ: time between two plans (s)', 0.01, 10.0, read_only=True),
    ParamSpec('dt', PlannerLimits.dt, 'Δt: sample step of the plans (s)', 0.01, 1.0,
              read_only=True),
    ParamSpec('spat_timeout', 1.0, 'a SPaT document older than this (s, by its stamp) is stale',
              0.05, 60.0),
    ParamSpec('spat_max_bytes', MAX_DOCUMENT_BYTES, 'a /spat document larger than this (bytes, '
              'UTF-8) is rejected before parsing', 1024, 16 * 1024 * 1024, read_only=True),
    ParamSpec('spat_fault_hold', DEFAULT_CLEAR_AFTER_S, 'a SPaT trust fault (a second '
              'publisher, an inconsistent document) holds this long after its last evidence '
              '(s): a stop is planned meanwhile', 0.1, 60.0),
    ParamSpec('plan_deadline_ms', 80.0, "a plugin call slower than this (ms, wall time) is "
              "not used: the bench's fallback plan is published for that cycle", 1.0, 60000.0),
    ParamSpec('contract.min_horizon_s', 2.0, 'a plan must cover this much time (s) or reach '
              "the exit point, else the bench's fallback is published (eco_planner_pkg."
              'contract)', 0.1, 600.0, read_only=True),
    ParamSpec('ego_timeout', 0.5, 'an ego state older than this (s) gives no plan', 0.01, 10.0),
    ParamSpec('signal_group', -1, 'SPaT signal group of the approach (-1: the first group)',
              -1, 1_000_000),
    ParamSpec('conservative', False, 'plan with max_end of red and min_end of green'),
    ParamSpec('stop_dwell', 2.0, 'wait at the line on flashing red / dark (s)', 0.0, 60.0),
    ParamSpec('continuity.enabled', True, 'start each plan on the previous one while the '
              'vehicle follows it (else from the measured state)'),
    ParamSpec('continuity.max_position_error', 1.0, 'measured s further than this from the '
              'previous plan (m) restarts from the measurement', 0.01, 100.0),
    ParamSpec('continuity.max_speed_error', 1.0, 'measured v further than this from the '
              'previous plan (m/s) restarts from the measurement', 0.01, 100.0),
    ParamSpec('green_start_margin', DEFAULT_GREEN_START_MARGIN, 'plan to cross no earlier '
              'than this after green begins (s): keeps a tracking lead from crossing on red',
              0.0, 5.0),
    *LEAD_INPUT_PARAMS,   # the vehicle ahead (eco_common.lead.LeadInput), as the tracker
    ParamSpec('v_exp', PlannerLimits.v_exp, 'expected (cruise) speed (m/s)', 0.5, 60.0,
              read_only=True),
    ParamSpec('v_max', -1.0, 'speed limit (m/s); <= 0 means v_exp + 1', -1.0, 70.0,
              read_only=True),
    ParamSpec('a_min', PlannerLimits.a_min, 'deceleration limit (m/s²)', -10.0, -0.1,
              read_only=True),
    ParamSpec('a_max', PlannerLimits.a_max, 'acceleration limit (m/s²)', 0.1, 10.0,
              read_only=True),
    ParamSpec('j_min', PlannerLimits.j_min, 'jerk lower limit (m/s³)', -20.0, -0.01,
              read_only=True),
    ParamSpec('j_max', PlannerLimits.j_max, 'jerk upper limit (m/s³)', 0.01, 20.0,
              read_only=True),
    ParamSpec('stop_line', PlannerLimits.stop_line, 'stop line position s (m)', 1.0, 10000.0,
              read_only=True),
    ParamSpec('exit_s', PlannerLimits.exit_s, 'end of the test (s of the far side, m)', 1.0,
              10000.0, read_only=True),
)

# The PlannerLimits fields among the node parameters; they are passed to the plugin.
LIMIT_KEYS = ('v_exp', 'v_max', 'a_min', 'a_max', 'j_min', 'j_max', 'stop_line', 'exit_s', 'dt')
