"""One planner cycle, ROS-free: latest SPaT and ego state -> signal view -> plan -> report.

eco_planner_node calls `PlannerCycle.step` from its timer and only converts messages; the
lockstep simulator calls the same object on its simulated clock. Input rules (the node's
documented behaviour):
- no ego state, or one received longer than ego_timeout ago: no plan, an ERROR report;
- no SPaT, an invalid latest document, or one whose stamp is older than spat_timeout: the
  plugin gets an unavailable/stale SignalView and plans a stop at the stop line (WARN);
- the latest valid document replaces the previous one, if the SPaT trust accepts it
  (eco_common.spat_trust: one consistent source). While the trust reports a fault (a
  second publisher, an inconsistent document) the plugin gets a stale SignalView and
  plans a stop at the stop line, with a WARN that names the fault.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from eco_common.lead import NO_LEAD, AssumedLead, LeadInput, LeadPrediction
from eco_common.lead_params import lead_input_from
from eco_common.params import ParameterError, resolve_values
from eco_common.spat_codec import SpatDocument
from eco_common.spat_trust import SpatTrust, Verdict
from eco_common.trajectory import EgoState, Trajectory

from eco_planner_pkg.composite import bounded_stop, compose
from eco_planner_pkg.contract import CROSSES_ON_STOP, PlanContract
from eco_planner_pkg.parameters import LIMIT_KEYS, NODE_PARAMS
from eco_planner_pkg.plugin_api import (
    META_CASE,
    META_FALLBACK,
    META_STATUS,
    META_T_ARRIVAL,
    META_V_ARRIVAL,
    PlannerLimits,
    PlannerPlugin,
    SignalView,
    takes_lead,
)
from eco_planner_pkg.registry import planner_class
from eco_planner_pkg.replan_start import ContinuityConfig, replan_start
from eco_planner_pkg.status import (
    CAUSE_CONTRACT,
    CAUSE_DEADLINE,
    CAUSE_EXCEPTION,
    FALLBACK_BROKE,
    FALLBACK_BY_BENCH,
    FALLBACK_BY_PLUGIN,
    PlannerReport,
)

OK, WARN, ERROR = 0, 1, 2


_DEFAULT = {s.name: s.default for s in NODE_PARAMS}


@dataclass(frozen=True)
class CycleSettings:
    """What the node decides around the plugin call (NODE_PARAMS, by name; their defaults)."""
    replan_period: float = _DEFAULT['replan_period']
    spat_timeout: float = _DEFAULT['spat_timeout']
    ego_timeout: float = _DEFAULT['ego_timeout']
    signal_group: int = _DEFAULT['signal_group']
    conservative: bool = _DEFAULT['conservative']
    stop_dwell: float = _DEFAULT['stop_dwell']
    green_start_margin: float = _DEFAULT['green_start_margin']
    continuity: ContinuityConfig = ContinuityConfig(
        _DEFAULT['continuity.enabled'], _DEFAULT['continuity.max_position_error'],
        _DEFAULT['continuity.max_speed_error'])
    spat_fault_hold: float = _DEFAULT['spat_fault_hold']
    spat_max_bytes: int = _DEFAULT['spat_max_bytes']  # the node decodes /spat with this limit
    plan_deadline_ms: float = _DEFAULT['plan_deadline_ms']
    min_horizon_s: float = _DEFAULT['contract.min_horizon_s']
    lead_timeout_s: float = _DEFAULT['lead_timeout_s']
    lead_lost_decel: float = _DEFAULT['lead_lost_decel']
    lead_clear_after_s: float = _DEFAULT['lead_clear_after_s']

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> CycleSettings:
        return cls(float(values['replan_period']), float(values['spat_timeout']),
                   float(values['ego_timeout']), int(values['signal_group']),
                   bool(values['conservative']), float(values['stop_dwell']),
                   float(values['green_start_margin']),
                   ContinuityConfig(bool(values['continuity.enabled']),
                                    float(values['continuity.max_position_error']),
                                    float(values['continuity.max_speed_error'])),
                   float(values['spat_fault_hold']), int(values['spat_max_bytes']),
                   float(values['plan_deadline_ms']), float(values['contract.min_horizon_s']),
                   float(values['lead_timeout_s']), float(values['lead_lost_decel']),
                   float(values['lead_clear_after_s']))

    def lead_input(self) -> LeadInput:
        # the settings hold the lead parameters under their parameter names: the one mapping
        return lead_input_from(vars(self))


@dataclass(frozen=True)
class PlanCall:
    """One cycle's plugin call: its time, start state and signal view."""
    now: float
    state: EgoState
    view: SignalView
    spat_problem: str
    spat_age_ms: float | None
    lead: AssumedLead = NO_LEAD   # the vehicle ahead as assumed now


@dataclass(frozen=True)
class CycleResult:
    plan: Trajectory | None
    report: PlannerReport
    exception: str = ''   # a plugin exception's text (the node logs it)


def configure_plugin(cls: type[PlannerPlugin], node_values: Mapping[str, Any],
                     plugin_values: Mapping[str, Any]) -> PlannerPlugin:
    """Instantiate and configure: the plugin's own values plus the PlannerLimits fields."""
    params = dict(plugin_values)
    params.update({k: node_values[k] for k in LIMIT_KEYS})
    plugin = cls()
    plugin.configure(params)
    return plugin


# The bench's own fallback planner: the stop-and-go benchmark obeys the light as it is and
# as it is announced, stopping at the line unless it may cross.
FALLBACK_PLANNER = 'stop_and_go'
HOLD_S = 10.0  # s the last resort's plan stands at the line after its stop


class PlannerCycle:
    def __init__(self, plugin: PlannerPlugin, plugin_name: str, settings: CycleSettings,
                 clock: Callable[[], float] = time.perf_counter,
                 fallback: PlannerPlugin | None = None):
        self.plugin = plugin
        self.plugin_name = plugin_name
        self.settings = settings
        self.contract = PlanContract(plugin.limits, settings.min_horizon_s)
        # the bench's fallback, configured with the plugin's limits
        self.fallback = fallback or make_fallback(plugin.limits)
        self._clock = clock
        self.doc: SpatDocument | None = None
        self.spat_invalid = False
        self.spat_rejected = 0
        self._odom: tuple[float, float, float, float] | None = None  # s, v, stamp, received
        self._accel = 0.0
        self.last_plan: Trajectory | None = None
        self.cycles = 0
        self.trust = SpatTrust(settings.spat_fault_hold)
        self.leads = settings.lead_input()

    # ---- inputs ---------------------------------------------------------------------------
    def on_spat(self, doc: SpatDocument, now: float | None = None,
                sequence: int | None = None) -> Verdict:
        """A decoded document (`now`: reception time, default its stamp; `sequence`: the
        writer's publication sequence number where known). Returns the trust's verdict."""
        self.trust.clear_after_s = self.settings.spat_fault_hold
        verdict = self.trust.on_document(doc, doc.stamp if now is None else now, sequence)
        if verdict.accepted:
            self.doc = doc
            self.spat_invalid = False
        else:
            self.spat_rejected += 1  # dropped: the last accepted document stays in force
        return verdict

    def on_spat_publishers(self, count: int, now: float) -> None:
        """How many publishers the /spat subscription has matched."""
        self.trust.on_publishers(count, now)

    def on_spat_rejected(self) -> None:
        self.spat_rejected += 1
        self.spat_invalid = True

    def on_odom(self, s: float, v: float, stamp: float, received: float) -> None:
        self._odom = (s, v, stamp, received)

    def on_accel(self, a: float) -> None:
        self._accel = a

    def on_lead(self, lead: LeadPrediction | None, now: float) -> str:
        """A decoded lead message (None: free road): '' accepted, else the reason."""
        return self.leads.on_lead(lead, now, None if self._odom is None else self._odom[0])

    # ---- the cycle ------------------------------------------------------------------------
    def signal_view(self, now: float) -> tuple[SignalView, float | None, str]:
        doc, cfg = self.doc, self.settings
        untrusted = bool(self.trust.fault(now))
        if doc is None:
            why = 'spat_untrusted' if untrusted else 'spat_invalid' if self.spat_invalid \
                else 'no_spat'
            return SignalView.unavailable(), None, why
        age = now - doc.stamp
        group_id = None if cfg.signal_group < 0 else cfg.signal_group
        if untrusted:  # a stale view: the plugin plans a stop at the line
            return SignalView(doc, group_id, cfg.conservative, True, cfg.stop_dwell,
                              cfg.green_start_margin), age, 'spat_untrusted'
        stale = self.spat_invalid or age > cfg.spat_timeout
        view = SignalView(doc, group_id, cfg.conservative, stale, cfg.stop_dwell,
                          cfg.green_start_margin)
        why = 'spat_invalid' if self.spat_invalid else 'spat_stale' if stale else ''
        if not stale and not view.valid:
            why = 'spat_group_missing'
        return view, age, why

    def step(self, now: float) -> CycleResult:
        """One whole cycle in the caller's thread (the lockstep): begin, call, finish."""
        call = self.begin(now)
        if isinstance(call, CycleResult):
            return call
        return self.finish(call, *self.call_plugin(call))

    def begin(self, now: float) -> PlanCall | CycleResult:
        """The inputs of this cycle's plugin call, or the result when there is none to make
        (no fresh ego state)."""
        self.cycles += 1
        view, spat_age, spat_problem = self.signal_view(now)
        spat_age_ms = spat_age * 1e3 if spat_age is not None else None
        odom = self._odom
        if odom is None or now - odom[3] > self.settings.ego_timeout:
            why = 'no ego state' if odom is None else f'ego state {now - odom[3]:.2f} s old'
            return CycleResult(None, PlannerReport(
                self.plugin_name, 0.0, 'error:stale_ego', False, None, None, '',
                view.revision, spat_age_ms, ERROR, f'no plan: {why}'))
        ego = EgoState(odom[0], odom[1], self._accel, odom[2])
        start = replan_start(ego, self.last_plan, now, self.settings.continuity)
        return PlanCall(now, start.state, view, spat_problem, spat_age_ms,
                        self.leads.assumed(now))

    def call_plugin(self, call: PlanCall) -> tuple[object, str, float]:
        """(what the plugin returned, its exception as text or '', wall ms). The only method
        that runs the plugin: the node calls it in its worker thread."""
        t0 = self._clock()
        # API 3 plugins are told of the vehicle ahead; older ones are called as they were
        extra = {'lead': call.lead.lead} if takes_lead(self.plugin) else {}
        try:
            return self.plugin.plan(call.state, call.view, call.now, **extra), '', \
                (self._clock() - t0) * 1e3
        except Exception as err:  # a plugin bug must not stop the cycle: report and go on
            return None, f'{type(err).__name__}: {err}', (self._clock() - t0) * 1e3

    def give_up(self, call: PlanCall, cause: str, solve_ms: float) -> CycleResult:
        """The call is not waited for (the node's deadline passed): the bench's plan."""
        return self._bench_fallback(call.state, call.view, call.now, solve_ms, cause,
                                    call.spat_age_ms, lead=call.lead.lead)

    def finish(self, call: PlanCall, traj, exception: str, solve_ms: float) -> CycleResult:
        """Judge what the plugin returned: exception, deadline, contract, then publish it."""
        now, view, spat_age_ms = call.now, call.view, call.spat_age_ms
        lead = call.lead.lead
        if exception:
            return self._bench_fallback(call.state, view, now, solve_ms, CAUSE_EXCEPTION,
                                        spat_age_ms, exception, lead)
        if solve_ms > self.settings.plan_deadline_ms:
            return self._bench_fallback(call.state, view, now, solve_ms,
                                        deadline_cause(solve_ms), spat_age_ms, lead=lead)
        # a plugin that is told of the lead is held to it; an older one is not (it cannot
        # know), and the tracker's gap layer keeps it off the car ahead
        broken = self.contract.problem(traj, now, view,
                                       lead if takes_lead(self.plugin) else None)
        if broken:
            return self._bench_fallback(call.state, view, now, solve_ms,
                                        f'{CAUSE_CONTRACT}:{broken}', spat_age_ms, lead=lead)
        self.last_plan = traj
        meta = traj.meta
        fallback = bool(meta.get(META_FALLBACK, False))
        status = str(meta.get(META_STATUS, 'ok'))
        level, message = OK, status
        spat_problem = call.spat_problem
        if spat_problem:
            detail = f' ({self.trust.fault(now)})' if spat_problem == 'spat_untrusted' else ''
            level, message = WARN, f'{spat_problem}{detail}: planning a stop at the stop line'
            status = f'{status};{spat_problem}'
        if fallback:
            level = WARN
        return CycleResult(traj, PlannerReport(
            self.plugin_name, solve_ms, status, fallback, meta.get(META_T_ARRIVAL),
            meta.get(META_V_ARRIVAL), str(meta.get(META_CASE, '')), view.revision,
            spat_age_ms, level, message, FALLBACK_BY_PLUGIN if fallback else ''))

    def _bench_fallback(self, state: EgoState, view: SignalView, now: float, solve_ms: float,
                        cause: str, spat_age_ms: float | None,
                        exception: str = '', lead: LeadPrediction | None = None) -> CycleResult:
        """The plugin's result is not used: the bench's own plan, its cause reported."""
        status = f'fallback:{cause}'
        extra = {'lead': lead} if takes_lead(self.fallback) else {}
        try:
            plan = self.fallback.plan(state, view, now, **extra)
        except Exception as err:  # noqa: BLE001 - then there is no plan: the tracker stops
            return CycleResult(None, PlannerReport(
                self.plugin_name, solve_ms, status + ';no_fallback_plan', True, None, None,
                '', view.revision, spat_age_ms, ERROR,
                f'{status}, and the bench fallback failed: {err}', FALLBACK_BY_BENCH),
                exception=exception)
        source = f'the bench\'s {FALLBACK_PLANNER} plan'
        broken = self.contract.problem(plan, now, view, lead if extra else None)
        if broken:
            # the fallback is checked like any plugin; where it breaks a rule the last resort
            # is a bounded stop at the line, unless that cannot stop before the line either
            # while the fallback's only fault is crossing (a dilemma it drives through)
            stop = bounded_stop(state, now, self.plugin.limits)
            if stop.before_line or not broken.startswith(CROSSES_ON_STOP):
                horizon = max(stop.t_stopped - now, 0.0) + HOLD_S
                plan = compose(now, stop.pieces, self.plugin.limits,
                               max(self.settings.min_horizon_s, horizon), FALLBACK_PLANNER,
                               **{META_CASE: 'stop'})
                source = 'a bounded stop at the line'
            status += f';{FALLBACK_BROKE}{broken}'
        meta = {**plan.meta, META_FALLBACK: True, META_STATUS: status}
        plan = Trajectory(plan.t, plan.s, plan.v, plan.a, plan.stamp, plan.planner, meta)
        self.last_plan = plan
        message = f'{status}: {source}' + (f' ({exception})' if exception else '')
        return CycleResult(plan, PlannerReport(
            self.plugin_name, solve_ms, status, True, meta.get(META_T_ARRIVAL),
            meta.get(META_V_ARRIVAL), str(meta.get(META_CASE, '')), view.revision,
            spat_age_ms, WARN, message, FALLBACK_BY_BENCH), exception=exception)


def deadline_cause(ms: float, busy: bool = False) -> str:
    """The cause of a deadline fallback: the call outlived plan_deadline_ms (`ms`, what was
    waited), or an earlier call still runs (`busy`, running for `ms`). The node and the
    lockstep's latency models give the same causes."""
    return f'{CAUSE_DEADLINE}(busy {ms:.0f}ms)' if busy else f'{CAUSE_DEADLINE}({ms:.0f}ms)'


def make_fallback(limits: PlannerLimits) -> PlannerPlugin:
    """The bench's fallback planner with the given limits and its default parameters."""
    cls = planner_class(FALLBACK_PLANNER)
    params = dict(cls.default_params())
    params.update({key: getattr(limits, key) for key in LIMIT_KEYS})
    plugin = cls()
    plugin.configure(params)
    return plugin


def make_planner_cycle(values: Mapping[str, Any], logger=None) -> PlannerCycle:
    """From eco_planner_node's flat parameters ('<plugin>.<name>' for the plugin's own).

    Missing names take their spec defaults; unknown names and invalid values raise
    eco_common.params.ParameterError, an unknown plugin UnknownPlannerError.
    """
    flat = dict(values)
    name = str(flat.get('planner', 'optimization'))
    cls = planner_class(name, logger)
    node_names = {s.name for s in NODE_PARAMS}
    node_values = resolve_values(NODE_PARAMS, {k: v for k, v in flat.items()
                                               if k in node_names})
    plugin_values = resolve_values(cls.parameters,
                                   {k: v for k, v in flat.items() if k not in node_names
                                    and k.startswith(name + '.')}, prefix=name + '.')
    other = sorted(k for k in flat if k not in node_names and '.' not in k)
    if other:
        raise ParameterError(f'invalid parameters: {", ".join(other)}: not declared by '
                             'eco_planner_node')
    return PlannerCycle(configure_plugin(cls, node_values, plugin_values), name,
                        CycleSettings.from_values(node_values))
