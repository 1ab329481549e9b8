"""The SPaT source without ROS: anchoring + plan + actuated extension -> eco_spat/1 documents.

The node feeds it odometry and clock ticks; the lockstep simulator can drive it directly.
`revision` counts plan changes: it increments when the anchor moves (beyond its
tolerance), when an extension fires (exactly once per extension), or when the set of reds
that may still be extended changes; never on a tick where nothing changed.
"""
from __future__ import annotations

from dataclasses import dataclass

from eco_common.spat_codec import SpatDocument
from eco_common.trajectory import OdomSample

from spat_sim.actuation import ExtensionConfig, RedExtensionActuator
from spat_sim.anchor import EntryAnchor
from spat_sim.signal_plan import RedExtension, SignalPlan, Timeline, schedule

ANCHOR_MODES = ('vehicle_entry', 'absolute')


@dataclass(frozen=True)
class GeneratorConfig:
    anchor_mode: str = 'vehicle_entry'
    cycle_start: float = 0.0              # ROS s; the anchor in 'absolute' mode
    anchor_tolerance_s: float = 0.001     # a measured t0 closer than this keeps the plan
    provisional_anchor_tolerance_s: float = 0.05
    horizon_cycles: int = 2

    def __post_init__(self):
        if self.anchor_mode not in ANCHOR_MODES:
            raise ValueError(f'anchor: {self.anchor_mode!r} is not one of '
                             f'{", ".join(ANCHOR_MODES)}')
        if self.horizon_cycles < 2:
            raise ValueError(f'horizon_cycles: must be >= 2, got {self.horizon_cycles}')


@dataclass(frozen=True)
class Change:
    """Why the plan changed (for the node's log)."""
    reason: str
    revision: int
    extension: RedExtension | None = None


class SpatGenerator:
    def __init__(self, plan: SignalPlan, extension: ExtensionConfig,
                 config: GeneratorConfig, start_time: float):
        self.plan = plan
        self.config = config
        self.actuator = RedExtensionActuator(extension, plan.stop_line)
        self.entry = EntryAnchor(0.0, config.anchor_tolerance_s,
                                 config.provisional_anchor_tolerance_s)
        if config.anchor_mode == 'absolute':
            anchor = config.cycle_start
        else:
            self.entry.start(start_time)
            anchor = self.entry.anchor
        self.timeline = Timeline(plan, anchor)
        self.revision = 0
        self._key = self._plan_key(start_time)
        self.changes: list[Change] = []

    def on_odom(self, sample: OdomSample) -> None:
        if self.config.anchor_mode == 'vehicle_entry' and self.entry.on_odom(sample):
            self.timeline = self.timeline.reanchored(self.entry.anchor)
            self._note(sample.t, 'anchor fixed at t0' if self.entry.fixed
                       else 'provisional anchor moved')
        ext = self.actuator.on_odom(sample, self.timeline)
        if ext is not None:
            self._apply(ext, sample.t)
        else:
            self._note(sample.t, 'extension outlook changed')

    def advance(self, now: float) -> None:
        """Bring the signal to `now`: fire a time-triggered extension that is due (what
        `document` does first; the ground truth needs only this, not the document)."""
        ext = self.actuator.on_time(now, self.timeline)
        if ext is not None:
            self._apply(ext, now)
        self._note(now, 'extension outlook changed')

    def document(self, now: float) -> SpatDocument:
        """The document generated at `now` (before any channel degradation)."""
        self.advance(now)
        return schedule(self.timeline, now, self.revision,
                        self.actuator.outlook(self.timeline, now), self.config.horizon_cycles)

    def _apply(self, ext: RedExtension, now: float) -> None:
        self.timeline = self.timeline.extended(ext.cycle, ext.seconds, ext.trigger_time)
        self._note(now, f'red of cycle {ext.cycle} extended by {ext.seconds} s', ext)

    def _plan_key(self, now: float):
        outlook = self.actuator.outlook(self.timeline, now)
        return (self.timeline.anchor, self.timeline.extensions, outlook)

    def _note(self, now: float, reason: str, ext: RedExtension | None = None) -> None:
        key = self._plan_key(now)
        if key != self._key:
            self._key = key
            self.revision += 1
            self.changes.append(Change(reason, self.revision, ext))
