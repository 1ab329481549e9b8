"""The evaluation of METHOD.md as pure functions over Trajectory objects.

- Window: every trajectory is cut by distance, from s_start (zone entry, 0) to s_end
  (stop line + 30 m by default). t0 is when the executed s crosses s_start.
- U(J) = w1·(−T_pass) + w2·(−E(J)), E by FuelModel.energy (trapezoid over the samples).
- Stitched plan: the first-δ segment (t, t_next] of every plan J*_t, each cut to the same
  distance window; the last plan runs to the end distance. Σ U over the segments.
- R or G = (U(J) − U(J^B)) / (Σ U(J*_t(t, t+δ]) − U(J^B)).
- RMSE: at every executed sample in the window, against the plan in force then (the
  latest plan with stamp ≤ τ).
- Conditioning: an indicator whose denominator is small against U is flagged (METHOD.md,
  "Conditioning"); plan consistency: how well plans predict the executed position ahead.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from eco_common.crossing import crossing_time
from eco_common.fuel import FuelModel, UtilityWeights
from eco_common.trajectory import Trajectory

# How R and G read, stated in every report (METHOD.md).
DIRECTION = '1 = the promised gain was kept; higher = better'
# The indicators need a promised gain: Σ U(J*) − U(J^B) at least this (utility units).
PROMISE_MIN = 1e-9
# Conditioning rule of METHOD.md: a single run's indicator is ill-conditioned when its
# denominator |Σ U(J*) − U(J^B)| is below this share of |U(J^B)| ...
CONDITION_SHARE = 0.02
# ... and is not the planner's alone when more than this share of the planner's cycles
# published a fallback plan (the bench's, or one the plugin flagged itself): then the
# indicator measures those plans as much as the planner (METHOD.md, "Whose plans").
FALLBACK_SHARE = 0.10
# ... and a cell of repeats when the mean denominator is below this many repeat standard
# deviations of U(J).
CONDITION_STD_FACTOR = 5.0
# Plan consistency: how far ahead a plan's position is compared with the executed one.
CONSISTENCY_HORIZON_S = 5.0
SAME_TIME_S = 1e-6        # two samples closer in time than this are one instant


class EvaluationError(ValueError):
    """The inputs do not allow an evaluation (e.g. the vehicle never entered the zone)."""


@dataclass(frozen=True)
class EvalConfig:
    weights: UtilityWeights = field(default_factory=UtilityWeights)
    fuel: FuelModel = field(default_factory=FuelModel)
    s_start: float = 0.0
    s_end: float = 190.0
    stop_speed: float = 0.1   # below this the vehicle counts as stopped (m/s)
    go_speed: float = 0.5     # above this it is moving again (hysteresis against noise)
    # the speed is averaged over this window before stops are counted: a measured speed
    # carries sensor noise (0.15 m/s std on the heaviest ladder step), which crosses both
    # thresholds while the vehicle creeps or waits, and one real stop read as several
    stop_window_s: float = 1.0

    def as_dict(self) -> dict:
        return {'weights': self.weights.as_dict(), 'fuel_coefficients': self.fuel.as_dict(),
                'window_s': [self.s_start, self.s_end], 'stop_speed': self.stop_speed,
                'go_speed': self.go_speed, 'stop_window_s': self.stop_window_s}


@dataclass(frozen=True)
class TrajectoryMetrics:
    t_start: float
    t_end: float
    t_pass: float
    energy: float
    utility: float
    stops: int
    complete: bool          # reached the end distance

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PlanSegment:
    stamp: float
    t_from: float
    t_to: float
    duration: float
    energy: float
    utility: float


@dataclass(frozen=True)
class StitchedMetrics:
    segments: tuple[PlanSegment, ...]
    duration: float
    energy: float
    utility: float
    complete: bool
    delta_median: float

    def as_dict(self) -> dict:
        return {'n_segments': len(self.segments), 'duration': self.duration,
                'energy': self.energy, 'utility': self.utility, 'complete': self.complete,
                'delta_median': self.delta_median}


@dataclass(frozen=True)
class Tracking:
    t: np.ndarray
    e_s: np.ndarray
    e_v: np.ndarray
    rmse_s: float
    rmse_v: float
    max_abs_e_s: float


# Why an indicator is undefined (Indicator.cause)
UNDEFINED_NO_PROMISE = 'the plans promise no gain over the benchmark'
UNDEFINED_SHORT = 'a trajectory does not reach the end point'


@dataclass(frozen=True)
class Indicator:
    name: str                 # 'R' or 'G'
    value: float | None
    reason: str = ''          # why the value is undefined, with this run's figures
    cause: str = ''           # the reason's fixed part, the same for every run it applies
    #                           to (UNDEFINED_*): tables over many runs group by it
    ill_conditioned: str = ''  # why the value is not to be trusted (METHOD.md), else ''
    fallback_plans: str = ''   # why the value is not the planner's alone (METHOD.md), else ''

    def text(self, digits: int = 4) -> str:
        """The indicator as every report shows it: never a bare number when flagged."""
        if self.value is None:
            return f'{self.name} undefined'
        flags = [f'{label}: {why}' for label, why in (('ill-conditioned', self.ill_conditioned),
                                                      ('fallback plans', self.fallback_plans))
                 if why]
        shown = f'{self.name} = {self.value:.{digits}f}'
        return f'{shown} ({"; ".join(flags)})' if flags else shown


def joined_flags(indicators, field: str, named: bool = True) -> str:
    """The reasons under `field` ('ill_conditioned' or 'fallback_plans') over a run's
    indicators, joined with '; ', each after its indicator's name unless named=False.
    `indicators`: Indicator objects, or report.json's {name: {...}} mapping."""
    pairs = (indicators.items() if isinstance(indicators, dict)
             else ((i.name, i) for i in indicators))
    reasons = []
    for name, indicator in pairs:
        why = (indicator.get(field) if isinstance(indicator, dict)
               else getattr(indicator, field, ''))
        if why:
            reasons.append(f'{name}: {why}' if named else str(why))
    return '; '.join(reasons)


@dataclass(frozen=True)
class PlanConsistency:
    """Plans made after t0, with no SPaT revision change until `horizon_s` later: the error
    of their position prediction horizon_s ahead against the executed position."""
    horizon_s: float
    n: int
    p95_m: float
    max_m: float
    worst_stamp: float      # planning time of the worst prediction (nan if none)

    def as_dict(self) -> dict:
        return asdict(self)


def cut_by_distance(traj: Trajectory, s_from: float, s_to: float) -> tuple[Trajectory, bool] | None:
    """The part of `traj` between s_from and s_to; (part, reached_s_to) or None if empty.

    Samples repeating the time before them to SAME_TIME_S (a window's end point, rounding)
    are dropped for the
    crossings: two samples on a line at one instant are not a stop on it."""
    t, s = traj.t, traj.s
    if len(t) > 1 and np.any(np.diff(t) <= SAME_TIME_S):
        keep = np.r_[True, np.diff(t) > SAME_TIME_S]
        t, s = t[keep], s[keep]
    t_a = crossing_time(t, s, s_from)
    if t_a is None:
        return None
    t_b = crossing_time(t, s, s_to)
    complete = t_b is not None
    if t_b is None:
        t_b = traj.end_time
    if t_b <= t_a:
        return None
    return traj.window(t_a, t_b), complete


def count_stops(v: np.ndarray, stop_speed: float, go_speed: float,
                smooth_samples: int = 1) -> int:
    """Stops in a speed series: below stop_speed after moving, moving again above go_speed,
    on the speed averaged over `smooth_samples` (a centred moving average)."""
    v = np.asarray(v, dtype=float)
    if smooth_samples > 1 and len(v) > smooth_samples:
        kernel = np.ones(smooth_samples) / smooth_samples
        pad = smooth_samples // 2
        v = np.convolve(np.pad(v, (pad, smooth_samples - 1 - pad), mode='edge'), kernel,
                        mode='valid')
    stops = 0
    moving = bool(len(v)) and v[0] > stop_speed
    for speed in v:
        if moving and speed < stop_speed:
            stops += 1
            moving = False
        elif not moving and speed > go_speed:
            moving = True
    return stops


def trajectory_metrics(traj: Trajectory, cfg: EvalConfig) -> TrajectoryMetrics:
    """Metrics of one trajectory over the distance window [s_start, s_end]."""
    cut = cut_by_distance(traj, cfg.s_start, cfg.s_end)
    if cut is None:
        raise EvaluationError(f'trajectory {traj.planner or ""} never enters the window '
                              f'[{cfg.s_start}, {cfg.s_end}] m (s from {traj.s[0]:.2f} to '
                              f'{traj.s[-1]:.2f} m)')
    part, complete = cut
    t_pass = part.end_time - float(part.t[0])
    energy = cfg.fuel.energy(part.t, part.v, part.a)
    return TrajectoryMetrics(float(part.t[0]), part.end_time, t_pass, energy,
                             cfg.weights.utility(t_pass, energy),
                             count_stops(part.v, cfg.stop_speed, cfg.go_speed,
                                         _samples_in(part.t, cfg.stop_window_s)), complete)


def _samples_in(t: np.ndarray, window_s: float) -> int:
    """How many samples of the series span window_s (its median step)."""
    if len(t) < 2 or window_s <= 0:
        return 1
    step = float(np.median(np.diff(t)))
    return max(1, round(window_s / step)) if step > 0 else 1


def stitched_plan(plans: list[Trajectory], cfg: EvalConfig) -> StitchedMetrics:
    """Σ over plans of U(J*_t over (t, t_next]), each segment cut to the distance window."""
    plans = sorted(plans, key=lambda p: p.stamp)
    segments: list[PlanSegment] = []
    complete = False
    deltas = np.diff([p.stamp for p in plans]) if len(plans) > 1 else np.array([])
    for i, plan in enumerate(plans):
        t_from = max(plan.stamp, float(plan.t[0]))
        t_to = plans[i + 1].stamp if i + 1 < len(plans) else plan.end_time
        t_to = min(t_to, plan.end_time)
        if t_to <= t_from:
            continue
        first = plan.window(t_from, t_to)
        if len(first) < 2:
            continue
        cut = cut_by_distance(first, cfg.s_start, cfg.s_end)
        if cut is None:
            continue
        part, reached_end = cut
        duration = part.end_time - float(part.t[0])
        if duration <= 0:
            continue
        energy = cfg.fuel.energy(part.t, part.v, part.a)
        segments.append(PlanSegment(plan.stamp, float(part.t[0]), part.end_time, duration,
                                    energy, cfg.weights.utility(duration, energy)))
        if reached_end:
            complete = True
            break  # later plans start past the end point
    duration = sum(seg.duration for seg in segments)
    energy = sum(seg.energy for seg in segments)
    return StitchedMetrics(tuple(segments), duration, energy,
                           sum(seg.utility for seg in segments), complete,
                           float(np.median(deltas)) if len(deltas) else math.nan)


def tracking_errors(executed: Trajectory, plans: list[Trajectory], t_from: float,
                    t_to: float) -> Tracking:
    """e = executed − plan in force, at every executed sample in [t_from, t_to]."""
    plans = sorted(plans, key=lambda p: p.stamp)
    stamps = np.array([p.stamp for p in plans])
    ts, es, ev = [], [], []
    inside = (executed.t >= t_from) & (executed.t <= t_to)
    for tau, s, v in zip(executed.t[inside], executed.s[inside], executed.v[inside],
                         strict=True):
        k = int(np.searchsorted(stamps, tau, side='right')) - 1
        if k < 0:
            continue
        plan = plans[k]
        if tau > plan.end_time:
            continue
        ref = plan.sample(tau)
        ts.append(tau)
        es.append(s - ref.s)
        ev.append(v - ref.v)
    e_s = np.asarray(es)
    e_v = np.asarray(ev)
    if len(e_s) == 0:
        return Tracking(np.asarray(ts), e_s, e_v, math.nan, math.nan, math.nan)
    return Tracking(np.asarray(ts), e_s, e_v, float(np.sqrt(np.mean(e_s ** 2))),
                    float(np.sqrt(np.mean(e_v ** 2))), float(np.max(np.abs(e_s))))


def conditioning(u_benchmark: float, u_stitched: float) -> str:
    """The single-run rule of METHOD.md: '' when well conditioned, else the reason."""
    denominator = abs(u_stitched - u_benchmark)
    share = denominator / abs(u_benchmark) if u_benchmark else math.inf
    if share >= CONDITION_SHARE:
        return ''
    return (f'denominator |Σ U(J*) − U(J^B)| = {denominator:.3g} is {100 * share:.2g} % of '
            f'|U(J^B)|, below {100 * CONDITION_SHARE:g} %: a 0.1 % jitter of U moves the '
            f'indicator by {0.001 / share if share else math.inf:.2g}')


def fallback_plans(planner_status: dict) -> str:
    """The rule of METHOD.md "Whose plans": '' when at most FALLBACK_SHARE of the planner's
    cycles published a fallback plan, else how many did and why (summarize_planner_status's
    counts)."""
    cycles, fallbacks = planner_status.get('messages', 0), planner_status.get('fallbacks', 0)
    if not cycles or fallbacks <= FALLBACK_SHARE * cycles:
        return ''
    causes = ', '.join(f'{cause} {n}' for cause, n in
                       planner_status.get('fallback_causes', {}).items())
    # whose plans they were (eco_planner_pkg.status FALLBACK_BY_*: the bench's own, or
    # flagged by the plugin itself); both count, the split says which to look at
    whose = ', '.join(f'{by} {n}' for by, n in planner_status.get('fallbacks_by', {}).items())
    if whose:
        causes += f'; made by: {whose}'
    planner = ', '.join(planner_status.get('plugins', [])) or 'the planner'
    return (f'{fallbacks} of {cycles} planner cycles ({100 * fallbacks / cycles:.0f} %) '
            f'were fallback plans ({causes}), not {planner}\'s: above '
            f'{100 * FALLBACK_SHARE:g} % the indicator measures them as much as {planner}')


def indicator(name: str, u_executed: float, u_benchmark: float, u_stitched: float) -> Indicator:
    """(U(J) − U(J^B)) / (Σ U(J*) − U(J^B)): the share of the planned gain that survived.
    Undefined unless the plans promise a gain: with Σ U(J*) ≤ U(J^B) both terms can be
    negative, and a ratio above 1 would read a run worse than the benchmark as a success."""
    denominator = u_stitched - u_benchmark
    if not math.isfinite(denominator) or denominator < PROMISE_MIN:
        return Indicator(name, None, f'{UNDEFINED_NO_PROMISE} (Σ U(J*) − U(J^B) = '
                                     f'{denominator:.3g} ≤ 0), so a share of it is not '
                                     'defined', cause=UNDEFINED_NO_PROMISE)
    return Indicator(name, (u_executed - u_benchmark) / denominator,
                     ill_conditioned=conditioning(u_benchmark, u_stitched))


def plan_consistency(executed: Trajectory, plans: list[Trajectory], t0: float,
                     revision_at, horizon_s: float = CONSISTENCY_HORIZON_S) -> PlanConsistency:
    """|s*_t(t + h) − s(t + h)| for every plan made at t ≥ t0 whose horizon and the executed
    record reach t + h and under which the SPaT revision in force did not change until
    t + h (`revision_at(time)` gives it); p95 and max over those plans."""
    errors, stamps = [], []
    t_last = float(executed.t[-1])
    for plan in plans:
        ahead = plan.stamp + horizon_s
        if plan.stamp < t0 or ahead > t_last or ahead > plan.end_time:
            continue
        if revision_at(plan.stamp) != revision_at(ahead):
            continue
        errors.append(abs(float(plan.sample(ahead).s) - float(executed.sample(ahead).s)))
        stamps.append(plan.stamp)
    if not errors:
        return PlanConsistency(horizon_s, 0, math.nan, math.nan, math.nan)
    err = np.asarray(errors)
    return PlanConsistency(horizon_s, len(err), float(np.percentile(err, 95)),
                           float(err.max()), float(stamps[int(err.argmax())]))
