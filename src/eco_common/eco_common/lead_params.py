"""The parameters of a LeadInput (eco_common.lead), declared by every node that keeps one
(the tracker, the planner): one table, so both judge a lead alike. A module of its own so
that eco_common.lead stays free of the parameter machinery (eco_bag reads leads without
ROS)."""
from __future__ import annotations

from eco_common.lead import LEAD_CLEAR_AFTER_S, LEAD_LOST_DECEL, LEAD_TIMEOUT_S, LeadInput
from eco_common.params import ParamSpec

LEAD_INPUT_PARAMS = (
    ParamSpec('lead_timeout_s', LEAD_TIMEOUT_S, 'a lead not reported again within this is '
              'lost and assumed braking at lead_lost_decel from its last state (s)', 0.05, 5.0,
              read_only=True),
    ParamSpec('lead_lost_decel', LEAD_LOST_DECEL, 'the braking a lost lead is assumed to '
              'do (m/s²)', 0.5, 12.0, read_only=True),
    ParamSpec('lead_clear_after_s', LEAD_CLEAR_AFTER_S, 'uninterrupted free-road reports '
              'needed before a lost lead is let go (s)', 0.0, 30.0, read_only=True),
)


def lead_input_from(values) -> LeadInput:
    """The LeadInput of a node's (validated) LEAD_INPUT_PARAMS values."""
    return LeadInput(float(values['lead_timeout_s']), float(values['lead_lost_decel']),
                     float(values['lead_clear_after_s']))
