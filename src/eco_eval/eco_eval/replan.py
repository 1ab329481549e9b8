"""Open-loop re-planning of a recorded drive: parameters for the new planner, and the
per-cycle comparison of its plans with the recorded ones (pure; eco-replan runs it).

Each new plan is matched to the recorded plan of its cycle: the one nearest to its stamp
less the timers' phase offset (`phase_offset`: the two timers keep their own phases),
within half a planning period of it. Compared per cycle:
- arrival: when the plan reaches the stop line (linear interpolation of its samples) and
  the speed there; none for a plan that starts at or past the line, or never reaches it;
- planned U: U over the evaluation window (METHOD.md weights, fuel model, window from the
  card), from where the plan starts; none when the plan does not reach the window's end;
- solve time: the planner's own solve_ms of that cycle (/planning/status);
- fallback: whether the plugin fell back in that cycle (/planning/status). A cycle where
  either side fell back compares another planner's plan (the fallback's) with this one's,
  so it is left out of the arrival comparison and counted on its own: a live solve that
  missed its wall-clock deadline (or failed) in the recording says nothing about whether
  the replayed inputs reproduce the planner;
- the signal at the new plan's arrival by the recorded SPaT: the last document received
  before that moment (the last one of the run when it is later), likely timing. Anything
  but green counts as crossing on red, like the bench's violation check.

--redecode (`redecode`): the SPaT the planner gets is decoded again from the datagrams the
bag holds on /v2x/raw, by the bridge's own receiver core (v2x_bridge.receiver) configured
from the recorded v2x_bridge parameters, each datagram at its recorded receive time; the
re-decoded documents are compared with the recorded /spat (JSON equality) and the
rejections counted by reason. The receiver is deterministic given the same datagrams and
receive times, so they differ only where the bag lacks datagrams the bridge had (those it
got before the recorder's subscription to /v2x/raw matched: `Redecoding.not_in_bag`).
"""
from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

import numpy as np
import yaml
from eco_common.formatting import format_value
from eco_common.spat_codec import SpatDocument
from eco_common.spat_codec import encode as encode_spat
from eco_common.trajectory import Trajectory

from eco_eval import metrics as M

ARRIVAL_TOLERANCE_S = 0.1   # arrival times closer than this reproduce the recorded plan
MATCH_SHARE = 0.95          # ... for at least this share of the compared cycles


class ReplanError(ValueError):
    """The recorded run or the requested parameters do not allow a re-plan."""


class BridgeParameterError(ReplanError):
    """--redecode: the recorded v2x_bridge parameters do not configure a receiver here."""


# ---- the new planner's parameters ---------------------------------------------------------

def flatten(tree: dict, prefix: str = '') -> dict:
    out = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def unflatten(flat: dict) -> dict:
    tree: dict = {}
    for name, value in sorted(flat.items()):
        node = tree
        *parents, leaf = name.split('.')
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ReplanError(f'parameter {name}: {part} is both a value and a group')
        node[leaf] = value
    return tree


def recorded_planner_parameters(metadata: dict[str, dict[str, str]]) -> dict | None:
    """The planner's parameters stored with the run (metadata 'eco_parameters'), flat."""
    text = metadata.get('eco_parameters', {}).get('yaml')
    if not text:
        return None
    try:
        nodes = yaml.safe_load(text) or {}
    except yaml.YAMLError:
        return None
    for values in nodes.values() if isinstance(nodes, dict) else []:
        values = values.get('ros__parameters', values) if isinstance(values, dict) else None
        if isinstance(values, dict) and 'planner' in values and 'replan_period' in values:
            return flatten(values)
    return None


def parse_set(items: list[str]) -> dict:
    """--set name=value (value in YAML: 0.2, true, [1, 2], text) as a dict."""
    out = {}
    for item in items:
        name, sep, text = item.partition('=')
        name = name.strip()
        if not sep or not name:
            raise ReplanError(f'--set {item!r}: expected NAME=VALUE')
        try:
            out[name] = yaml.safe_load(text) if text.strip() else ''
        except yaml.YAMLError:
            out[name] = text
    return out


def typed_like(overrides: dict, reference: dict) -> dict:
    """An integer given for a float parameter (--set deadline_ms=500) becomes a float,
    since ROS parameters do not convert between the two."""
    out = dict(overrides)
    for name, value in overrides.items():
        ref = reference.get(name)
        if isinstance(ref, float) and isinstance(value, int) and not isinstance(value, bool):
            out[name] = float(value)
    return out


def planner_parameters(recorded: dict | None, planner: str, overrides: dict,
                       stop_line: float | None) -> dict:
    """The flat parameter set of the re-planning planner: recorded, then --set, sim time."""
    params = dict(recorded or {})
    if recorded is None and stop_line is not None:
        params['stop_line'] = stop_line  # no stored parameters: the SPaT's stop line
    params.update(overrides)
    params['planner'] = planner
    params['use_sim_time'] = True
    return params


def params_file_text(params: dict) -> str:
    """A ROS 2 parameters file for any node name ('/**')."""
    return yaml.safe_dump({'/**': {'ros__parameters': unflatten(params)}}, sort_keys=True)


# ---- the comparison -------------------------------------------------------------------

@dataclass(frozen=True)
class PlanFacts:
    stamp: float
    arrival: float | None
    v_arrival: float | None
    utility: float | None
    solve_ms: float | None
    signal_at_arrival: str | None   # by the recorded SPaT; None: no arrival / no SPaT
    fallback: bool = False          # the plugin fell back in this cycle


def crosses_on_red(signal_at_arrival: str | None) -> bool:
    """A plan whose arrival meets anything but green (the bench's violation check); no
    arrival, or no SPaT to judge it by, is not a crossing."""
    return signal_at_arrival is not None and signal_at_arrival != 'green'


def made_from(t0: float | None, stamp: float) -> bool:
    """Made from the recording's t0 on (every plan counts when there is no t0)."""
    return t0 is None or stamp >= t0


@dataclass(frozen=True)
class CycleRow:
    new: PlanFacts
    recorded: PlanFacts | None

    def _diff(self, key: str) -> float | None:
        if self.recorded is None:
            return None
        a, b = getattr(self.new, key), getattr(self.recorded, key)
        return None if a is None or b is None else a - b

    @property
    def d_arrival(self) -> float | None:
        return self._diff('arrival')

    @property
    def fallback(self) -> bool:
        """Either side's plan is its plugin's fallback."""
        return self.new.fallback or (self.recorded is not None and self.recorded.fallback)

    @property
    def d_v_arrival(self) -> float | None:
        return self._diff('v_arrival')

    @property
    def d_utility(self) -> float | None:
        return self._diff('utility')

    @property
    def on_red(self) -> bool:
        return crosses_on_red(self.new.signal_at_arrival)


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


@dataclass
class Comparison:
    rows: list[CycleRow]
    recorded_plans: int
    tolerance_s: float
    t_ref: float                       # times in the table are relative to this (s)
    solve_new: list[float] = field(default_factory=list)
    solve_recorded: list[float] = field(default_factory=list)
    recorded_on_red: int = 0
    notes: list[str] = field(default_factory=list)
    fallbacks_new: int = 0
    fallbacks_recorded: int = 0
    # the recording's t0 (where the executed run enters the evaluation window). A plan made
    # before it was made under provisional SPaT, which the test-start revision replaced, so
    # it is not judged against the signal in force later (the rule of time_space.png)
    t0: float | None = None
    recorded_on_red_before_t0: int = 0

    @property
    def matched(self) -> list[CycleRow]:
        return [r for r in self.rows if r.recorded is not None]

    @property
    def arrival_compared(self) -> list[float]:
        """Arrival differences of the matched cycles in which neither side fell back."""
        return [r.d_arrival for r in self.rows if r.d_arrival is not None and not r.fallback]

    @property
    def arrival_skipped_fallback(self) -> int:
        """Matched cycles with both arrivals, left out because a side fell back."""
        return sum(1 for r in self.rows if r.d_arrival is not None and r.fallback)

    @property
    def within_share(self) -> float | None:
        d = self.arrival_compared
        return sum(abs(x) <= self.tolerance_s for x in d) / len(d) if d else None

    @property
    def on_red(self) -> list[CycleRow]:
        """New plans from t0 on that cross on red by the recorded SPaT."""
        return [r for r in self.rows if r.on_red and made_from(self.t0, r.new.stamp)]

    @property
    def on_red_before_t0(self) -> list[CycleRow]:
        return [r for r in self.rows if r.on_red and not made_from(self.t0, r.new.stamp)]

    def summary(self) -> dict:
        d_arr = [abs(x) for x in self.arrival_compared]
        d_v = [abs(r.d_v_arrival) for r in self.rows if r.d_v_arrival is not None]
        d_u = [r.d_utility for r in self.rows if r.d_utility is not None]
        first_red = self.on_red[0] if self.on_red else None
        offsets = [r.new.stamp - r.recorded.stamp for r in self.matched]
        return {
            'new_plans': len(self.rows),
            'recorded_plans': self.recorded_plans,
            'matched_cycles': len(self.matched),
            # the two timers' phases differ; plans sample on their own stamp + k·dt grid
            'stamp_offset_p50_s': _percentile(offsets, 50),
            'arrival_compared': len(d_arr),
            'arrival_skipped_fallback': self.arrival_skipped_fallback,
            'arrival_tolerance_s': self.tolerance_s,
            'arrival_within_tolerance_share': self.within_share,
            'arrival_abs_diff_p50_s': _percentile(d_arr, 50),
            'arrival_abs_diff_p95_s': _percentile(d_arr, 95),
            'arrival_abs_diff_max_s': max(d_arr) if d_arr else None,
            'v_arrival_abs_diff_p50': _percentile(d_v, 50),
            'v_arrival_abs_diff_max': max(d_v) if d_v else None,
            'utility_diff_mean': float(np.mean(d_u)) if d_u else None,
            'solve_ms_new_p50': _percentile(self.solve_new, 50),
            'solve_ms_new_p99': _percentile(self.solve_new, 99),
            'solve_ms_recorded_p50': _percentile(self.solve_recorded, 50),
            'solve_ms_recorded_p99': _percentile(self.solve_recorded, 99),
            'fallbacks_new': self.fallbacks_new,
            'fallbacks_recorded': self.fallbacks_recorded,
            'new_plans_on_red': len(self.on_red),
            'first_on_red_at_s': None if first_red is None else first_red.new.stamp - self.t_ref,
            'recorded_plans_on_red': self.recorded_on_red,
            't0_s': None if self.t0 is None else self.t0 - self.t_ref,
            'new_plans_on_red_before_t0': len(self.on_red_before_t0),
            'recorded_plans_on_red_before_t0': self.recorded_on_red_before_t0,
        }

    def as_dict(self) -> dict:
        return {'summary': self.summary(), 'notes': self.notes, 't_ref': self.t_ref,
                'cycles': [{'new': asdict(r.new),
                            'recorded': asdict(r.recorded) if r.recorded else None,
                            'd_arrival': r.d_arrival, 'd_v_arrival': r.d_v_arrival,
                            'd_utility': r.d_utility, 'on_red': r.on_red} for r in self.rows]}

    # -- text ---------------------------------------------------------------------------
    COLUMNS = ('t (s)', 'arrival new (s)', 'arrival rec (s)', 'Δ arrival (s)', 'v arr new',
               'v arr rec', 'Δ v (m/s)', 'U new', 'U rec', 'Δ U', 'solve new (ms)',
               'solve rec (ms)', 'signal at arrival')

    def _cells(self, r: CycleRow) -> list:
        def rel(x):
            return None if x is None else x - self.t_ref
        rec = r.recorded
        return [rel(r.new.stamp), rel(r.new.arrival), rel(rec.arrival) if rec else None,
                r.d_arrival, r.new.v_arrival, rec.v_arrival if rec else None, r.d_v_arrival,
                r.new.utility, rec.utility if rec else None, r.d_utility, r.new.solve_ms,
                rec.solve_ms if rec else None,
                (r.new.signal_at_arrival or None) and
                (r.new.signal_at_arrival.upper() if r.on_red else r.new.signal_at_arrival)]

    def summary_lines(self) -> list[str]:
        s = self.summary()
        f = format_value
        share = s['arrival_within_tolerance_share']
        lines = [
            f"cycles: {s['new_plans']} new plans, {s['recorded_plans']} recorded, "
            f"{s['matched_cycles']} matched (new stamps {f(s['stamp_offset_p50_s'], 3)} s "
            f"from the recorded ones, median), {s['arrival_compared']} with an arrival in both"
            + (f" ({s['arrival_skipped_fallback']} more left out: a side fell back)"
               if s['arrival_skipped_fallback'] else ''),
            f"arrival: {f(None if share is None else 100 * share, 1)} % within "
            f"{self.tolerance_s:g} s; |Δ| p50 {f(s['arrival_abs_diff_p50_s'], 3)} s, "
            f"p95 {f(s['arrival_abs_diff_p95_s'], 3)} s, max {f(s['arrival_abs_diff_max_s'], 3)} s",
            f"arrival speed: |Δ| p50 {f(s['v_arrival_abs_diff_p50'], 3)} m/s, max "
            f"{f(s['v_arrival_abs_diff_max'], 3)} m/s; planned U: mean Δ "
            f"{f(s['utility_diff_mean'], 4)}",
            f"solve time: new p50 {f(s['solve_ms_new_p50'], 2)} ms, p99 "
            f"{f(s['solve_ms_new_p99'], 2)} ms (n={len(self.solve_new)}); recorded p50 "
            f"{f(s['solve_ms_recorded_p50'], 2)} ms, p99 {f(s['solve_ms_recorded_p99'], 2)} ms "
            f"(n={len(self.solve_recorded)}); fallbacks: {s['fallbacks_new']} new, "
            f"{s['fallbacks_recorded']} recorded",
            (f"crossing on red by the recorded SPaT: {s['new_plans_on_red']} new plans, first "
             f"at t = {f(s['first_on_red_at_s'], 2)} s" if s['new_plans_on_red'] else
             'crossing on red by the recorded SPaT: no new plan')
            + f" ({s['recorded_plans_on_red']} recorded)"
            + ('' if self.t0 is None else f"; plans from t0 = {f(s['t0_s'], 2)} s on, "
               f"{s['new_plans_on_red_before_t0']} new and "
               f"{s['recorded_plans_on_red_before_t0']} recorded made before t0 under "
               'provisional SPaT are not counted'),
        ]
        return lines + [f'note: {n}' for n in self.notes]

    def markdown(self, title: str) -> str:
        out = [f'# {title}', '', *[f'- {line}' for line in self.summary_lines()], '',
               f'Times are seconds after t = {self.t_ref:.3f} s (the first recorded input).',
               '', '| ' + ' | '.join(self.COLUMNS) + ' |',
               '|' + '---|' * len(self.COLUMNS)]
        for r in self.rows:
            out.append('| ' + ' | '.join(format_value(c) for c in self._cells(r)) + ' |')
        return '\n'.join(out) + '\n'

    def csv(self) -> str:
        import csv
        import io
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(self.COLUMNS)
        for r in self.rows:
            w.writerow(['' if c is None else c for c in self._cells(r)])
        return buf.getvalue()


def signal_at(spat: list[tuple[float, SpatDocument]], t: float,
              group_id: int | None = None) -> str | None:
    """The signal state at t by the last document received before t (or the last one)."""
    doc = None
    for when, candidate in spat:
        if when > t and doc is not None:
            break
        doc = candidate
    if doc is None:
        return None
    try:
        return doc.group(group_id).state_at(t) or 'dark'
    except (KeyError, IndexError):
        return None


def plan_facts(plan: Trajectory, stop_line: float, cfg: M.EvalConfig,
               spat: list[tuple[float, SpatDocument]], solve_ms: float | None,
               group_id: int | None = None, fallback: bool = False) -> PlanFacts:
    arrival = v_arrival = None
    if len(plan) and plan.s[0] < stop_line:
        arrival = M.crossing_time(plan.t, plan.s, stop_line)
        if arrival is not None:
            v_arrival = float(np.interp(arrival, plan.t, plan.v))
    utility = None
    try:
        metrics = M.trajectory_metrics(plan, cfg)
        utility = metrics.utility if metrics.complete else None
    except M.EvaluationError:
        pass
    state = signal_at(spat, arrival, group_id) if arrival is not None else None
    return PlanFacts(plan.stamp, arrival, v_arrival, utility, solve_ms, state, fallback)


def fallback_stamps(status: list[tuple[float, dict[str, str]]]) -> set[float]:
    """Status stamps (to the ms, as solve_times) of the cycles whose plugin fell back."""
    return {round(stamp, 3) for stamp, values in status if values.get('fallback') == 'true'}


def fallbacks(status: list[tuple[float, dict[str, str]]],
              window: tuple[float, float] | None = None) -> int:
    """Cycles whose plugin fell back (e.g. its solver missed its wall-clock deadline)."""
    return sum(1 for stamp in fallback_stamps(status)
               if window is None or window[0] <= stamp <= window[1])


def solve_times(status: list[tuple[float, dict[str, str]]]) -> dict[float, float]:
    """solve_ms by status stamp, for the cycles that produced a plan."""
    out = {}
    for stamp, values in status:
        if values.get('status', '').startswith('error:'):
            continue
        try:
            value = float(values.get('solve_ms', ''))
        except ValueError:
            continue
        if math.isfinite(value):
            out[round(stamp, 3)] = value
    return out


def phase_offset(new_stamps: list[float], rec_stamps: np.ndarray, period: float) -> float:
    """How far the new planner's timer runs behind the recorded one: the median gap from
    each new plan to the recorded plan before it, folded into one period. The two timers
    keep their phases, so this is one number per replay; near half a period, matching each
    plan to its nearest recorded one would flip between neighbours with the timers' jitter
    (a replay at rate 4 matched 165 of 194 cycles with an offset of 0.048 s)."""
    gaps = []
    for t in new_stamps:
        i = int(np.searchsorted(rec_stamps, t, side='right')) - 1
        if i >= 0 and t - rec_stamps[i] < 2 * period:
            gaps.append((t - rec_stamps[i]) % period)
    if not gaps:
        return 0.0
    # a circular median: the gaps wrap at the period, so rotate them so the largest empty
    # stretch of the circle is where they are cut
    gaps = np.sort(np.asarray(gaps))
    spans = np.diff(np.concatenate([gaps, [gaps[0] + period]]))
    cut = gaps[(int(np.argmax(spans)) + 1) % len(gaps)]
    offset = float(np.median((gaps - cut) % period) + cut) % period
    return offset - period if offset > 0.5 * period else offset


def _nearest(stamps: np.ndarray, t: float) -> int | None:
    if len(stamps) == 0:
        return None
    i = int(np.searchsorted(stamps, t))
    best = [j for j in (i - 1, i) if 0 <= j < len(stamps)]
    return min(best, key=lambda j: abs(stamps[j] - t))


def compare(new_plans: list[Trajectory], new_status: list, recorded_plans: list[Trajectory],
            recorded_status: list, spat: list[tuple[float, SpatDocument]], stop_line: float,
            cfg: M.EvalConfig, period: float, t_ref: float,
            tolerance_s: float = ARRIVAL_TOLERANCE_S, group_id: int | None = None,
            window: tuple[float, float] | None = None, t0: float | None = None) -> Comparison:
    """Per new plan cycle, the recorded plan of the same cycle and how they differ.

    `window` (first, last replayed time) keeps to the cycles the replay covered, so plans
    made before the inputs arrived or after they stopped are not compared. `t0` (the
    recording's evaluation start): plans made before it are not counted as crossing on red.
    """
    new_solve, rec_solve = solve_times(new_status), solve_times(recorded_status)
    new_fell_back, rec_fell_back = fallback_stamps(new_status), fallback_stamps(recorded_status)
    if window is not None:
        new_plans = [p for p in new_plans if window[0] <= p.stamp <= window[1]]
    recorded_plans = sorted(recorded_plans, key=lambda p: p.stamp)
    rec_stamps = np.array([p.stamp for p in recorded_plans])
    rec_facts: dict[int, PlanFacts] = {}
    rows = []
    offset = phase_offset([p.stamp for p in new_plans], rec_stamps, period)
    for plan in sorted(new_plans, key=lambda p: p.stamp):
        key = round(plan.stamp, 3)
        facts = plan_facts(plan, stop_line, cfg, spat, new_solve.get(key), group_id,
                           key in new_fell_back)
        j = _nearest(rec_stamps, plan.stamp - offset)
        matched = None
        if j is not None and abs(rec_stamps[j] + offset - plan.stamp) <= 0.5 * period + 1e-6:
            if j not in rec_facts:
                rec_key = round(recorded_plans[j].stamp, 3)
                rec_facts[j] = plan_facts(recorded_plans[j], stop_line, cfg, spat,
                                          rec_solve.get(rec_key), group_id,
                                          rec_key in rec_fell_back)
            matched = rec_facts[j]
        rows.append(CycleRow(facts, matched))
    recorded_on_red = recorded_on_red_before_t0 = 0
    for plan in recorded_plans:
        if window is not None and not window[0] <= plan.stamp <= window[1]:
            continue
        arrival = plan_facts(plan, stop_line, cfg, spat, None, group_id).signal_at_arrival
        if crosses_on_red(arrival):
            if made_from(t0, plan.stamp):
                recorded_on_red += 1
            else:
                recorded_on_red_before_t0 += 1
    notes = []
    if not recorded_plans:
        notes.append('the recording has no plans: nothing to compare the new plans with')
    solve_window = [v for k, v in rec_solve.items()
                    if window is None or window[0] <= k <= window[1]]
    return Comparison(rows, len(recorded_plans), tolerance_s, t_ref,
                      sorted(new_solve.values()), sorted(solve_window), recorded_on_red, notes,
                      fallbacks(new_status, window), fallbacks(recorded_status, window), t0,
                      recorded_on_red_before_t0)


# ---- --redecode: the SPaT decoded again from the recorded datagrams ----------------------

V2X_BRIDGE_NODE = 'v2x_bridge'


def recorded_bridge_parameters(metadata: dict[str, dict[str, str]]) -> dict | None:
    """v2x_bridge_node's parameters stored with the run (metadata 'eco_parameters'): the
    node named v2x_bridge, else a node that has every receiver parameter (a bridge run
    under another name); None if none."""
    from v2x_bridge.receiver import RECEIVER_PARAMETERS
    text = metadata.get('eco_parameters', {}).get('yaml')
    try:
        nodes = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return None
    found = []
    for name, values in nodes.items() if isinstance(nodes, dict) else []:
        values = values.get('ros__parameters', values) if isinstance(values, dict) else None
        if isinstance(values, dict) and set(RECEIVER_PARAMETERS) <= set(values):
            found.append((str(name).strip('/').rsplit('/', 1)[-1] != V2X_BRIDGE_NODE,
                          str(name), values))
    return dict(min(found)[2]) if found else None


def _canonical(text: str) -> str:
    """A document's JSON in one spelling, for JSON equality (not text equality)."""
    try:
        return json.dumps(json.loads(text), sort_keys=True)
    except ValueError:
        return text


@dataclass
class Redecoding:
    """What decoding the recorded datagrams again gave, against the recorded /spat."""
    documents: list[tuple[int, str]]      # (receive time ns, eco_spat/1 JSON), in order
    datagrams: int
    rejected: dict[str, int]              # reason -> datagrams
    recorded: int                         # recorded /spat documents
    equal: int                            # re-decoded ones JSON-equal to a recorded one
    # the bridge counted more datagrams (its last /v2x/status) than the bag holds up to
    # that status: these it got before the recorder's subscription matched (None: no status)
    not_in_bag: int | None = None
    bridge_rejected: dict[str, int] | None = None   # ... and what it had rejected by then
    # the first re-decoded documents the bag's /spat lacks while all the others equal it in
    # order: published before the recorder matched /spat, which is latched, so a late
    # subscriber gets only the last of them (found 2026-12-25: 17 of 153 on a loaded host)
    before_spat_recorded: int = 0

    @property
    def only_redecoded(self) -> int:
        return len(self.documents) - self.equal

    @property
    def only_recorded(self) -> int:
        return self.recorded - self.equal

    def summary(self) -> dict:
        return {'datagrams': self.datagrams, 'documents': len(self.documents),
                'recorded_documents': self.recorded, 'equal_to_recorded': self.equal,
                'only_redecoded': self.only_redecoded,
                'only_recorded': self.only_recorded, 'rejected': dict(self.rejected),
                'datagrams_not_in_bag': self.not_in_bag,
                'bridge_rejected': self.bridge_rejected,
                'before_spat_recorded': self.before_spat_recorded}

    def summary_lines(self) -> list[str]:
        def counts(by_reason: dict[str, int]) -> str:
            return ', '.join(f'{n} {reason}' for reason, n in by_reason.items()) or 'none'
        lines = [f'SPaT re-decoded from {self.datagrams} recorded /v2x/raw datagrams: '
                 f'{len(self.documents)} documents, {self.equal} equal to the recorded ones '
                 f'({self.recorded} recorded; {self.only_redecoded} only re-decoded, '
                 f'{self.only_recorded} only recorded); rejected: {counts(self.rejected)}'
                 + ('' if self.bridge_rejected is None else
                    f' (the bridge by its last /v2x/status: {counts(self.bridge_rejected)})')]
        if self.before_spat_recorded:
            lines.append(f'the first {self.before_spat_recorded} re-decoded document(s) are '
                         'not in the bag\'s /spat, every later one is: the bridge published '
                         'them before the recorder had matched /spat (latched: it then got '
                         'only the last of them)')
        if self.not_in_bag:
            lines.append(f'the bridge had {self.not_in_bag} datagram(s) the bag lacks (sent '
                         'on /v2x/raw before the recorder had matched it): decoded without '
                         "them, the receiver may start from another state than the bridge's")
        return lines


def redecode(raw: list, recorded_spat: list[str], values: Mapping,
             status: list[tuple[int, dict]] = ()) -> Redecoding:
    """Decode the recorded /v2x/raw messages (eco_bag RawMessages, in recorded order) again
    with v2x_bridge's receiver configured from the recorded bridge parameters `values`,
    each at its recorded receive time, and compare the documents with the recorded /spat
    (`recorded_spat`: their JSON texts). `status`: the recorded /v2x/status (log time ns,
    values), to count the datagrams the bridge had that the bag does not.
    BridgeParameterError when the parameters do not configure the receiver, ReplanError
    when a datagram does not read."""
    from eco_bag.bag_reader import RunLoadError, decode
    from eco_common.v2x_raw import RawLabelError, parse_label
    from v2x_bridge.formats import decoder_for
    from v2x_bridge.receiver import V2xReceiver, receiver_config
    try:
        receiver = V2xReceiver(receiver_config(values), decoder_for(values))
    except (KeyError, TypeError, ValueError) as err:
        raise BridgeParameterError(f'the recorded v2x_bridge parameters do not configure the '
                          f'receiver: {type(err).__name__}: {err}') from None
    documents: list[tuple[int, str]] = []
    receive_ns: list[int] = []
    for m in raw:
        try:
            msg = decode(m)
            if not msg.layout.dim:
                raise RawLabelError('no layout dimension, so no label')
            datagram = parse_label(msg.layout.dim[0].label, bytes(msg.data))
        except (RunLoadError, RawLabelError, AttributeError) as err:
            raise ReplanError(f'{m.topic} at log time {m.log_time_ns} ns: {err}') from None
        receive_ns.append(datagram.receive_ns)
        got = receiver.on_datagram(datagram.data, datagram.sender, datagram.receive_t)
        if got.document is not None:
            documents.append((datagram.receive_ns, encode_spat(got.document)))
    recorded = [_canonical(t) for t in recorded_spat]
    redecoded = [_canonical(t) for _, t in documents]
    left = Counter(recorded)
    equal = 0
    for key in redecoded:
        if left[key] > 0:
            left[key] -= 1
            equal += 1
    early = len(redecoded) - len(recorded)
    before_spat_recorded = early if early > 0 and redecoded[early:] == recorded else 0
    not_in_bag = bridge_rejected = None
    if status:
        at, last = status[-1]
        counted = last.get('datagrams')
        if isinstance(counted, int):
            not_in_bag = max(0, counted - sum(1 for t in receive_ns if t <= at))
        if isinstance(last.get('rejected'), dict):
            bridge_rejected = dict(sorted(last['rejected'].items()))
    return Redecoding(documents, len(raw), dict(sorted(receiver.stats.rejected.items())),
                      len(recorded_spat), equal, not_in_bag, bridge_rejected,
                      before_spat_recorded)
