"""When an eco_spat/1 schedule change needs a new revision: the one statement of the rule.

The producer (spat_sim's SpatGenerator and its SUMO source) bumps its revision exactly when
`revision_change` says so, and the consumers' trust (eco_common.spat_trust) rejects a
document that keeps the revision while `revision_change` names a change. One function for
both sides, so the bench's own stream cannot be taken for a second source.

What a document says about one event: it is in force from its start until it ends
somewhere in [min_end, max_end] (`likely_end` is a prediction). An event that starts inside
its predecessor's end range starts when that predecessor ends, so its start is uncertain in
the same range (its written `start`, usually the predecessor's `min_end`, is the earliest
case); any other start is a point. The rule, per signal group, walking both documents'
events in order from the newer document's first one:
- the same event (same state, in the same place of the sequence) may keep its revision when
  its start range and its end range both lie inside the older document's: a finished phase
  dropped from the front, an uncertain end narrowed, and the successors of a phase whose
  earliest end moves forward with the clock (an actuated green past its minimum, whose next
  phase starts no earlier than "now"), all need none;
- extending the horizon needs no revision: events appended after the older document's last
  one, starting at or after its `min_end` (a green at the trailing red's `min_end` included);
  what follows a document's last event is unknown, so it says nothing about later times;
- anything else needs one: another set of signal groups, another stop line, an event that
  changes state, starts outside the older range or appears where the older document had
  another, or an end range that widens or leaves the old one.
Both allowances compose (a chain of documents that each needed no revision needs none end
to end), so the rule holds against any older document a lossy channel left a consumer
with, not just the previous one.
"""
from __future__ import annotations

from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument


def start_range(events: tuple[SignalEvent, ...], index: int) -> tuple[float, float]:
    """When events[index] may begin: its predecessor's end range when it starts inside
    it (it begins when the predecessor ends), else its written start."""
    ev = events[index]
    if index > 0:
        before = events[index - 1]
        if before.min_end <= ev.start <= before.max_end:
            return before.min_end, before.max_end
    return ev.start, ev.start


def _inside(inner: tuple[float, float], outer: tuple[float, float]) -> bool:
    return outer[0] <= inner[0] and inner[1] <= outer[1]


def _describe(ev: SignalEvent | None) -> str:
    if ev is None:
        return 'nothing'
    return f'{ev.state} from {ev.start:.3f} ending in [{ev.min_end:.3f}, {ev.max_end:.3f}]'


def _covering(events: tuple[SignalEvent, ...], t: float) -> SignalEvent | None:
    """The last event that starts at or before t."""
    found = None
    for ev in events:
        if ev.start > t:
            break
        found = ev
    return found


def _same_event(old: tuple[SignalEvent, ...], i: int, new: tuple[SignalEvent, ...],
                j: int) -> bool:
    """new[j] is old[i], told again as precisely or more (state, start and end ranges)."""
    return (old[i].state == new[j].state
            and _inside(start_range(new, j), start_range(old, i))
            and _inside((new[j].min_end, new[j].max_end), (old[i].min_end, old[i].max_end)))


def _group_change(old: SignalGroup, new: SignalGroup) -> str:
    """'' when `new` only extends, rolls on from or consistently narrows `old`, else the
    first change."""
    a, b = old.events, new.events
    j = 0
    # new events that ended before the older document's first one began say nothing new
    while j < len(b) and b[j].max_end <= a[0].start:
        j += 1
    if j == len(b):
        return ''
    # the first new event is one of the old ones (the older ones before it have ended), or
    # the first event after the older document's horizon
    i = next((k for k in range(len(a)) if _same_event(a, k, b, j)), None)
    if i is None:
        if b[j].start >= a[-1].min_end:
            return ''
        when = max(b[j].start, a[0].start)
        return (f'group {old.id} at t={when:.3f}: {_describe(_covering(a, when))} '
                f'became {_describe(b[j])}')
    while True:
        i, j = i + 1, j + 1
        if j == len(b):
            return ''
        if i == len(a):
            if b[j].start >= a[-1].min_end:
                return ''  # appended after the older horizon; the rest follows it
            return (f'group {old.id} at t={b[j].start:.3f}: {_describe(a[-1])} '
                    f'became {_describe(b[j])}')
        if not _same_event(a, i, b, j):
            return (f'group {old.id} at t={min(a[i].start, b[j].start):.3f}: '
                    f'{_describe(a[i])} became {_describe(b[j])}')


def revision_change(old: SpatDocument, new: SpatDocument) -> str:
    """'' when `new` may keep `old`'s revision, else the first change that needs a new one."""
    if new.stop_line != old.stop_line:
        return f'stop line {old.stop_line} became {new.stop_line}'
    old_ids, new_ids = [g.id for g in old.groups], [g.id for g in new.groups]
    if sorted(old_ids) != sorted(new_ids):
        return f'signal groups {old_ids} became {new_ids}'
    for g in old.groups:
        change = _group_change(g, new.group(g.id))
        if change:
            return change
    return ''
