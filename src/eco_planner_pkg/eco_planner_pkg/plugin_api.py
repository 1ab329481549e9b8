"""The planner plugin contract (versioned): limits, the signal view and the abstract base.

A plugin maps (ego state, signal view, planning time) to a Trajectory. It never touches ROS:
the node converts messages into these types, so the lockstep simulator and the evaluator can
run the very same plugins offline.

Signal rules (how each SPaT state is treated when planning a crossing of the stop line):

| state           | rule               | why |
|-----------------|--------------------|-----|
| green           | go                 | protected and permissive green are both 'green' in eco_spat/1 |
| flashing_yellow | go                 | proceed with caution; no stop is required (MUTCD 4D.30) |
| yellow          | stop               | never *plan* an arrival in yellow; a driver who cannot stop still may enter |
| red             | stop               | |
| flashing_red    | stop_then_proceed  | treated as a stop sign: stop at the line, dwell, then go (MUTCD 4D.30) |
| dark            | stop_then_proceed  | a dark signal is an all-way stop (MUTCD 4D.27) |
| no event / stale / no SPaT | stop    | never guess: stop at the line and hold |
"""
from __future__ import annotations

import functools
import inspect
import math
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

from eco_common.lead import LeadPrediction
from eco_common.params import ParamSpec
from eco_common.spat_codec import SpatDocument
from eco_common.trajectory import EgoState, Trajectory

# 2: `parameters` are eco_common.params.ParamSpec rows with read_only=True: one parameter
# spec type for nodes and plugins. Version 1 plugins still load (PLANNER_API_COMPATIBLE):
# their PluginParam rows are built as ParamSpec by the PluginParam constructor below.
# 3: plan() takes the vehicle ahead, `lead` (eco_common.lead.LeadPrediction or None), as
# a keyword. The cycle passes it to version 3 plugins only (`takes_lead`): v1 and v2 plugins
# are called as before, and the tracker's gap layer keeps them off the car ahead.
PLANNER_API_VERSION = 3
PLANNER_API_COMPATIBLE = (1, 2)

GO = 'go'
STOP = 'stop'
STOP_THEN_PROCEED = 'stop_then_proceed'

STATE_RULES: dict[str, str] = {
    'green': GO,
    'flashing_yellow': GO,
    'yellow': STOP,
    'red': STOP,
    'flashing_red': STOP_THEN_PROCEED,
    'dark': STOP_THEN_PROCEED,
}
UNKNOWN_STATE = 'unknown'

# Keys every plan carries in Trajectory.meta.
META_CASE = 'case'
META_T_ARRIVAL = 't_arrival'
META_V_ARRIVAL = 'v_arrival'
META_FALLBACK = 'fallback'
META_STATUS = 'status'
META_KEYS = (META_CASE, META_T_ARRIVAL, META_V_ARRIVAL, META_FALLBACK, META_STATUS)


@dataclass(frozen=True)
class PlannerLimits:
    """Vehicle limits and approach geometry shared by all plugins (METHOD.md values).

    v_max defaults to v_exp + 1, as in the public ROS 2 implementation of the method.
    """
    v_exp: float = 10.0
    v_max: float | None = None
    a_min: float = -2.0
    a_max: float = 2.0
    j_min: float = -0.5
    j_max: float = 0.5
    dt: float = 0.1
    stop_line: float = 160.0
    exit_s: float = 190.0

    def __post_init__(self):
        if self.v_max is None or (isinstance(self.v_max, float) and math.isnan(self.v_max)):
            object.__setattr__(self, 'v_max', self.v_exp + 1.0)
        problems = []
        if not 0 < self.v_exp <= self.v_max:
            problems.append(f'need 0 < v_exp <= v_max, got {self.v_exp}, {self.v_max}')
        if not self.a_min < 0 < self.a_max:
            problems.append(f'need a_min < 0 < a_max, got {self.a_min}, {self.a_max}')
        if not self.j_min < 0 < self.j_max:
            problems.append(f'need j_min < 0 < j_max, got {self.j_min}, {self.j_max}')
        if not self.dt > 0:
            problems.append(f'dt must be positive, got {self.dt}')
        if not self.exit_s > self.stop_line:
            problems.append(f'exit_s {self.exit_s} must lie beyond stop_line {self.stop_line}')
        if problems:
            raise ValueError('invalid planner limits: ' + '; '.join(problems))

    @property
    def jerk(self) -> float:
        """The one jerk bound of the jerk-limited profiles, rising and falling alike:
        min(j_max, −j_min), so a profile built with it is inside both limits."""
        return min(self.j_max, -self.j_min)

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> PlannerLimits:
        """Pick the limit fields out of a flat parameter dict; v_max <= 0 means v_exp + 1."""
        kwargs = {f.name: float(params[f.name]) for f in fields(cls) if f.name in params}
        if kwargs.get('v_max', 1.0) <= 0:
            kwargs['v_max'] = None
        return cls(**kwargs)

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class CrossingWindow:
    """An interval in which the stop line may be crossed.

    must_stop: the vehicle has to stop at the line first (flashing red / dark) and may
    proceed `dwell` seconds after it has stopped.
    """
    start: float
    end: float
    state: str
    must_stop: bool = False
    dwell: float = 0.0

    def contains(self, t: float) -> bool:
        return self.start <= t < self.end


# Default of the planner node's green_start_margin (see SignalView), shared with the
# lockstep simulator so both plan the same way.
DEFAULT_GREEN_START_MARGIN = 0.3


@dataclass(frozen=True)
class _Interval:
    start: float
    end: float
    state: str


@dataclass(frozen=True)
class SignalView:
    """What a planner may know about the signal: the latest SPaT, one group, one timing mode.

    Timing: by default every phase ends at likely_end. In conservative mode a phase that
    forbids crossing lasts until max_end and a phase that allows it only until min_end, so
    the planned window is the one that is guaranteed, not the likely one. Either way a phase
    begins no earlier than the end of the one before it (no overlaps).
    A stale or missing document gives no windows at all: planners then stop at the line.

    green_start_margin: a go phase that follows a stop phase is taken to begin this much
    later. A plan that reaches the line at the first instant of green is crossed on red by
    any tracking lead (a few cm at 10 m/s is a few ms); the margin keeps every plugin's
    arrival, and its fallbacks, clear of that instant.
    """
    document: SpatDocument | None
    group_id: int | None = None
    conservative: bool = False
    stale: bool = False
    stop_dwell: float = 2.0
    green_start_margin: float = 0.0
    _intervals: tuple[_Interval, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, '_intervals', self._build_intervals())

    @classmethod
    def unavailable(cls) -> SignalView:
        return cls(None, stale=True)

    @property
    def valid(self) -> bool:
        return bool(self._intervals) and not self.stale

    @property
    def revision(self) -> int:
        return self.document.revision if self.document is not None else -1

    def _build_intervals(self) -> tuple[_Interval, ...]:
        if self.document is None or self.stale:
            return ()
        try:
            group = self.document.group(self.group_id)
        except (KeyError, IndexError):
            return ()
        out: list[_Interval] = []
        prev_end = -math.inf
        for ev in group.events:
            go = STATE_RULES.get(ev.state) == GO
            if self.conservative:
                end = ev.min_end if go else ev.max_end
            else:
                end = ev.likely_end
            # a phase cannot begin before the phase before it has ended (by the same
            # timing): this removes overlaps, and in conservative mode delays every phase
            start = max(ev.start, prev_end)
            if go and out and STATE_RULES.get(out[-1].state) != GO:
                start += self.green_start_margin
            if end > start:
                out.append(_Interval(start, end, ev.state))
            prev_end = max(prev_end, end)
        return tuple(out)

    def phase_at(self, t: float) -> str:
        """The SPaT state at time t, or 'unknown' where no (fresh) event covers t."""
        for iv in self._intervals:
            if iv.start <= t < iv.end:
                return iv.state
        return UNKNOWN_STATE

    def rule_at(self, t: float) -> str:
        """go, stop or stop_then_proceed at time t (unknown is stop)."""
        return STATE_RULES.get(self.phase_at(t), STOP)

    def windows(self, after: float = -math.inf) -> Iterator[CrossingWindow]:
        """Crossing windows that end after `after`, in time order (touching go phases merged)."""
        merged: list[list] = []
        for iv in self._intervals:
            rule = STATE_RULES.get(iv.state, STOP)
            if rule == STOP:
                continue
            must_stop = rule == STOP_THEN_PROCEED
            if merged and merged[-1][3] == must_stop and abs(merged[-1][1] - iv.start) < 1e-6:
                merged[-1][1] = iv.end
            else:
                merged.append([iv.start, iv.end, iv.state, must_stop])
        for start, end, state, must_stop in merged:
            if end > after:
                yield CrossingWindow(start, end, state, must_stop,
                                     self.stop_dwell if must_stop else 0.0)

    def first_window(self, t_arrival: float, margin: float = 0.0) -> CrossingWindow | None:
        """The first window in which an arrival no earlier than t_arrival is possible.

        `margin` keeps an arrival that far away from the end of the window (the window must
        still be open at max(t_arrival, start) + margin).
        """
        for w in self.windows(after=t_arrival):
            if max(t_arrival, w.start) + margin < w.end:
                return w
        return None


def PluginParam(name: str, default: Any, description: str, min: float | None = None,  # noqa: N802
                max: float | None = None, choices: tuple[str, ...] | None = None) -> ParamSpec:
    """API v1's parameter row, kept so that v1 plugins load unchanged: it is not a second
    spec type, it builds the read-only ParamSpec that v2 plugins write themselves."""
    return ParamSpec(name, default, description, min, max, read_only=True, choices=choices)


def parameter_problem(cls: type[PlannerPlugin]) -> str | None:
    """Why a plugin's `parameters` cannot be declared by the node, or None.

    Each must be an `eco_common.params.ParamSpec` (the one parameter spec type of the bench,
    which the node declares with its description and range) and read-only: configure()
    reads a plugin's parameters once, so a runtime change would be accepted and ignored.
    """
    for p in cls.parameters:
        if not isinstance(p, ParamSpec):
            return f'parameter {p!r} is not an eco_common.params.ParamSpec'
        if not p.read_only:
            return (f'parameter {p.name!r} is not read_only (configure() reads it once, so '
                    'a runtime change would be ignored)')
    return None


class PlannerPlugin(ABC):
    """Base class of every planner plugin (entry-point group 'eco_planner.planners').

    Life cycle: the registry instantiates the class without arguments, then calls
    configure(params) once at start-up (heavy work such as building a solver belongs there),
    reset() whenever the scenario restarts, and plan() once per replanning cycle.
    `params` is a flat dict: the plugin's own parameters (without the '<plugin>.' prefix)
    plus the PlannerLimits fields.
    """
    api_version: ClassVar[int] = PLANNER_API_VERSION
    name: ClassVar[str] = ''
    parameters: ClassVar[tuple[ParamSpec, ...]] = ()  # declared as '<plugin>.<name>', read-only

    def __init__(self):
        self.limits = PlannerLimits()
        self.params: dict[str, Any] = {p.name: p.default for p in self.parameters}

    @classmethod
    def default_params(cls) -> dict[str, Any]:
        return {p.name: p.default for p in cls.parameters}

    def _apply_params(self, params: dict[str, Any]) -> None:
        """Store limits and own parameters; unknown keys are ignored (they belong to others)."""
        self.limits = PlannerLimits.from_params(params)
        merged = self.default_params()
        merged.update({k: v for k, v in params.items() if k in merged})
        self.params = merged

    @abstractmethod
    def configure(self, params: dict[str, Any]) -> None:
        """Apply parameters and build whatever the plugin needs (once, at start-up)."""

    @abstractmethod
    def reset(self) -> None:
        """Forget state carried between calls (warm starts, previous plan)."""

    @abstractmethod
    def plan(self, ego: EgoState, signal: SignalView, now: float,
             lead: LeadPrediction | None = None) -> Trajectory:
        """Plan from `ego` at ROS time `now`; Trajectory.t starts at now, step limits.dt.

        `lead` (API 3): the vehicle ahead as the bench assumes it (a lost one braking at its
        limit), or None for free road. A plan is to keep s(t) <= lead(t) - (FOLLOW_MIN_GAP_M
        + FOLLOW_TIME_GAP_S·v(t)), the car-following rule every bench planner keeps."""


def api_label(plugin: PlannerPlugin | type[PlannerPlugin]) -> str:
    """'API 3', or 'API 3, without the lead' for one whose plan() does not take it."""
    cls = plugin if isinstance(plugin, type) else type(plugin)
    version = int(getattr(cls, 'api_version', 1))
    return f'API {version}' + ('' if version < 3 or takes_lead(cls) else ', without the lead')


def takes_lead(plugin: PlannerPlugin | type[PlannerPlugin]) -> bool:
    """Whether plan() is called with the lead: a plugin of API 3 or later whose plan()
    takes `lead`. The version alone does not say it: a class that does not set api_version
    inherits the newest one, and a plugin written for API 2 then still plans without it."""
    cls = plugin if isinstance(plugin, type) else type(plugin)
    return _takes_lead(cls)


@functools.lru_cache(maxsize=256)
def _takes_lead(cls: type) -> bool:
    if int(getattr(cls, 'api_version', 1)) < 3:
        return False
    try:
        params = inspect.signature(cls.plan).parameters
    except (TypeError, ValueError):
        return False
    return 'lead' in params or any(p.kind is inspect.Parameter.VAR_KEYWORD
                                   for p in params.values())
