"""Fixed-time signal plan, its anchored (and possibly actuated) timeline, and the SPaT schedule.

ROS-free. Times are ROS seconds. The phase order is the North American one,
red -> green -> yellow -> red; a cycle begins with its red. Cycle k of a timeline is the
k-th cycle after (k >= 0) or before (k < 0) the red that begins at anchor + red_offset_s.
An actuated extension stretches the red of one cycle and shifts everything after it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from eco_common.errors import FieldError
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument

RED, GREEN, YELLOW = 'red', 'green', 'yellow'

# Reference plan: NGSIM Peachtree Street (METHOD.md), a 93.1 s cycle.
REFERENCE_RED_S = 34.8
REFERENCE_YELLOW_S = 3.2
REFERENCE_GREEN_S = 55.1
REFERENCE_STOP_LINE = 160.0


class PlanError(FieldError):
    """A signal plan value is invalid; names the field and the reason."""


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PlanError(name, f'must be a number, got {type(value).__name__}')
    if not math.isfinite(value):
        raise PlanError(name, f'must be finite, got {value}')
    return float(value)


@dataclass(frozen=True)
class SignalPlan:
    """A fixed-time plan for one approach (one signal group)."""
    red_s: float = REFERENCE_RED_S
    yellow_s: float = REFERENCE_YELLOW_S
    green_s: float = REFERENCE_GREEN_S
    red_offset_s: float = 0.0  # red begins this long after the anchor
    intersection_id: int = 1
    group_id: int = 1
    stop_line: float = REFERENCE_STOP_LINE

    def __post_init__(self):
        for name in ('red_s', 'yellow_s', 'green_s'):
            if _finite(name, getattr(self, name)) <= 0.0:
                raise PlanError(name, f'must be > 0 s, got {getattr(self, name)}')
        _finite('red_offset_s', self.red_offset_s)
        _finite('stop_line', self.stop_line)
        for name in ('intersection_id', 'group_id'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise PlanError(name, f'must be an integer, got {type(value).__name__}')

    @property
    def cycle_s(self) -> float:
        # 34.8 + 55.1 + 3.2 is 93.10000000000001 in binary; the cycle the user wrote is 93.1.
        return round(self.red_s + self.green_s + self.yellow_s, 9)

    def duration(self, state: str) -> float:
        return {RED: self.red_s, GREEN: self.green_s, YELLOW: self.yellow_s}[state]


@dataclass(frozen=True)
class Phase:
    """One phase interval of a timeline: [start, end)."""
    state: str
    start: float
    end: float
    cycle: int

    def contains(self, t: float) -> bool:
        return self.start <= t < self.end


@dataclass(frozen=True)
class RedExtension:
    """The red of `cycle` was extended by `seconds`, decided at `trigger_time`."""
    cycle: int
    seconds: float
    trigger_time: float


@dataclass(frozen=True)
class Timeline:
    """A plan placed on the ROS time axis, with the extensions applied so far."""
    plan: SignalPlan
    anchor: float
    extensions: tuple[RedExtension, ...] = ()

    def __post_init__(self):
        _finite('anchor', self.anchor)
        cycles = [e.cycle for e in self.extensions]
        if cycles != sorted(set(cycles)):
            raise PlanError('extensions', f'must be one per cycle, in cycle order: {cycles}')
        for e in self.extensions:
            if _finite('extensions.seconds', e.seconds) < 0.0:
                raise PlanError('extensions.seconds', f'must be >= 0, got {e.seconds}')

    @property
    def first_red(self) -> float:
        return self.anchor + self.plan.red_offset_s

    def extension_of(self, cycle: int) -> float:
        return sum(e.seconds for e in self.extensions if e.cycle == cycle)

    def cycle_begin(self, cycle: int) -> float:
        """Start of the red of `cycle`: the nominal start plus all earlier extensions."""
        shift = sum(e.seconds for e in self.extensions if e.cycle < cycle)
        return self.first_red + cycle * self.plan.cycle_s + shift

    def cycle_at(self, t: float) -> int:
        """Index of the cycle in force at t (cycles are half-open: [begin, next begin))."""
        t = _finite('t', t)
        k = math.floor((t - self.first_red) / self.plan.cycle_s)
        # The nominal guess ignores extensions and rounding; settle it on the exact
        # boundaries cycle_begin computes, so phase_at and the schedule always agree.
        while self.cycle_begin(k) > t:
            k -= 1
        while self.cycle_begin(k + 1) <= t:
            k += 1
        return k

    def phases_of(self, cycle: int) -> tuple[Phase, Phase, Phase]:
        red_start = self.cycle_begin(cycle)
        green_start = red_start + self.plan.red_s + self.extension_of(cycle)
        yellow_start = green_start + self.plan.green_s
        next_red = self.cycle_begin(cycle + 1)
        return (Phase(RED, red_start, green_start, cycle),
                Phase(GREEN, green_start, yellow_start, cycle),
                Phase(YELLOW, yellow_start, next_red, cycle))

    def phase_at(self, t: float) -> Phase:
        for phase in self.phases_of(self.cycle_at(t)):
            if phase.contains(t):
                return phase
        raise AssertionError('unreachable: the three phases tile the cycle')

    def red_for(self, t: float) -> int:
        """The cycle whose red is in force at t, or else the next red's cycle."""
        phase = self.phase_at(t)
        return phase.cycle if phase.state == RED else phase.cycle + 1

    def phases_from(self, t: float, until: float) -> list[Phase]:
        """The phase in force at t and every later phase that begins before `until`."""
        out: list[Phase] = []
        k = self.cycle_at(t)
        while True:
            for phase in self.phases_of(k):
                if phase.end <= t:
                    continue
                if out and phase.start >= until:
                    return out
                out.append(phase)
            k += 1

    def extended(self, cycle: int, seconds: float, trigger_time: float) -> Timeline:
        if any(e.cycle == cycle for e in self.extensions):
            raise PlanError('extensions', f'the red of cycle {cycle} is already extended')
        exts = sorted((*self.extensions, RedExtension(cycle, seconds, trigger_time)),
                      key=lambda e: e.cycle)
        return Timeline(self.plan, self.anchor, tuple(exts))

    def reanchored(self, anchor: float) -> Timeline:
        return Timeline(self.plan, anchor, self.extensions)


@dataclass(frozen=True)
class ExtensionOutlook:
    """Which reds may still be extended, so max_end can carry the actuated upper bound.

    None of the reds before `first_cycle` can be extended any more. Without repeat at most
    one more extension happens, so every later red may end up to max_extension_s late;
    with repeat every red from first_cycle on may be extended, and the bounds add up.
    """
    first_cycle: int | None = None
    max_extension_s: float = 0.0
    repeat: bool = False

    def bound(self, cycle: int) -> float:
        if self.first_cycle is None or cycle < self.first_cycle:
            return 0.0
        if not self.repeat:
            return self.max_extension_s
        return self.max_extension_s * (cycle - self.first_cycle + 1)


NO_EXTENSION = ExtensionOutlook()
ANY_RED = -(2 ** 62)  # first_cycle when any red may be the one extended (one extension)


def _us(t: float) -> float:
    # Whole microseconds: the document reads 193.1, not 193.10000000000002. Rounding is
    # monotonic, so order and durations stay valid; a microsecond is far below any effect.
    # The stamp is on the same grid, so "the event in force at stamp" holds exactly.
    return round(t, 6)


def schedule(timeline: Timeline, stamp: float, revision: int,
             outlook: ExtensionOutlook = NO_EXTENSION,
             horizon_cycles: int = 2) -> SpatDocument:
    """The eco_spat/1 document at `stamp`: the event in force, then >= horizon_cycles cycles.

    Red events get max_end = likely_end + the outlook's bound. Green and yellow keep
    min_end = likely_end = max_end: with the codec's first-match `event_at`, the
    conservative green is then [previous red's max_end, green min_end), which is green
    whatever extension is still to come.
    """
    plan = timeline.plan
    until = stamp + horizon_cycles * plan.cycle_s
    events = []
    stamp_us = _us(stamp)
    for phase in timeline.phases_from(stamp, until):
        bound = outlook.bound(phase.cycle) if phase.state == RED else 0.0
        start, end = _us(phase.start), _us(phase.end)
        if end <= stamp_us:
            continue  # ended within the same microsecond: the next phase is the one in force
        events.append(SignalEvent(phase.state, start, end, _us(phase.end + bound), end))
    # Phases tile time, so the last event (the last to begin before `until`) ends at or
    # after the horizon.
    return SpatDocument(intersection_id=plan.intersection_id, revision=revision, stamp=stamp_us,
                        stop_line=plan.stop_line,
                        groups=(SignalGroup(plan.group_id, tuple(events)),))
