"""SUMO as spat_sim's signal source: what SpatGenerator is for the fixed-time plan.

The node, the lockstep and the honesty measurement build it from spat_sim_node's flat
parameters (factory.make_spat_core with `source: sumo`); it answers the generator's calls
(`on_odom`, `advance`, `document`, `changes`, `entry`) so the V2X channel, the node's
timer and the lockstep loop run unchanged. The signal is SUMO's, not anchored to the
ego: t0 (the ego's crossing of s = 0) is still measured, for the evaluation window only.
`lead(now)` is SUMO's vehicle ahead of the ego (SumoIntersection.lead), `lead_record` its
ground truth.
"""
from __future__ import annotations

import shutil
import tempfile

from eco_common.lead import LeadPrediction, LeadSample
from eco_common.spat_codec import SpatDocument
from eco_common.trajectory import OdomSample

from spat_sim.anchor import EntryAnchor
from spat_sim.generator import Change
from spat_sim.sumo.intersection import SignalRecord, SumoIntersection
from spat_sim.sumo.scenario import SumoScenario, build


class SumoSpatSource:
    def __init__(self, scenario: SumoScenario, start_time: float, warmup_s: float,
                 directory: str = '', intersection_id: int = 1, group_id: int = 1,
                 fault_after_s: float = 0.0, fault: str = 'stop'):
        self.scenario = scenario
        self._tmp = None
        if not directory:
            self._tmp = tempfile.mkdtemp(prefix='eco-sumo-')
            directory = self._tmp
        self.built = build(scenario, directory)
        self.entry = EntryAnchor()
        self.entry.start(start_time)
        self.sumo = SumoIntersection(scenario, self.built, start_time, warmup_s,
                                     intersection_id=intersection_id, group_id=group_id,
                                     fault_after_s=fault_after_s, fault=fault)
        self.changes: list[Change] = []   # the node logs them, as the generator's

    @property
    def record(self) -> SignalRecord:
        return self.sumo.record

    def on_odom(self, sample: OdomSample) -> None:
        self.entry.on_odom(sample)
        self.sumo.on_odom(sample.s, sample.v)

    def advance(self, now: float) -> None:
        self.sumo.advance(now)

    def document(self, now: float) -> SpatDocument:
        known = len(self.sumo.revisions_needed)
        doc = self.sumo.document(now)
        for _when, why in self.sumo.revisions_needed[known:]:
            self.changes.append(Change(f'SUMO schedule changed ({why})', doc.revision))
        return doc

    def lead(self, now: float) -> LeadPrediction | None:
        """The vehicle ahead of the ego at `now`, SUMO first brought to `now` exactly as
        `document(now)` brings it (asked at a time SUMO has passed, it steps nothing)."""
        return self.sumo.lead(now)

    @property
    def lead_record(self) -> list[LeadSample]:
        """The lead as SUMO ran it (SumoIntersection.lead_record), the gap judge's truth."""
        return self.sumo.lead_record

    def describe(self) -> str:
        sc = self.scenario
        demand = ', '.join(f'{m} {v:g}' for m, v in sorted(sc.demand.items()) if v)
        return (f'SUMO actuated intersection: major green [{sc.major_green.min_s:g}, '
                f'{sc.major_green.max_s:g}] s, ego green [{sc.minor_green.min_s:g}, '
                f'{sc.minor_green.max_s:g}] s, demand veh/h {demand}, seed {sc.seed}, '
                f'network in {self.built.directory}')

    def close(self) -> None:
        self.sumo.close()
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None
