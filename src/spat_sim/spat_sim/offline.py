"""Offline SPaT: the document spat_sim_node would publish at any time, without running it.

For the evaluator (recompute or check recorded SPaT), the lockstep simulator and tests.
Given the plan, the anchor t0 and the extension event (when it fired and by how much),
`document_at(stamp)` is the node's document at `stamp` with a fixed anchor and a
distance trigger: revision 0 with actuated max_end bounds before the trigger, the extended
(now certain) red from the trigger on, with revision 1 when the extension moved the
schedule (a 0 s extension only narrows the red's end, which by eco_common.spat_revision
needs no new revision, so it stays 0). `phase_at` is the ground truth.
"""
from __future__ import annotations

from dataclasses import dataclass

from eco_common.spat_codec import SpatDocument

from spat_sim.signal_plan import (
    ANY_RED,
    ExtensionOutlook,
    Phase,
    SignalPlan,
    Timeline,
    schedule,
)


@dataclass(frozen=True)
class OfflineSpat:
    plan: SignalPlan
    anchor: float
    trigger_time: float | None = None  # when the extension fired; None: it never did
    extension_s: float = 0.0
    max_extension_s: float = 6.0
    extendable: bool = True            # False: trigger 'none', documents carry no bound
    horizon_cycles: int = 2

    def _base(self) -> Timeline:
        return Timeline(self.plan, self.anchor)

    def truth(self) -> Timeline:
        """The timeline as it actually ran (with the extension, if it fired)."""
        base = self._base()
        if self.trigger_time is None:
            return base
        return base.extended(base.red_for(self.trigger_time), self.extension_s,
                             self.trigger_time)

    def fired_by(self, t: float) -> bool:
        return self.trigger_time is not None and t >= self.trigger_time

    def phase_at(self, t: float) -> Phase:
        return self.truth().phase_at(t)

    def document_at(self, stamp: float) -> SpatDocument:
        if self.fired_by(stamp):
            revision = 1 if self.extension_s > 0.0 else 0
            return schedule(self.truth(), stamp, revision, ExtensionOutlook(),
                            self.horizon_cycles)
        outlook = (ExtensionOutlook(ANY_RED, self.max_extension_s) if self.extendable
                   else ExtensionOutlook())
        return schedule(self._base(), stamp, 0, outlook, self.horizon_cycles)
