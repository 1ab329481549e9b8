"""When an eco_spat/1 schedule change needs a new revision: the one statement of the rule.

The producer (spat_sim's SpatGenerator) bumps its revision exactly when `revision_change`
says so, and the consumers' trust (eco_common.spat_trust) rejects a document that keeps
the revision while `revision_change` names a change. One function for both sides, so the
bench's own stream cannot be taken for a second source.

The rule, per signal group, comparing a newer document with an older one over the time
both describe (from the later of their first starts to the earlier of their last events'
`min_end`; the last event of a document is certain only until its `min_end`, what follows
it is unknown, so a document says nothing about later times):
- extending the horizon needs no revision: events appended after the last known one,
  starting at or after its `min_end` (a green at the trailing red's `min_end` included);
- narrowing an uncertain end consistently needs no revision: the same event (state,
  start) whose new `min_end` and `max_end` both lie inside the old [min_end, max_end];
- `likely_end` is a prediction and may move freely;
- anything else needs one: another set of signal groups, another stop line, an event
  that starts, changes state or appears where the older document had another, or an end
  range that widens or leaves the old one.
Both allowances compose (a chain of documents that each needed no revision needs none
end to end), so the rule holds against any older document a lossy channel left a consumer
with, not just the previous one.
"""
from __future__ import annotations

from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument


def _covering(events: tuple[SignalEvent, ...], t: float) -> SignalEvent | None:
    """The last event that starts at or before t."""
    found = None
    for ev in events:
        if ev.start > t:
            break
        found = ev
    return found


def _narrows(old: SignalEvent, new: SignalEvent) -> bool:
    """`new` is `old` with its end range the same or narrowed inside the old one."""
    return (new.state == old.state and new.start == old.start
            and old.min_end <= new.min_end and new.max_end <= old.max_end)


def _describe(ev: SignalEvent | None) -> str:
    if ev is None:
        return 'nothing'
    return f'{ev.state} from {ev.start:.3f} ending in [{ev.min_end:.3f}, {ev.max_end:.3f}]'


def _group_change(old: SignalGroup, new: SignalGroup) -> str:
    """'' when `new` only extends or consistently narrows `old`, else the first change."""
    lo = max(old.events[0].start, new.events[0].start)
    hi = min(old.events[-1].min_end, new.events[-1].min_end)
    # Every event of either document that begins inside [lo, hi) is compared where it
    # begins; in between, the covering events stay the same.
    points = sorted({lo, *(e.start for e in old.events + new.events if lo <= e.start < hi)})
    for t in points:
        if t >= hi:
            break
        ea, eb = _covering(old.events, t), _covering(new.events, t)
        if ea is None or eb is None or not _narrows(ea, eb):
            return f'group {old.id} at t={t:.3f}: {_describe(ea)} became {_describe(eb)}'
    return ''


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
