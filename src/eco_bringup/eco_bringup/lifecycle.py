"""The test lifecycle as a pure state machine fed with vehicle samples.

It finds t0 (the crossing of s = 0, eco_common.crossing), applies the end condition (s >= exit point, or the time
limit), and checks every odometry sample (control rate) for a red-light violation: a
crossing of s = stop_line while the signal, at the interpolated crossing time, is not
green. The signal used for that check is the ground truth (the SPaT the vehicle receives
may be late, lossy or noisy on purpose).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from eco_common.crossing import crossing_between, reached
from eco_common.trajectory import OdomSample

from eco_bringup.card import Card

# How a lockstep run ended (LockstepResult.end_reason, the sweep's end_reason column); a
# time limit before the exit point fails the run as eco-run's TIMEOUT does (outcome.py)
END_EXIT = 'exit point reached'
END_TIMEOUT = 'time limit expired before the exit point'
END_TIME_LIMIT = 'time limit reached (end_on_exit false)'


class SignalTruth:
    """The signal as it actually runs: spat_sim's own generator, fed the same odometry.

    Using spat_sim's pure core (not a re-implementation) means the violation check and
    the signal the planner sees can never disagree about when the red ends or whether
    the extension fired; the V2X channel's degradation is deliberately not applied.
    """

    def __init__(self, spat_params: dict, start_time: float):
        from spat_sim.factory import make_generator
        # the very flat parameters spat_sim_node is started with (node_params(card)['spat'])
        self.generator = make_generator(spat_params, start_time)

    def observe(self, t: float, s: float, v: float) -> None:
        self.generator.on_odom(OdomSample(t, s, v))
        self.generator.advance(t)  # fires a time-triggered extension that is due

    def state_at(self, t: float) -> str:
        return self.generator.timeline.phase_at(t).state

    def green_margin(self, t: float) -> float:
        """Seconds after the green began (>= 0), or before the next green (< 0)."""
        phase = self.generator.timeline.phase_at(t)
        if phase.state == 'green':
            return t - phase.start
        if phase.state == 'red':
            return t - phase.end
        return t - self.generator.timeline.phase_at(phase.end + 1e-6).end  # yellow: next red

    @property
    def extension_fired(self) -> bool:
        return bool(self.generator.actuator.fired)


class RecordedTruth:
    """The signal SUMO showed (eco_common.signal_truth.SignalRecord): with `source: sumo`
    there is one signal, spat_sim's, and this is its record, never what it predicted.
    In the lockstep `advance(t)` brings SUMO past t first; the monitor's record comes
    from /spat/truth and is final only up to `final_until` (the judge waits for it)."""

    def __init__(self, record, advance=None):
        self.record = record
        self._advance = advance

    @property
    def final_until(self) -> float:
        return self.record.final_until

    def observe(self, t: float, s: float, v: float) -> None:
        if self._advance is not None:
            self._advance(t)

    def state_at(self, t: float) -> str:
        return self.record.state_at(t)

    def green_margin(self, t: float) -> float:
        return self.record.green_margin(t)

    @property
    def extension_fired(self) -> bool:
        return False  # SUMO's controller extends its greens itself; no card extension fires


@dataclass(frozen=True)
class Violation:
    time: float
    state: str
    speed: float
    margin_s: float = 0.0  # crossing time minus the next green onset (negative)

    def describe(self, t0: float | None) -> str:
        rel = f't0 + {self.time - t0:.2f} s' if t0 is not None else f't = {self.time:.2f}'
        return (f'red-light violation: crossed the stop line at {rel} on {self.state} '
                f'at {self.speed:.2f} m/s ({-self.margin_s * 1e3:.0f} ms before green)')


@dataclass
class Lifecycle:
    stop_line: float
    exit_point: float
    truth: SignalTruth | RecordedTruth
    end_on_exit: bool = True
    t0: float | None = None
    crossing_time: float | None = None
    crossing_state: str = ''
    crossing_margin_s: float | None = None  # after green onset (< 0: before it)
    crossing_speed: float = float('nan')
    violation: Violation | None = None
    ended: bool = False
    last_t: float | None = None
    last_s: float | None = None
    last_v: float = 0.0
    samples: int = 0
    max_s: float = field(default=float('-inf'))
    _judged: bool = False

    @classmethod
    def from_card(cls, card: Card, start_time: float, truth=None) -> Lifecycle:
        """`truth`: the signal as it runs when the caller has it (RecordedTruth of a SUMO
        source); by default spat_sim's own generator, fed the same odometry."""
        if truth is None:
            from eco_bringup.node_params import SPAT, node_params
            truth = SignalTruth(node_params(card)[SPAT], start_time)
        return cls(card.scenario.stop_line, card.exit_point, truth,
                   card.run.limits.end_on_exit)

    def on_state(self, t: float, s: float, v: float) -> None:
        """One odometry sample (ROS time, position, speed)."""
        self.samples += 1
        if self.t0 is None and reached(s, 0.0):
            self.t0 = self._interpolate_time(0.0, t, s, v)
        self.truth.observe(t, s, v)
        if self.crossing_time is None and self.last_s is not None \
                and not reached(self.last_s, self.stop_line) and reached(s, self.stop_line):
            self.crossing_time = self._interpolate_time(self.stop_line, t, s, v)
            self.crossing_speed = v
        self._judge_crossing()
        self.last_t, self.last_s, self.last_v = t, s, v
        self.max_s = max(self.max_s, s)
        # a crossing still waiting for its signal record keeps the test going
        if self.end_on_exit and s >= self.exit_point and not self.judging:
            self.ended = True

    @property
    def judging(self) -> bool:
        """The stop line was crossed and the signal at that time is not final yet (a
        recorded truth tells a phase change only once it has happened)."""
        return self.crossing_time is not None and not self._judged

    def _judge_crossing(self) -> None:
        when = self.crossing_time
        if when is None or self._judged:
            return
        if when >= getattr(self.truth, 'final_until', math.inf):
            return
        self._judged = True
        self.crossing_state = self.truth.state_at(when) or 'unknown'
        self.crossing_margin_s = self.truth.green_margin(when)
        if self.crossing_state != 'green':
            self.violation = Violation(when, self.crossing_state, self.crossing_speed,
                                       self.crossing_margin_s)

    def _interpolate_time(self, target: float, t: float, s: float, v: float) -> float:
        if self.last_s is None or self.last_t is None or reached(self.last_s, target) \
                or not reached(s, target):
            return t
        return crossing_between(OdomSample(self.last_t, self.last_s, self.last_v),
                                OdomSample(t, s, v), target)
