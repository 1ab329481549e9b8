"""The reference experiment of METHOD.md as SPaT documents, for tests and the benchmark.

Red begins at t0 (34.8 s), then green (55.1 s), yellow (3.2 s): a 93.1 s cycle. The red's
max_end allows the actuated extension (up to 6 s, MUTCD 2 to 6 s).
"""
from __future__ import annotations

from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument

RED, GREEN, YELLOW = 34.8, 55.1, 3.2
MAX_EXTENSION = 6.0


def reference_spat(t0: float = 0.0, red_extension: float = 0.0, revision: int = 0,
                   stamp: float | None = None, cycles: int = 3, green_state: str = 'green',
                   stop_line: float = 160.0) -> SpatDocument:
    """The reference signal plan from t0; red_extension lengthens the first red."""
    events = []
    t = t0
    for c in range(cycles):
        red = RED + (red_extension if c == 0 else 0.0)
        max_end = t + max(red, RED + MAX_EXTENSION) if c == 0 else t + red
        events.append(SignalEvent('red', t, t + red, max_end, t + red))
        t += red
        events.append(SignalEvent(green_state, t, t + GREEN, t + GREEN, t + GREEN))
        t += GREEN
        events.append(SignalEvent('yellow', t, t + YELLOW, t + YELLOW, t + YELLOW))
        t += YELLOW
    return SpatDocument(1, revision, t0 if stamp is None else stamp, stop_line,
                        (SignalGroup(1, tuple(events)),))


def restamped(doc: SpatDocument, stamp: float) -> SpatDocument:
    return SpatDocument(doc.intersection_id, doc.revision, stamp, doc.stop_line, doc.groups)
