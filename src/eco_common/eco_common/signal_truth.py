"""The signal the ego's movement really showed: its record and the one reading of it.

With an actuated source (SUMO), the SPaT a planner receives is a forecast; the red-light
judge, eco-eval and the benchmark J^B use what the signal showed instead. The record is a
list of phases (state, start), each in force until the next one starts, on ROS time, and
the time up to which it is final (`final_until`: a source tells a phase change only once it
has happened). The full graph publishes it on /spat/truth (eco_common.topic_names), one
std_msgs/String per SPaT tick with `encode`'s JSON: the phase in force, its start and the
time the record is final until; the recorder keeps them in the bag. The producer (spat_sim's
SUMO source), the judge (eco-monitor, the lockstep) and the readers (eco_bag, eco-eval) all
hold it as a `SignalRecord`.
"""
from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass, field

from eco_common.spat_codec import STATES, SignalEvent, SignalGroup, SpatDocument

SCHEMA = 'eco_signal_truth/1'
OPEN_END_S = 3600.0  # the phase still in force at the record's end: "an hour", not forever


class TruthError(ValueError):
    """A signal-truth message is malformed."""


GREEN = 'green'
RED = 'red'


@dataclass
class SignalRecord:
    """The movement's signal as it was shown: phases (state, start) in time order, final
    up to `final_until` (what happens later is not known yet)."""
    starts: list[float] = field(default_factory=list)
    states: list[str] = field(default_factory=list)
    final_until: float = -math.inf
    # when a cross-traffic vehicle reached a detector of the major road (the actuations
    # that extended the major green, the ego's red)
    actuations: list[float] = field(default_factory=list)

    def add(self, state: str, start: float, final_until: float | None = None) -> bool:
        """Take one phase in force since `start`; False (nothing kept) for one that does
        not follow the record (an older start: a replay, a second source)."""
        if self.starts and start < self.starts[-1]:
            return False
        if not self.states or (self.states[-1] != state and start > self.starts[-1]):
            self.starts.append(start)
            self.states.append(state)
        elif self.states[-1] != state:  # the same start told with another state
            return False
        if final_until is not None:
            self.final_until = max(self.final_until, final_until)
        return True

    def state_at(self, t: float) -> str:
        i = bisect.bisect_right(self.starts, t) - 1
        return self.states[i] if i >= 0 else ''

    def phase_at(self, t: float) -> tuple[str, float, float]:
        """(state, start, end) of the phase in force at t; end = inf while it lasts."""
        i = bisect.bisect_right(self.starts, t) - 1
        if i < 0:
            return '', -math.inf, self.starts[0] if self.starts else math.inf
        end = self.starts[i + 1] if i + 1 < len(self.starts) else math.inf
        return self.states[i], self.starts[i], end

    def green_margin(self, t: float) -> float:
        """The judge's margin: seconds after the green began (>= 0), or before the next
        green began (< 0; nan while no green has followed)."""
        state, start, _end = self.phase_at(t)
        if state == GREEN:
            return t - start
        i = bisect.bisect_right(self.starts, t)
        nxt = next((self.starts[k] for k in range(i, len(self.starts))
                    if self.states[k] == GREEN), math.nan)
        return t - nxt

    def phases(self) -> list[tuple[str, float]]:
        return list(zip(self.states, self.starts, strict=True))


def red_extensions(phases: list[tuple[str, float]], red_min_s: float,
                   since: float = -math.inf) -> tuple[float, ...]:
    """How much longer than `red_min_s` each complete red of `phases` ((state, start), in
    order) that began at or after `since` lasted: the extensions an actuated controller
    dealt (SUMO: red_min_s is SumoScenario.ego_red_min_s). One definition for the lockstep's
    rows and the honesty measurement."""
    return tuple(round(end - start - red_min_s, 6) + 0.0     # + 0.0: no -0.0
                 for (state, start), (_next, end) in zip(phases, phases[1:], strict=False)
                 if state == RED and start >= since)


@dataclass(frozen=True)
class TruthMessage:
    """One /spat/truth message: the phase in force, since when, the time the record is
    final until, and the detector actuations since the previous message."""
    state: str
    start: float
    final_until: float
    actuations: tuple[float, ...] = ()

    def into(self, record: SignalRecord) -> bool:
        """Add to `record`; False when the phase does not follow it (see `add`)."""
        if not record.add(self.state, self.start, self.final_until):
            return False
        record.actuations.extend(self.actuations)
        return True


MAX_ACTUATIONS = 1000  # per message: far above a 0.1 s tick's; a longer list is refused


def encode(state: str, start: float, final_until: float, actuations=(),
           intersection_id: int = 1, group_id: int = 1) -> str:
    return json.dumps({'schema': SCHEMA, 'intersection_id': intersection_id,
                       'group_id': group_id, 'state': state, 'start': round(start, 6),
                       'final_until': round(final_until, 6),
                       'actuations': [round(t, 6) for t in actuations]})


def _reject_constant(name: str):
    raise TruthError(f'{name} is not allowed in a signal-truth message')


def decode(text: str) -> TruthMessage:
    """One message; TruthError on anything else."""
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except TruthError:
        raise
    except (TypeError, ValueError, RecursionError) as err:
        raise TruthError(f'not JSON: {str(err)[:80]}') from None
    if not isinstance(obj, dict) or obj.get('schema') != SCHEMA:
        raise TruthError(f'schema must be {SCHEMA!r}')
    state = obj.get('state')
    if not isinstance(state, str) or state not in STATES:
        raise TruthError(f'state {str(state)[:40]!r} is not one of {", ".join(STATES)}')
    times = []
    for key in ('start', 'final_until'):
        value = obj.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise TruthError(f'{key} {str(value)[:40]!r} is not a finite time')
        times.append(float(value))
    if times[1] < times[0]:
        raise TruthError(f'final_until {times[1]} is before the phase start {times[0]}')
    raw = obj.get('actuations', [])
    if not isinstance(raw, list) or len(raw) > MAX_ACTUATIONS or not all(
            isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t)
            for t in raw):
        raise TruthError(f'actuations must be a list of at most {MAX_ACTUATIONS} finite times')
    return TruthMessage(state, times[0], times[1], tuple(float(t) for t in raw))


def as_document(phases: list[tuple[str, float]], stop_line: float, stamp: float | None = None,
                intersection_id: int = 1, group_id: int = 1) -> SpatDocument:
    """The record as one exact eco_spat/1 document (every end known), for the readers of
    SPaT documents (stop-and-go's J^B): the signal as it ran, no forecast in it."""
    if not phases:
        raise TruthError('the signal record is empty')
    events = []
    for k, (state, start) in enumerate(phases):
        end = phases[k + 1][1] if k + 1 < len(phases) else start + OPEN_END_S
        events.append(SignalEvent(state, start, end, end, end))
    return SpatDocument(intersection_id, 0, phases[0][1] if stamp is None else stamp,
                        stop_line, (SignalGroup(group_id, tuple(events)),))
