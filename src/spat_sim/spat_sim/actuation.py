"""The actuated red extension (the external disturbance): when it fires and which red it hits.

ROS-free. Trigger modes:
- 'distance': the vehicle reaches stop_line - trigger_distance_m (crossing interpolated
  between odometry samples);
- 'time': at anchor + trigger_time_s;
- 'none': never.
The red in force at the trigger moment is extended; if the trigger falls in green or
yellow, the next red is. It fires once per test, or once per cycle / per approach pass
when `repeat` is set.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from eco_common.crossing import crossing_between, reached
from eco_common.errors import FieldError
from eco_common.trajectory import OdomSample

from spat_sim.signal_plan import ANY_RED, ExtensionOutlook, RedExtension, Timeline

TRIGGER_MODES = ('distance', 'time', 'none')

# 50 m before the stop line: at the reference 5 m/s entry a vehicle gets there 22 s into
# the 34.8 s red, and one that plans to reach the stop line at the end of the red at up to
# 11 m/s gets there >= 4.5 s before the red ends. Either way the extension hits the red the
# vehicle is facing, with room left to replan (a 6 s stretch from 50 m is ~1 m/s^2).
DEFAULT_TRIGGER_DISTANCE_M = 50.0
DEFAULT_TRIGGER_TIME_S = 25.0


class ActuationError(FieldError):
    """A red extension setting is invalid; names the field and the reason."""


@dataclass(frozen=True)
class ExtensionConfig:
    mode: str = 'distance'
    red_extension_s: float = 0.0
    max_extension_s: float = 6.0
    trigger_distance_m: float = DEFAULT_TRIGGER_DISTANCE_M
    trigger_time_s: float = DEFAULT_TRIGGER_TIME_S
    repeat: bool = False

    def __post_init__(self):
        if self.mode not in TRIGGER_MODES:
            raise ActuationError('trigger_mode', f'{self.mode!r} is not one of '
                                 f'{", ".join(TRIGGER_MODES)}')
        for name in ('red_extension_s', 'max_extension_s', 'trigger_distance_m',
                     'trigger_time_s'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0:
                raise ActuationError(name, f'must be a finite number >= 0, got {value!r}')
        if self.red_extension_s > self.max_extension_s:
            raise ActuationError('red_extension_s',
                                 f'{self.red_extension_s} s exceeds max_extension_s '
                                 f'{self.max_extension_s} s, so max_end would not bound it')


class RedExtensionActuator:
    """Decides when the extension fires; the caller applies it to its timeline."""

    def __init__(self, config: ExtensionConfig, stop_line: float):
        self.config = config
        self.trigger_s = stop_line - config.trigger_distance_m
        self.fired: list[RedExtension] = []
        self._last: OdomSample | None = None
        self._armed = True       # distance: False once the vehicle is past the trigger point
        self._seen_before_trigger = False
        self._time_offset: float | None = None  # time mode, repeat: trigger - cycle begin

    @property
    def exhausted(self) -> bool:
        return self.config.mode == 'none' or (bool(self.fired) and not self.config.repeat)

    def outlook(self, timeline: Timeline, now: float) -> ExtensionOutlook:
        """Which reds of `timeline` may still be extended, seen at `now`."""
        cfg = self.config
        if self.exhausted:
            return ExtensionOutlook()
        if cfg.mode == 'time':
            first = timeline.red_for(self.next_trigger_time(timeline))
        elif not self._armed:
            return ExtensionOutlook()
        elif cfg.repeat:
            first = timeline.red_for(now)
        else:
            # One extension at an unknown moment: any red may be the one. Reds before now
            # are over and out of every document, so one constant keeps the plan unchanged
            # (no revision churn) until the extension actually happens.
            first = ANY_RED
        return ExtensionOutlook(first, cfg.max_extension_s, cfg.repeat)

    def next_trigger_time(self, timeline: Timeline) -> float:
        first = timeline.anchor + self.config.trigger_time_s
        if not self.fired or self._time_offset is None:
            return first
        return timeline.cycle_begin(self.fired[-1].cycle + 1) + self._time_offset

    def on_time(self, now: float, timeline: Timeline) -> RedExtension | None:
        """Time mode: fire when `now` has reached the trigger time."""
        if self.config.mode != 'time' or self.exhausted:
            return None
        due = self.next_trigger_time(timeline)
        if now < due:
            return None
        ext = self._fire(due, timeline)
        if self._time_offset is None:
            self._time_offset = due - timeline.cycle_begin(ext.cycle)
        return ext

    def on_odom(self, sample: OdomSample, timeline: Timeline) -> RedExtension | None:
        """Distance mode: fire when the vehicle crosses the trigger point."""
        if self.config.mode != 'distance' or not sample.valid:
            return None
        before, self._last = self._last, sample
        if not reached(sample.s, self.trigger_s):
            self._seen_before_trigger = True
            if self.config.repeat:
                self._armed = True  # a new pass of the approach re-arms the trigger
            return None
        if before is None or reached(before.s, self.trigger_s) or not self._seen_before_trigger:
            if not self._seen_before_trigger:
                self._armed = False  # first seen past the trigger point: it never fires
            return None
        if self.exhausted or not self._armed:
            return None
        self._armed = False  # with repeat, the next pass below the trigger point re-arms
        return self._fire(crossing_between(before, sample, self.trigger_s), timeline)

    def _fire(self, when: float, timeline: Timeline) -> RedExtension:
        cycle = timeline.red_for(when)
        ext = RedExtension(cycle, self.config.red_extension_s, when)
        self.fired.append(ext)
        return ext
