"""Where the signal cycle sits on the time axis: t0, the moment the vehicle crosses s = 0.

ROS-free. Odometry arrives at 50 Hz or so; the crossing (eco_common.crossing) between two
samples is interpolated with the constant-acceleration motion the two speeds imply, which
is exact for the bench's own vehicle model and good to well under a millisecond for a
real one.
"""
from __future__ import annotations

from eco_common.crossing import crossing_between, reached
from eco_common.trajectory import OdomSample

STOPPED_SPEED = 0.05  # m/s; below this no arrival time can be predicted


class EntryAnchor:
    """Tracks t0 from odometry: provisional (predicted) until the crossing is seen, then fixed.

    `anchor` only moves when the new value differs by more than a tolerance, so a
    document's plan (and its revision) changes only when the anchor really moved.
    """

    def __init__(self, entry_s: float = 0.0, tolerance_s: float = 0.001,
                 provisional_tolerance_s: float = 0.05):
        self.entry_s = entry_s
        self.tolerance_s = tolerance_s
        self.provisional_tolerance_s = provisional_tolerance_s
        self.anchor: float | None = None
        self.fixed = False
        self.crossing: float | None = None  # the measured crossing time, even if not adopted
        self._last: OdomSample | None = None

    def start(self, now: float) -> None:
        """Before any odometry, anchor at `now`: red begins when the node starts."""
        if self.anchor is None:
            self.anchor = now

    def on_odom(self, sample: OdomSample) -> bool:
        """Feed one odometry sample; True when the anchor moved."""
        if self.fixed or not sample.valid:
            return False
        before, self._last = self._last, sample
        if reached(sample.s, self.entry_s):
            if before is not None and not reached(before.s, self.entry_s):
                crossed = crossing_between(before, sample, self.entry_s)
            elif sample.v > STOPPED_SPEED:
                # Started inside the zone: back-extrapolate at the current speed.
                crossed = sample.t - (sample.s - self.entry_s) / sample.v
            else:
                crossed = sample.t
            self.crossing = crossed
            self.fixed = True
            return self._move_to(crossed, self.tolerance_s)
        if sample.v > STOPPED_SPEED:
            predicted = sample.t + (self.entry_s - sample.s) / sample.v
        else:
            predicted = sample.t
        return self._move_to(predicted, self.provisional_tolerance_s)

    def _move_to(self, value: float, tolerance: float) -> bool:
        if self.anchor is not None and abs(value - self.anchor) <= tolerance:
            return False
        self.anchor = value
        return True
