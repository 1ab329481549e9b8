"""SPaT trust, ROS-free: one consistent source per intersection, and the reds it announced.

The planner (PlannerCycle) and the tracker's stop-line guard (TrackerCore) each keep a
`SpatTrust` of their own and feed it every decoded /spat document, the number of
publishers matched on /spat, and the writer's publication sequence number where the
middleware gives it.

Rules, per intersection, against the last accepted document:
- a stamp that goes back is an old (reordered or repeated) document: rejected, no fault;
- a newer stamp with a lower revision, or the same revision with a schedule change that
  needs a new one (eco_common.spat_revision states that rule, which the producer follows
  too: extending the horizon and narrowing an uncertain end consistently need none),
  cannot come from one consistent source: rejected and a fault;
- a document of another source (SpatDocument.source: the V2X bridge names the station)
  than the last accepted one is a fault;
- more than one matched publisher, or a publication sequence number that does not grow
  (two writers interleaving, or a restarted one), is a fault.
A fault holds until `clear_after_s` has passed without new evidence. The document that
raised it becomes the baseline (it is not used), so a restarted source is followed again
once the fault clears while two interleaved sources keep it raised.

What it cannot do: tell a lone impostor from the real source (that needs authenticated
publishers: DDS Security, see docs/ARCHITECTURE.md), or detect a second writer that
matched no reader of ours.

`RedMemory` keeps the reds announced by accepted documents (each is red at least from
start to min_end), so the tracker's guard never lets a later document turn an announced
red into green before that red could end.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from eco_common.spat_codec import SpatDocument
from eco_common.spat_revision import revision_change

DEFAULT_CLEAR_AFTER_S = 2.0

# rejection reasons (the first word of Verdict.reason and of the fault text)
STAMP_BACK = 'spat_stamp_back'
REVISION_BACK = 'spat_revision_back'
SCHEDULE_CHANGED = 'spat_schedule_without_revision'
PUBLISHERS = 'spat_publishers'
TWO_WRITERS = 'spat_two_writers'
SOURCE_CHANGED = 'spat_source_changed'


@dataclass(frozen=True)
class Verdict:
    accepted: bool
    reason: str = ''     # why it was rejected ('' when accepted)
    fault: bool = False  # the rejection is evidence of a second source


ACCEPTED = Verdict(True)


def check_consistent(last: SpatDocument | None, doc: SpatDocument) -> Verdict:
    """The verdict on `doc` given the last accepted document of its intersection."""
    if last is None:
        return ACCEPTED
    if doc.source != last.source:
        return Verdict(False, f'{SOURCE_CHANGED}: {last.source or "the bench"} became '
                              f'{doc.source or "the bench"}', fault=True)
    if doc.stamp < last.stamp:
        return Verdict(False, f'{STAMP_BACK}: stamp {doc.stamp:.3f} < {last.stamp:.3f} of '
                              'the last accepted document')
    if doc.revision < last.revision:
        return Verdict(False, f'{REVISION_BACK}: revision {doc.revision} after '
                              f'{last.revision}', fault=True)
    if doc.revision == last.revision:
        change = revision_change(last, doc)
        if change:
            return Verdict(False, f'{SCHEDULE_CHANGED}: revision {doc.revision} kept but '
                                  f'{change}', fault=True)
    return ACCEPTED


class SpatTrust:
    """Accepts documents from one consistent source; reports a fault while in doubt."""

    def __init__(self, clear_after_s: float = DEFAULT_CLEAR_AFTER_S):
        self.clear_after_s = clear_after_s
        self._last: dict[int, SpatDocument] = {}
        self._sequence: int | None = None
        self._fault_reason = ''
        self._fault_t = -math.inf
        self.publishers = 0
        self.rejected = 0
        self.faults = 0
        self.last_rejection = ''

    def on_fault(self, reason: str, now: float) -> None:
        """Evidence of a second source found outside the documents themselves (the V2X
        bridge's revision going back across MsgCount's wrap): raise the fault."""
        self._raise(reason, now)

    def _raise(self, reason: str, now: float) -> None:
        if not self.fault(now):
            self.faults += 1
        self._fault_reason, self._fault_t = reason, now

    def on_publishers(self, count: int, now: float) -> None:
        """The number of publishers matched on /spat, as the subscription sees it."""
        self.publishers = count
        if count > 1:
            self._raise(f'{PUBLISHERS}: {count} publishers on /spat, expected one', now)

    def on_document(self, doc: SpatDocument, now: float,
                    sequence: int | None = None) -> Verdict:
        if sequence is not None:
            if self._sequence is not None and sequence <= self._sequence:
                self._raise(f'{TWO_WRITERS}: publication sequence {sequence} after '
                            f'{self._sequence}', now)
            self._sequence = sequence
        verdict = check_consistent(self._last.get(doc.intersection_id), doc)
        if not verdict.accepted:
            self.rejected += 1
            self.last_rejection = verdict.reason
            if verdict.fault:
                self._raise(verdict.reason, now)
                # the newer document is the baseline from now on: a source that restarted
                # is followed once the fault clears, two interleaved ones keep it raised
                self._last[doc.intersection_id] = doc
            return verdict
        self._last[doc.intersection_id] = doc
        return verdict

    def fault(self, now: float) -> str:
        """The fault in force ('' when the source is trusted)."""
        return self._fault_reason if now - self._fault_t < self.clear_after_s else ''


class RedMemory:
    """The reds announced by accepted documents: red at least over [start, min_end)."""

    def __init__(self):
        self._reds: dict[tuple[int, int, float], float] = {}  # (isect, group, start) -> end

    def add(self, doc: SpatDocument) -> None:
        for key in [k for k, end in self._reds.items() if end < doc.stamp]:
            del self._reds[key]  # over: it can no longer hold anything back
        for g in doc.groups:
            for ev in g.events:
                if ev.state == 'red' and ev.min_end > doc.stamp:
                    key = (doc.intersection_id, g.id, ev.start)
                    self._reds[key] = max(self._reds.get(key, -math.inf), ev.min_end)

    def red_until(self, intersection_id: int, group_id: int, now: float) -> float | None:
        """The latest end of a remembered red in force at `now`, or None."""
        ends = [end for (i, g, start), end in self._reds.items()
                if i == intersection_id and g == group_id and start <= now < end]
        return max(ends) if ends else None
