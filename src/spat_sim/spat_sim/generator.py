"""The SPaT source without ROS: anchoring + plan + actuated extension -> eco_spat/1 documents.

The node feeds it odometry and clock ticks; the lockstep simulator can drive it directly.
`revision` follows the one rule of eco_common.spat_revision: a document gets a new
revision exactly when its schedule changed in a way that rule says needs one (the anchor
moved, an extension shifted the events after its red, a red became extendable again),
and keeps it when the window only rolled on, appended events, or narrowed an uncertain
end (a 0 s extension, the vehicle past the trigger point).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from eco_common.spat_codec import SpatDocument
from eco_common.spat_revision import revision_change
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
    """A new revision and why (for the node's log): the plan changes since the last one,
    and the schedule change that needed it."""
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
        self._pending: list[str] = []                 # plan changes since the last document
        self._pending_extension: RedExtension | None = None
        self._last_document: SpatDocument | None = None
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
        """The document generated at `now` (before any channel degradation), with a new
        revision exactly when eco_common.spat_revision says its change needs one. Each
        document is compared with the previous one; the rule composes, so a consumer
        whose channel lost documents in between sees a consistent stream as well."""
        self.advance(now)
        doc = schedule(self.timeline, now, self.revision,
                       self.actuator.outlook(self.timeline, now), self.config.horizon_cycles)
        if self._last_document is not None:
            change = revision_change(self._last_document, doc)
            if change:
                self.revision += 1
                reasons = '; '.join(self._pending) or 'schedule changed'
                self.changes.append(Change(f'{reasons} ({change})', self.revision,
                                           self._pending_extension))
                doc = replace(doc, revision=self.revision)
        self._pending, self._pending_extension = [], None  # a change that needed none is over
        self._last_document = doc
        return doc

    def _apply(self, ext: RedExtension, now: float) -> None:
        self.timeline = self.timeline.extended(ext.cycle, ext.seconds, ext.trigger_time)
        self._note(now, f'red of cycle {ext.cycle} extended by {ext.seconds} s', ext)

    def _plan_key(self, now: float):
        outlook = self.actuator.outlook(self.timeline, now)
        return (self.timeline.anchor, self.timeline.extensions, outlook)

    def _note(self, now: float, reason: str, ext: RedExtension | None = None) -> None:
        """Remember a plan change for the log of the next revision (the document decides
        whether the change needs one)."""
        key = self._plan_key(now)
        if key != self._key:
            self._key = key
            if reason not in self._pending:
                self._pending.append(reason)
            if ext is not None:
                self._pending_extension = ext
