"""The tracker's gap layer: time-gap and collision protection against the vehicle ahead.

It acts on the acceleration command after the feed-forward, PID and the stop-line envelope
(eco_control_pkg.envelope), every control step, in the ROS-free core, and only ever lowers
the command, in the spirit of an ACC envelope. The lead is what `eco_common.lead.LeadInput`
assumes (a lost lead brakes at its limit from its last state). Both the ego and the lead are
taken τ ahead (the tracker's delay compensation: the ego with the commands in its pipe, the
lead along its prediction), as the stop-line guard does.

Two caps, the lower of which binds:

    time gap (a constant-time-gap ACC law, as a cap):
        a ≤ k_gap·(gap − d_min − h_target·v̂) + k_speed·(v_lead − v̂)
    collision (the braking envelope against a lead that brakes at lead_decel, after the
    ego's response time τr = guard_delay_s in which it keeps its positive acceleration):
        room = gap − d_min − s_τr + v_lead²/(2·lead_decel)
        inside (v_τr ≤ sqrt(2·brake_decel·room)): a ≤ (v_allowed − v_τr)/governor_time_s
        outside: brake with what the stop behind the lead's stopping point needs,
                 v_τr²/(2·room), up to max_decel

`h_target` (1.3 s) lies between the floor the monitor judges (FLOOR_TIME_GAP_S, 1 s) and the
gap the bench's planners plan (FOLLOW_TIME_GAP_S, 1.5 s): a planner that keeps its own rule
does not wake the layer, one that ignores the lead is held above the floor. Every step a cap
binds is counted (GAP or GAP_BRAKE), never silent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from eco_common.lead import FLOOR_MIN_GAP_M, LEAD_LOST_DECEL, LeadPrediction


@dataclass(frozen=True)
class GapConfig:
    min_gap_m: float = FLOOR_MIN_GAP_M   # d_min: the gap never given up, standing or moving
    time_gap_s: float = 1.3              # h_target: the time gap the ACC law holds
    k_gap: float = 0.3                   # (m/s²)/m on the gap error
    k_speed: float = 0.8                 # (m/s²)/(m/s) on the speed difference
    brake_decel: float = 3.0             # the braking envelope's deceleration (m/s²)
    max_decel: float = 4.0               # the strongest braking the layer commands (m/s²)
    lead_decel: float = LEAD_LOST_DECEL  # how hard the lead is assumed able to brake (m/s²)


def gap_cap(now: float, s_pred: float, v_pred: float, a_now: float, lead: LeadPrediction,
            cfg: GapConfig, delay_s: float, response_s: float,
            governor_time_s: float) -> tuple[float, float, bool]:
    """(the cap on the command, the gap τ ahead, whether the collision envelope set it).

    `delay_s` is the tracker's delay compensation (where s_pred, v_pred are), `response_s`
    the actuator response time the envelope allows before braking bites."""
    s_lead, v_lead = lead.at(now + delay_s)
    v = max(v_pred, 0.0)
    gap = s_lead - s_pred
    acc = cfg.k_gap * (gap - cfg.min_gap_m - cfg.time_gap_s * v) + cfg.k_speed * (v_lead - v)
    carry = max(a_now, 0.0)
    v_r = v + carry * response_s
    s_r = v * response_s + 0.5 * carry * response_s * response_s
    room = gap - cfg.min_gap_m - s_r + v_lead * v_lead / (2.0 * cfg.lead_decel)
    v_allowed = math.sqrt(2.0 * cfg.brake_decel * max(room, 0.0))
    if v_r <= v_allowed:
        collision = (v_allowed - v_r) / governor_time_s
    else:
        needed = v_r * v_r / (2.0 * room) if room > 0 else math.inf
        collision = -min(needed, cfg.max_decel)
    if collision < acc:
        return collision, gap, True
    return max(acc, -cfg.max_decel), gap, False
