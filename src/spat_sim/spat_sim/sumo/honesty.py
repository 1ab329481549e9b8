"""How honest SUMO's SPaT is: every announced end range against the end that happened.

For each phase of the ego's movement that ended at T, the document published 5 s before
(`lead_s`) is looked up, and in it the event of that phase (same state, its start range
holding the phase's real start): the phase is honest when T lies in [min_end, max_end];
likely_end's error is likely_end - T. Realised red extensions are each red's length above
the shortest red the program allows (`SumoScenario.ego_red_min_s`). The ego is not in the
network (no vehicle on its approach), so this is the controller under cross traffic alone.
"""
from __future__ import annotations

import math
import tempfile
from collections import deque
from dataclasses import dataclass, replace

import numpy as np
from eco_common.signal_truth import red_extensions
from eco_common.spat_revision import start_range

from spat_sim.sumo.intersection import SumoIntersection
from spat_sim.sumo.scenario import SumoScenario, build

LEAD_S = 5.0
START = 1000.0


@dataclass(frozen=True)
class PhaseEnd:
    state: str
    start: float
    end: float
    min_end: float
    max_end: float
    likely_end: float

    @property
    def inside(self) -> bool:
        return self.min_end - 1e-6 <= self.end <= self.max_end + 1e-6


@dataclass(frozen=True)
class Honesty:
    demand_vph: float
    seed: int
    hours: float
    ends: tuple[PhaseEnd, ...]
    extensions: tuple[float, ...]     # s above the shortest red, one per complete red
    revisions: int
    wall_s: float

    @property
    def outside(self) -> list[PhaseEnd]:
        return [e for e in self.ends if not e.inside]

    def likely_error(self, state: str | None = None) -> np.ndarray:
        return np.array([e.likely_end - e.end for e in self.ends
                         if state is None or e.state == state])


def measure(scenario: SumoScenario, hours: float = 1.0, lead_s: float = LEAD_S) -> Honesty:
    import time
    wall = time.perf_counter()
    ends: list[PhaseEnd] = []
    recent: deque = deque()
    with tempfile.TemporaryDirectory(prefix='eco-sumo-') as tmp:
        built = build(scenario, tmp)
        with SumoIntersection(scenario, built, START, ego=False) as sumo:
            seen = 1
            now = START
            stop = START + hours * 3600.0
            while now < stop:
                doc = sumo.document(now)
                recent.append(doc)
                while recent and recent[0].stamp < now - 2 * lead_s - 1.0:
                    recent.popleft()
                phases = sumo.record.phases()
                while seen < len(phases):       # phases[seen - 1] ended at phases[seen] start
                    (state, start), (_next, end) = phases[seen - 1], phases[seen]
                    seen += 1
                    if start < START:
                        continue
                    announced = _announced(recent, end - lead_s, state, start)
                    if announced is not None:
                        ends.append(PhaseEnd(state, start, end, *announced))
                now = round(now + scenario.step_s, 6)
            extensions = red_extensions(sumo.record.phases(), scenario.ego_red_min_s, START)
            revisions = sumo.revision
    return Honesty(scenario.major_demand, scenario.seed, hours,
                   tuple(ends), extensions, revisions, time.perf_counter() - wall)


def _announced(recent, at: float, state: str, start: float):
    doc = next((d for d in reversed(recent) if d.stamp <= at + 1e-9), None)
    if doc is None:
        return None
    events = doc.groups[0].events
    for i, ev in enumerate(events):
        lo, hi = start_range(events, i)
        if i == 0:
            lo = min(lo, ev.start)
        if ev.state == state and lo - 1e-6 <= start <= hi + 1e-6:
            return ev.min_end, ev.max_end, ev.likely_end
    return math.nan, math.nan, math.nan  # no event of the document told this phase


def _quantiles(values, qs=(50, 95)) -> str:
    arr = np.abs(np.asarray(values, dtype=float))
    return ' / '.join(f'{np.percentile(arr, q):.2f}' for q in qs) if len(arr) else '–'


def main(args=None) -> int:
    """eco-sumo-honesty: SUMO's SPaT against what SUMO then did, per demand level."""
    import argparse

    from spat_sim.sumo.scenario import ScenarioError
    parser = argparse.ArgumentParser(prog='eco-sumo-honesty', description=main.__doc__)
    parser.add_argument('--demand', nargs='+', type=float, default=[300.0, 900.0, 1500.0],
                        metavar='VPH', help='major road veh/h, both directions (default '
                        '300 900 1500)')
    parser.add_argument('--hours', type=float, default=1.0, help='SUMO time per level and '
                        'seed (default 1)')
    parser.add_argument('--seeds', type=int, nargs='+', default=[1], help='SUMO seeds')
    parser.add_argument('--lead', type=float, nargs='+', default=[LEAD_S],
                        help='seconds before each phase end the announcement is taken '
                        '(default 5)')
    opts = parser.parse_args(args)
    if opts.hours <= 0 or any(x < 0 for x in opts.demand):
        parser.error('--hours must be > 0 and --demand >= 0')
    print('| veh/h | seed | lead (s) | phase ends | outside [min_end, max_end] | '
          '|likely_end − end| p50 / p95 (s): all | red | realised extension (s) min / p50 / '
          'p95 / max | revisions | SUMO × real time |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    bad = 0
    for demand in opts.demand:
        for seed in opts.seeds:
            for lead in opts.lead:
                try:
                    scenario = replace(SumoScenario(), seed=seed).with_demand(demand)
                    h = measure(scenario, opts.hours, lead)
                except ScenarioError as err:
                    print(f'eco-sumo-honesty: {err}')
                    return 2
                ext = np.asarray(h.extensions)
                ext_text = ' / '.join(f'{np.percentile(ext, q):.1f}' for q in (0, 50, 95, 100)) \
                    if len(ext) else '–'
                bad += len(h.outside)
                print(f'| {demand:g} | {seed} | {lead:g} | {len(h.ends)} | {len(h.outside)} | '
                      f'{_quantiles(h.likely_error())} | {_quantiles(h.likely_error("red"))} | '
                      f'{ext_text} | {h.revisions} | {h.hours * 3600 / h.wall_s:.0f} |')
    return 1 if bad else 0


if __name__ == '__main__':
    raise SystemExit(main())
