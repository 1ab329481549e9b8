"""What the bench requires of a planner plugin, run against any installed one.

`eco-planner check NAME` prints these as one line each; a plugin's own test suite calls
`check_plugin(NAME)` (the package `eco-planner new` writes has that test). The checks:

| check | passes when |
|---|---|
| loads | the entry point imports, its API version is supported, its parameters are read-only ParamSpecs |
| configures | `configure()` with the default parameters and the default limits returns |
| plans | every call over `SITUATIONS` random situations returns a `Trajectory` from `now` on the dt grid, finite, with the meta keys |
| contract | no plan the plugin does not flag as its own fallback breaks the plan contract (`contract.PlanContract`, crossing rule included) |
| lead | a plugin told of the vehicle ahead (API 3, `plan(..., lead=)`): no plan it does not flag reaches the lead's predicted rear, over `LEAD_SITUATIONS` seeded leads it can stay behind within its limits; informational for a plugin that plans without the lead (the tracker's gap layer keeps it off) |
| repeatable | the same call after `reset()` gives the same plan (lockstep rows are repeatable) |
| time | informational: median and largest call time against the node's `plan_deadline_ms` |

The situations are seeded, so a failure names a situation that can be run again: random
ego states within the limits and random signal timings over every SPaT state, with stale
and conservative views among them, the same kind the bench's own property tests draw.
A plan the plugin flags itself (`meta['fallback']`) is allowed to break the contract: the
bench replaces it at run time and counts it, and the check reports how many there were.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from eco_common.lead import FOLLOW_MIN_GAP_M, LeadPrediction, predict
from eco_common.spat_codec import STATES, SignalEvent, SignalGroup, SpatDocument
from eco_common.trajectory import EgoState, Trajectory

from eco_planner_pkg.contract import PlanContract
from eco_planner_pkg.parameters import NODE_PARAMS
from eco_planner_pkg.plugin_api import (
    META_FALLBACK,
    META_KEYS,
    PlannerLimits,
    PlannerPlugin,
    SignalView,
    api_label,
    takes_lead,
)
from eco_planner_pkg.profiles import stop_distance
from eco_planner_pkg.registry import REGISTRY, UnknownPlannerError, available_planners

SITUATIONS = 300
SEED = 20261224
PLAN_DEADLINE_MS = next(s.default for s in NODE_PARAMS if s.name == 'plan_deadline_ms')
SIGNAL_STATES = ('red', 'green', 'yellow', 'red', 'green') + tuple(STATES)


@dataclass(frozen=True)
class CheckResult:
    name: str
    ok: bool | None   # None: informational, neither pass nor fail
    detail: str

    def __str__(self) -> str:
        word = 'INFO' if self.ok is None else 'PASS' if self.ok else 'FAIL'
        return f'{word:4}  {self.name:10}  {self.detail}'


@dataclass(frozen=True)
class Situation:
    index: int
    now: float
    ego: EgoState
    view: SignalView


def situations(limits: PlannerLimits, count: int = SITUATIONS,
               seed: int = SEED) -> list[Situation]:
    """Seeded random ego states (0-200 m, 0-v_max, a_min-a_max) and signal views (1-7
    events of any state, 0.5-60 s each, up to 6 s of extension; one view in ten stale)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        now = float(rng.uniform(0.0, 100.0))
        t = now - float(rng.uniform(0.0, 40.0))
        events = []
        for _ in range(int(rng.integers(1, 8))):
            state = str(rng.choice(SIGNAL_STATES))
            likely = float(rng.uniform(0.5, 60.0))
            extra = float(rng.uniform(0.0, 6.0))
            events.append(SignalEvent(state, t, t + likely, t + likely + extra, t + likely))
            t += likely
        doc = SpatDocument(1, int(rng.integers(0, 6)), now, limits.stop_line,
                           (SignalGroup(1, tuple(events)),))
        view = SignalView(doc, None, bool(rng.integers(0, 2)), bool(rng.random() < 0.1))
        ego = EgoState(float(rng.uniform(0.0, 200.0)), float(rng.uniform(0.0, limits.v_max)),
                       float(rng.uniform(limits.a_min, limits.a_max)), now)
        out.append(Situation(i, now, ego, view))
    return out


def shape_problem(plan, now: float, limits: PlannerLimits) -> str:
    """'' for a plan the bench can read and stitch (the contract's rules of form, with
    its tolerances) that carries the meta keys, else what is wrong."""
    shape = PlanContract(limits).shape_problem(plan, now)
    if shape:
        return shape
    missing = [k for k in META_KEYS if k not in plan.meta]
    return f'meta lacks {", ".join(missing)}' if missing else ''


def _same(a: Trajectory, b: Trajectory) -> bool:
    return len(a.t) == len(b.t) and all(np.array_equal(x, y) for x, y in (
        (a.t, b.t), (a.s, b.s), (a.v, b.v), (a.a, b.a)))


def check_plugin(name: str, count: int = SITUATIONS, seed: int = SEED) -> list[CheckResult]:
    """Every check on the installed planner `name`, in order; later ones are skipped (not
    run, not listed) once one that they need has failed."""
    results: list[CheckResult] = []
    eps = available_planners()
    if name not in eps:
        return [CheckResult('loads', False, str(UnknownPlannerError(
            'planner', name, sorted(eps))))]
    reasons = _Reasons()
    cls = REGISTRY.load_class(eps[name], reasons)
    if cls is None:
        return [CheckResult('loads', False, reasons.last or f'{eps[name].value}: unusable')]
    results.append(CheckResult('loads', True, f'{eps[name].value}, {api_label(cls)}, '
                               f'{len(cls.parameters)} parameter(s)'))
    if hasattr(cls, 'offer'):  # plugins.external: the plans come from another process
        return [*results, CheckResult('plans', None, 'its plans come from a process of its '
                                      'own (planner.plugin: external); the contract checks '
                                      'each at run time: try it with eco-run')]
    limits = PlannerLimits()
    try:
        plugin: PlannerPlugin = cls()
        plugin.configure({**cls.default_params(), **limits.as_dict()})
    except Exception as err:  # noqa: BLE001 - the plugin's error is the finding
        return [*results, CheckResult('configures', False, f'{type(err).__name__}: {err}')]
    results.append(CheckResult('configures', True, 'default parameters and limits'))

    cases = situations(limits, count, seed)
    contract = PlanContract(limits)
    plans: list[Trajectory] = []
    times_ms: list[float] = []
    for case in cases:
        t0 = time.perf_counter()
        try:
            plan = plugin.plan(case.ego, case.view, case.now)
        except Exception as err:  # noqa: BLE001
            return [*results, CheckResult('plans', False, f'situation {case.index} ({_say(case)})'
                                          f': {type(err).__name__}: {err}')]
        times_ms.append((time.perf_counter() - t0) * 1e3)
        shape = shape_problem(plan, case.now, limits)
        if shape:
            return [*results, CheckResult('plans', False,
                                          f'situation {case.index} ({_say(case)}): {shape}')]
        plans.append(plan)
    results.append(CheckResult('plans', True, f'{len(cases)} situations (seed {seed})'))

    flagged = broken = 0
    first = ''
    for case, plan in zip(cases, plans, strict=True):
        rule = contract.problem(plan, case.now, case.view)
        if plan.meta.get(META_FALLBACK):
            flagged += 1
        elif rule:
            broken += 1
            first = first or f'situation {case.index} ({_say(case)}): {rule}'
    tail = f'; {flagged} flagged as the plugin\'s own fallback (the bench replaces those)'
    results.append(CheckResult(
        'contract', broken == 0, (f'{broken} unflagged plan(s) break it, first {first}'
                                  if broken else f'{len(cases) - flagged} plans keep it') + tail))

    results.append(_lead_check(plugin, limits, seed))

    unequal = []
    for case in cases[:20]:
        plugin.reset()
        again = plugin.plan(case.ego, case.view, case.now)
        plugin.reset()
        once_more = plugin.plan(case.ego, case.view, case.now)
        if not _same(again, once_more):
            unequal.append(case.index)
    results.append(CheckResult('repeatable', not unequal,
                               'the same call after reset() gives the same plan' if not unequal
                               else f'situations {unequal[:5]} differ after reset()'))
    times_ms.sort()
    results.append(CheckResult(
        'time', None, f'median {times_ms[len(times_ms) // 2]:.2f} ms, largest '
                      f'{times_ms[-1]:.2f} ms per call here; the node allows '
                      f'plan_deadline_ms = {PLAN_DEADLINE_MS:g}'))
    return results


LEAD_SITUATIONS = 100


def lead_situations(limits: PlannerLimits, count: int = LEAD_SITUATIONS,
                    seed: int = SEED) -> list[tuple[Situation, LeadPrediction]]:
    """Seeded situations on a green approach with a vehicle ahead that the ego can stay
    behind within its limits: a jerk-limited stop at |a_min| from the ego's state ends at
    least FOLLOW_MIN_GAP_M behind where the lead, braking as predicted, stops."""
    rng = np.random.default_rng(seed + 1)
    jerk = limits.jerk
    out: list[tuple[Situation, LeadPrediction]] = []
    while len(out) < count:
        now = float(rng.uniform(0.0, 100.0))
        doc = SpatDocument(1, 0, now, limits.stop_line, (SignalGroup(1, (
            SignalEvent('green', now - 10.0, now + 200.0, now + 200.0, now + 200.0),)),))
        ego = EgoState(float(rng.uniform(0.0, 120.0)), float(rng.uniform(0.0, limits.v_max)),
                       float(rng.uniform(limits.a_min, limits.a_max)), now)
        v_lead = float(rng.uniform(0.0, limits.v_max))
        a_lead = float(rng.uniform(-1.5, 0.5)) if v_lead > 0 else 0.0
        gap = float(rng.uniform(2.0, 80.0))
        lead = predict(ego.s + gap, v_lead, a_lead, 4.6, now, horizon_s=20.0)
        lead_stop = float(lead.s[-1]) - (ego.s + gap) if a_lead < 0 else float('inf')
        ego_stop = stop_distance(ego.v, ego.a, -limits.a_min, jerk)
        if ego_stop + FOLLOW_MIN_GAP_M < gap + lead_stop:
            out.append((Situation(len(out), now, ego, SignalView(doc)), lead))
    return out


def _lead_check(plugin: PlannerPlugin, limits: PlannerLimits, seed: int) -> CheckResult:
    if not takes_lead(plugin):
        return CheckResult('lead', None, 'plans without the vehicle ahead (no lead= in '
                           "plan()): the tracker's gap layer keeps it off the car ahead")
    contract = PlanContract(limits)
    reached = flagged = 0
    first = ''
    cases = lead_situations(limits, seed=seed)
    for case, lead in cases:
        try:
            plan = plugin.plan(case.ego, case.view, case.now, lead=lead)
        except Exception as err:  # noqa: BLE001
            return CheckResult('lead', False, f'lead situation {case.index} ({_say(case)}, '
                               f'lead {float(lead.s[0]) - case.ego.s:.1f} m ahead): '
                               f'{type(err).__name__}: {err}')
        if plan.meta.get(META_FALLBACK):
            flagged += 1
            continue
        rule = contract.problem(plan, case.now, case.view, lead)
        if rule:
            reached += 1
            first = first or (f'lead situation {case.index} ({_say(case)}, lead '
                              f'{float(lead.s[0]) - case.ego.s:.1f} m ahead at '
                              f'{float(lead.v[0]):.1f} m/s): {rule}')
    tail = f'; {flagged} flagged as the plugin\'s own fallback'
    return CheckResult('lead', reached == 0,
                       (f'{reached} unflagged plan(s) break the rules with a lead, first '
                        f'{first}' if reached else
                        f'{len(cases) - flagged} plans behind {len(cases)} leads keep the '
                        'rules') + tail)


class _Reasons:
    """A logger for the registry that keeps why a plugin did not load."""
    last = ''

    def warning(self, text: str) -> None:
        self.last = text


def _say(case: Situation) -> str:
    return (f's={case.ego.s:.1f} v={case.ego.v:.2f} a={case.ego.a:.2f} at t={case.now:.1f}, '
            f'{case.view.phase_at(case.now)} now')
