"""A scripted vehicle ahead: the lead source that needs no SUMO (unit tests, the lockstep).

Times are after t0, the moment the ego's odometry first reaches s = 0 (the signal's own
anchor), so a script means the same in the lockstep and in the full graph, where the ego
waits at s0 for the ECU first. The lead appears `appear_s` after t0, either `gap_m` ahead of the ego's front
(placement 'gap': a cut-in, or a vehicle met on the road) or with its rear at `position_m`
(placement 'position': a vehicle standing in a queue), at `speed`. A cut-in is scaled to
the ego it cuts in on: `gap_time_s` × the ego's speed is added to the gap and
`speed_share` × the ego's speed to the lead's speed (a lane change at a time gap, as
drivers make them, not one no brakes could survive). It then keeps its speed, except for two speed changes: at
`change1_s` it goes to `change1_speed` at `change1_rate` (m/s², either way), and likewise
at `change2_s`. Hard braking is a change to 0 at 4 m/s²; a queue that discharges is a
standing lead whose first change is to the road's speed after the green began.

What a source reports is `lead(now)`: the measured state with eco_common.lead's default
prediction (constant acceleration, as a perception stack would extrapolate), never the
script's own future. `lead_record` keeps the lead's true trajectory (the judge's).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from eco_common.lead import DEFAULT_LENGTH_M, LeadPrediction, LeadSample, predict
from eco_common.trajectory import OdomSample

SCRIPT_DT_S = 0.01
PLACEMENTS = ('gap', 'position')


@dataclass(frozen=True)
class LeadScriptConfig:
    appear_s: float = 0.0
    placement: str = 'gap'           # 'gap': gap_m ahead of the ego; 'position': position_m
    gap_m: float = 25.0
    gap_time_s: float = 0.0          # + this × the ego's speed (placement 'gap')
    position_m: float = 150.0
    speed: float = 10.0
    speed_share: float = 0.0         # + this × the ego's speed
    change1_s: float = -1.0          # < 0: no change
    change1_speed: float = 0.0
    change1_rate: float = 4.0
    change2_s: float = -1.0
    change2_speed: float = 10.0
    change2_rate: float = 1.5
    length: float = DEFAULT_LENGTH_M
    vehicle_id: str = 'lead'

    def __post_init__(self):
        problems = []
        for name in ('appear_s', 'gap_m', 'gap_time_s', 'speed', 'speed_share',
                     'change1_speed', 'change2_speed'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                problems.append(f'{name} must be finite and >= 0, got {value}')
        for name in ('change1_rate', 'change2_rate', 'length'):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                problems.append(f'{name} must be finite and > 0, got {value}')
        if self.placement not in PLACEMENTS:
            problems.append(f'placement must be one of {", ".join(PLACEMENTS)}, got '
                            f'{self.placement!r}')
        if not math.isfinite(self.position_m):
            problems.append(f'position_m must be finite, got {self.position_m}')
        if problems:
            raise ValueError('invalid lead script: ' + '; '.join(problems))


@dataclass
class ScriptedLead:
    config: LeadScriptConfig
    lead_record: list[LeadSample] = field(default_factory=list)

    def __post_init__(self):
        self._ego_s: float | None = None
        self._ego_v = 0.0
        self._state: tuple[float, float, float, float] | None = None  # t, s, v, a
        self.t0: float | None = None   # the script's clock starts when the ego reaches s = 0

    def on_odom(self, sample: OdomSample) -> None:
        self._ego_s, self._ego_v = float(sample.s), max(float(sample.v), 0.0)
        if self.t0 is None and sample.s >= 0.0:
            self.t0 = float(sample.t)

    def _target(self, t: float) -> tuple[float, float] | None:
        """(speed, rate) the script drives towards at t, or None (keep the speed)."""
        c = self.config
        rel = t - self.t0
        if c.change2_s >= 0 and rel >= c.change2_s:
            return c.change2_speed, c.change2_rate
        if c.change1_s >= 0 and rel >= c.change1_s:
            return c.change1_speed, c.change1_rate
        return None

    def advance(self, now: float) -> None:
        c = self.config
        if self._state is None:
            if self.t0 is None or now - self.t0 < c.appear_s - 1e-9:
                return
            if c.placement == 'gap':
                s0 = self._ego_s + c.gap_m + c.gap_time_s * self._ego_v
            else:
                s0 = c.position_m
            self._state = (now, s0, c.speed + c.speed_share * self._ego_v, 0.0)
            self._keep(now)
            return
        t, s, v, _a = self._state
        while t < now - 1e-9:
            step = min(SCRIPT_DT_S, now - t)
            target = self._target(t)
            a = 0.0
            if target is not None:
                speed, rate = target
                if abs(speed - v) > 1e-9:
                    a = math.copysign(min(rate, abs(speed - v) / step), speed - v)
            v_next = max(v + a * step, 0.0)
            s += 0.5 * (v + v_next) * step
            v, t = v_next, t + step
            self._state = (t, s, v, a)
        self._keep(now)

    def _keep(self, now: float) -> None:
        t, s, v, a = self._state
        if not self.lead_record or self.lead_record[-1].t < t - 1e-9:
            self.lead_record.append(LeadSample(round(t, 9), s, v, a, self.config.length,
                                          self.config.vehicle_id))

    def lead(self, now: float) -> LeadPrediction | None:
        """The measured lead at `now` with the default prediction; None before it appears."""
        self.advance(now)
        if self._state is None:
            return None
        t, s, v, a = self._state
        return predict(s, v, a, self.config.length, t, source='script')
