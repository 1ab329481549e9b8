"""Where a new plan starts: on the previous plan while the vehicle follows it.

Restarting every plan from the measured state leaves the tracker no error to act on: each
new reference begins where the vehicle already is, so an unmodelled force (grade, a weak
actuator) is never fed back. It is fed forward instead, through the measured acceleration
that seeds the next jerk-limited plan. With a 1 % grade the plans then decayed to a crawl
while the tracking RMSE read 0.6 mm. Starting from the previous plan at `now`, while the
measurement is within tolerance of it, keeps the plans consistent with each other and lets
the tracker's feedback do its work. Beyond the tolerance (a disengage, a disturbance the
tracker cannot follow, the first plan) the plan restarts from the measured state.
"""
from __future__ import annotations

from dataclasses import dataclass

from eco_common.trajectory import EgoState, Trajectory


@dataclass(frozen=True)
class ContinuityConfig:
    enabled: bool = True
    max_position_error: float = 1.0   # m: the measured s against the previous plan
    max_speed_error: float = 1.0      # m/s

    def __post_init__(self):
        if not (self.max_position_error > 0 and self.max_speed_error > 0):
            raise ValueError('continuity tolerances must be positive')


@dataclass(frozen=True)
class ReplanStart:
    state: EgoState
    continued: bool      # True: taken from the previous plan
    reason: str          # why the measured state was used, when it was


def replan_start(measured: EgoState, previous: Trajectory | None, now: float,
                 cfg: ContinuityConfig) -> ReplanStart:
    if not cfg.enabled:
        return ReplanStart(measured, False, 'continuity off')
    if previous is None:
        return ReplanStart(measured, False, 'no previous plan')
    if not (previous.t[0] <= measured.stamp and now <= previous.end_time):
        return ReplanStart(measured, False, 'previous plan does not cover now')
    expected = previous.sample(measured.stamp)
    e_s, e_v = measured.s - expected.s, measured.v - expected.v
    if abs(e_s) > cfg.max_position_error or abs(e_v) > cfg.max_speed_error:
        return ReplanStart(measured, False,
                           f'off the previous plan (e_s {e_s:+.2f} m, e_v {e_v:+.2f} m/s)')
    on_plan = previous.sample(now)
    return ReplanStart(EgoState(on_plan.s, on_plan.v, on_plan.a, now), True, '')
