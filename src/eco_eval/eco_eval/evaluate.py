"""One run's evaluation: window, J, J^B, stitched plan, RMSE and R/G, as a RunReport."""
from __future__ import annotations

import bisect
import dataclasses
import math
from dataclasses import dataclass, field

from eco_bag.bag_reader import RunData, spat_revisions
from eco_common.fuel import FuelModel, UtilityWeights
from eco_common.gap_judge import GapJudge, GapVerdict
from eco_common.lead import LeadSample, LeadTrack
from eco_common.trajectory import EgoState, Trajectory

from eco_eval import metrics as M

KINDS = ('auto', 'robustness', 'resilience', 'both')
DEFAULT_STOP_LINE = 160.0
DEFAULT_EXIT_DISTANCE = 30.0
# J^B is simulated this far past the window's end, so that a benchmark standing at an end
# point on the stop line is seen leaving it (its wait at the red is inside the window).
BENCHMARK_OVERRUN_M = 1.0


@dataclass(frozen=True)
class Convention:
    """A named evaluation convention (METHOD.md, "Evaluation conventions"): the weights and
    the end of the distance window. None: the card's value (else the METHOD.md default)."""
    name: str
    w1: float | None
    w2: float | None
    end: str                 # 'exit': stop line + exit distance; 'stop_line'
    description: str


CONVENTIONS = {
    'bench': Convention('bench', None, None, 'exit',
                        'U = −w1·T_pass − w2·E with the card weights (default 1, 1), from the '
                        'zone entry to stop line + exit distance'),
    'paper': Convention('paper', 0.0, 1.0, 'stop_line',
                        'energy-only U = −E (w1 = 0, w2 = 1), from the zone entry to the stop '
                        'line: the reading of the reference paper\'s magnitudes of U'),
}
DEFAULT_CONVENTION = 'bench'


@dataclass(frozen=True)
class EvalOptions:
    w1: float | None = None                 # None: the convention's, else card, else 1
    w2: float | None = None
    fuel: FuelModel | None = None            # None: METHOD.md coefficients
    end_s: float | None = None               # None: the convention's end point
    kind: str = 'auto'
    baseline: RunData | None = None          # J^B from this run's executed trajectory
    convention: str = DEFAULT_CONVENTION     # a key of CONVENTIONS


@dataclass
class RunReport:
    run: str
    kind: str
    kind_reason: str
    config: M.EvalConfig
    convention: str          # the CONVENTIONS key, plus the explicit options on top of it
    executed: M.TrajectoryMetrics
    benchmark: M.TrajectoryMetrics
    benchmark_source: str
    stitched: M.StitchedMetrics
    tracking: M.Tracking
    indicators: list[M.Indicator]
    spat_revisions: list[int]
    n_plans: int
    notes: list[str] = field(default_factory=list)
    planner_status: dict = field(default_factory=dict)
    consistency: M.PlanConsistency | None = None
    # kept for the plots, not serialised
    executed_traj: Trajectory | None = None
    benchmark_traj: Trajectory | None = None
    plans: list[Trajectory] = field(default_factory=list)
    spat: list = field(default_factory=list)
    # the signal as it ran (state, start), where the source is actuated (SUMO)
    signal_truth: list = field(default_factory=list)
    detector_actuations: list = field(default_factory=list)  # SUMO: the major road's
    # the vehicle ahead: the collision and gap verdict (serialised) and the lead (plots)
    gaps: GapVerdict | None = None
    lead_track: LeadTrack | None = None


def _card_value(card: dict | None, *path, default=None):
    node = card or {}
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return default
        node = node[key]
    return node


def convention_label(options: EvalOptions) -> str:
    """The convention's name, with the explicit options that change it."""
    extra = [f'{k} = {v:g}' for k, v in (('w1', options.w1), ('w2', options.w2),
                                        ('end_s', options.end_s)) if v is not None]
    return options.convention + (f' with {", ".join(extra)}' if extra else '')


def resolve_config(run: RunData, options: EvalOptions) -> tuple[M.EvalConfig, list[str]]:
    if options.convention not in CONVENTIONS:
        raise M.EvaluationError(f'unknown convention {options.convention!r} (known: '
                                f'{", ".join(CONVENTIONS)})')
    conv = CONVENTIONS[options.convention]
    notes = []
    card = run.card

    def weight(option, preset, key):
        if option is not None:
            return option
        return preset if preset is not None else _card_value(card, 'evaluation', key)
    w1 = weight(options.w1, conv.w1, 'w1')
    w2 = weight(options.w2, conv.w2, 'w2')
    if w1 is None or w2 is None:
        notes.append('weights: METHOD.md defaults (no card value)')
    weights = UtilityWeights(float(1.0 if w1 is None else w1), float(1.0 if w2 is None else w2))
    end_s = options.end_s
    if end_s is None:
        stop_line = float(_card_value(card, 'scenario', 'stop_line', default=DEFAULT_STOP_LINE))
        exit_d = _card_value(card, 'scenario', 'exit_distance', default=DEFAULT_EXIT_DISTANCE)
        end_s = stop_line if conv.end == 'stop_line' else stop_line + float(exit_d)
    return M.EvalConfig(weights=weights, fuel=options.fuel or FuelModel(), s_end=float(end_s)), notes


def choose_kind(run: RunData, requested: str, t0: float, t_end: float) -> tuple[list[str], str]:
    """Which indicators to compute, and why."""
    if requested == 'robustness':
        return ['R'], 'requested (--kind robustness)'
    if requested == 'resilience':
        return ['G'], 'requested (--kind resilience)'
    if requested == 'both':
        return ['R', 'G'], 'requested (--kind both)'
    card_kind = run.run_kind_from_card
    if card_kind in ('robustness', 'resilience', 'both'):
        return {'robustness': ['R'], 'resilience': ['G'], 'both': ['R', 'G']}[card_kind], \
            f'card run.kind = {card_kind}'
    revisions = spat_revisions(run.spat, t0, t_end)
    if len(revisions) > 1:
        return ['G'], f'SPaT revision changed during the window ({revisions})'
    return ['R'], 'SPaT revision constant during the window'


def summarize_planner_status(status: list[tuple[float, dict[str, str]]]) -> dict:
    """Solve times and fallbacks from /planning/status 'planner' entries."""
    if not status:
        return {}
    from eco_planner_pkg.status import fallback_broke, fallback_cause
    solve = []
    fallbacks = broke = 0
    causes: dict[str, int] = {}
    by: dict[str, int] = {}
    for _t, values in status:
        try:
            solve.append(float(values.get('solve_ms', 'nan')))
        except ValueError:
            pass
        if str(values.get('fallback', '')).lower() in ('true', '1', 'yes'):
            fallbacks += 1
            cause = fallback_cause(str(values.get('status', ''))) or 'unnamed'
            causes[cause] = causes.get(cause, 0) + 1
            broke += fallback_broke(str(values.get('status', '')))
            # whose fallback (status.FALLBACK_BY_*); bags from before the key: 'unrecorded'
            whose = str(values.get('fallback_by', '')) or 'unrecorded'
            by[whose] = by.get(whose, 0) + 1
    solve = [x for x in solve if math.isfinite(x)]
    plugins = sorted({v.get('plugin', '') for _t, v in status} - {''})
    # each cause counted: the bench's own (planner_exception, deadline, contract) and what
    # the plugin flagged itself (e.g. the optimization's solver_failed); and how many of the
    # bench's fallback plans broke the contract themselves (replaced by a bounded stop)
    summary = {'messages': len(status), 'fallbacks': fallbacks,
               'fallback_causes': dict(sorted(causes.items())),
               'fallbacks_by': dict(sorted(by.items())),
               'fallback_broke_contract': broke, 'plugins': plugins}
    if solve:
        solve.sort()
        summary.update(solve_ms_median=solve[len(solve) // 2], solve_ms_max=solve[-1])
    return summary


def regenerate_benchmark(run: RunData, cfg: M.EvalConfig, t0: float, v0: float) -> Trajectory:
    from eco_planner_pkg.plugin_api import PlannerLimits
    from eco_planner_pkg.plugins.stop_and_go import simulate_benchmark

    if not run.spat:
        raise M.EvaluationError(f'{run.source}: no valid SPaT recorded, so J^B cannot be '
                                'regenerated; pass --baseline RUN')
    card = run.card
    stop_line = float(_card_value(card, 'scenario', 'stop_line', default=DEFAULT_STOP_LINE))
    planner_params = _card_value(card, 'planner', 'params', default={}) or {}
    # Simulated past the end point: ending it *at* an end point on the stop line would end
    # it on arrival there and drop its wait at the red (the --end-s 160 bug).
    end_s = max(cfg.s_end, stop_line) + BENCHMARK_OVERRUN_M
    kwargs = {'stop_line': stop_line, 'exit_s': end_s}
    for key in ('v_exp', 'v_max', 'a_min', 'a_max', 'j_min', 'j_max'):
        if key in planner_params:
            kwargs[key] = float(planner_params[key])
    limits = PlannerLimits(**kwargs)
    start = EgoState(s=cfg.s_start, v=max(v0, 0.0), a=0.0, stamp=t0)
    # the vehicle ahead as it was reported: the benchmark driver follows the same one
    track = lead_track(run)
    lead_at = track.at if track is not None else None
    if run.signal_truth:
        # an actuated signal: the benchmark driver meets the light as it really ran
        from eco_common.signal_truth import as_document
        return simulate_benchmark([(t0, as_document(run.signal_truth, stop_line, t0))],
                                  start, end_s, limits, lead_at=lead_at)
    return simulate_benchmark(run.spat, start, end_s, limits, lead_at=lead_at)


def lead_track(run: RunData) -> LeadTrack | None:
    """The lead as reported (point 0 of each report), or None for a run without one."""
    samples = [LeadSample(lead.stamp, float(lead.s[0]), float(lead.v[0]), float(lead.a[0]),
                          lead.length) for _t, lead in run.lead if lead is not None]
    return LeadTrack(samples) if samples else None


def judge_gaps(run: RunData) -> GapVerdict | None:
    """The collision and gap verdict of a run with a lead (eco_common.gap_judge), from the
    recorded odometry and lead reports in receive order, as the monitor judged them."""
    if not run.lead or run.executed is None:
        return None
    judge = GapJudge()
    ex = run.executed
    events = sorted([(float(t), 0, i) for i, t in enumerate(ex.t)]
                    + [(t, 1, i) for i, (t, _lead) in enumerate(run.lead)])
    last: tuple[float, float] | None = None
    for t, kind, i in events:
        if kind == 0:
            last = (float(ex.s[i]), float(ex.v[i]))
            judge.on_state(t, *last)
        else:
            judge.on_lead(run.lead[i][1], t, *(last or (None, 0.0)))
    return judge.finish(float(ex.t[-1]))


def evaluate_run(run: RunData, options: EvalOptions | None = None) -> RunReport:
    options = options or EvalOptions()
    if run.executed is None or len(run.executed) < 2:
        raise M.EvaluationError(f'{run.source}: no executed trajectory (/vehicle/odom has '
                                f'{run.topic_counts.get("/vehicle/odom", 0)} messages)')
    cfg, notes = resolve_config(run, options)
    notes = list(run.notes) + notes
    if run.truncated:
        notes.append('bag truncated (recorder killed): evaluated the readable chunks')
    executed = run.executed.as_trajectory()
    exec_metrics = M.trajectory_metrics(executed, cfg)
    if not exec_metrics.complete:
        notes.append(f'executed trajectory ends at s = {executed.s[-1]:.2f} m, before the end '
                     f'point {cfg.s_end} m: T_pass and E cover the recorded part only')
    t0, t_end = exec_metrics.t_start, exec_metrics.t_end
    v0 = float(executed.sample(t0).v)
    if options.baseline is not None:
        if options.baseline.executed is None:
            raise M.EvaluationError(f'baseline {options.baseline.source} has no /vehicle/odom')
        bench_traj = options.baseline.executed.as_trajectory()
        source = f'baseline run {options.baseline.source}'
    else:
        bench_traj = regenerate_benchmark(run, cfg, t0, v0)
        source = ('stop_and_go.simulate_benchmark over the signal as it ran (the record)'
                  if run.signal_truth else
                  'stop_and_go.simulate_benchmark over the recorded SPaT')
    bench_metrics = M.trajectory_metrics(bench_traj, cfg)
    if not bench_metrics.complete:
        notes.append('J^B does not reach the end point')
    stitched = M.stitched_plan(run.plans, cfg)
    if not run.plans:
        notes.append('no plans recorded on /planning/trajectory')
    elif not stitched.complete:
        notes.append('the stitched plan does not reach the end point')
    tracking = M.tracking_errors(executed, run.plans, t0, t_end)
    names, reason = choose_kind(run, options.kind, t0, t_end)
    short = [label for label, metrics in (('the executed trajectory', exec_metrics),
                                          ('J^B', bench_metrics), ('the stitched plan', stitched))
             if not metrics.complete]
    if short:
        # METHOD.md compares trajectories over one distance window; a run that stopped short
        # would be compared over a shorter distance and give a meaningless ratio.
        why = f'{" and ".join(short)} does not reach the end point {cfg.s_end} m'
        indicators = [M.Indicator(n, None, why, cause=M.UNDEFINED_SHORT) for n in names]
    else:
        indicators = [M.indicator(n, exec_metrics.utility, bench_metrics.utility,
                                  stitched.utility) for n in names]
    planner_status = summarize_planner_status(run.planning_status)
    flagged = M.fallback_plans(planner_status)
    if flagged:
        indicators = [dataclasses.replace(i, fallback_plans=flagged) if i.value is not None
                      else i for i in indicators]
    consistency = M.plan_consistency(executed, run.plans, t0, _revision_lookup(run.spat))
    if math.isnan(stitched.delta_median):
        notes.append('δ unknown (fewer than two plans)')
    return RunReport(run.source, '/'.join(names), reason, cfg, convention_label(options),
                     exec_metrics, bench_metrics,
                     source, stitched, tracking, indicators,
                     spat_revisions(run.spat, t0, t_end), len(run.plans), notes,
                     planner_status=planner_status,
                     consistency=consistency,
                     executed_traj=executed, benchmark_traj=bench_traj, plans=run.plans,
                     spat=run.spat, signal_truth=list(run.signal_truth),
                     detector_actuations=list(run.detector_actuations),
                     gaps=judge_gaps(run), lead_track=lead_track(run))



def _revision_lookup(spat: list):
    """revision_at(t): the revision of the latest SPaT document received at or before t."""
    times = [when for when, _doc in spat]
    revisions = [doc.revision for _when, doc in spat]

    def revision_at(t: float):
        k = bisect.bisect_right(times, t) - 1
        return revisions[k] if k >= 0 else None
    return revision_at
