"""When a plan takes effect in the lockstep: the card's run.planning_latency.

In the car a plan reaches the tracker after its computation, and eco_planner_node gives a
plugin call at most plan_deadline_ms before it publishes the bench's fallback instead
(and does so again every cycle while that call still runs). The lockstep runs on
simulated time, where a call takes none, so it charges it:

| model | a plan takes effect | deadline | rows |
|---|---|---|---|
| none (default) | at its stamp | lifted (lockstep_params) | repeatable |
| measured | after the call's wall time | the node's plan_deadline_ms | depend on the host |
| fixed | after planning_latency_ms | the node's plan_deadline_ms | repeatable |

The causes and the fallback plan are the node's (PlannerCycle.give_up, deadline_cause).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from eco_planner_pkg.cycle import CycleResult, PlannerCycle, deadline_cause

NONE, MEASURED, FIXED = 'none', 'measured', 'fixed'
_EPS = 1e-9


@dataclass
class PlanningLatency:
    cycle: PlannerCycle
    model: str = NONE
    fixed_ms: float = 0.0
    _busy: tuple[float, float] | None = field(default=None, init=False)  # since, until

    @property
    def label(self) -> str:
        """The model as a sweep row records it: 'none', 'measured', 'fixed:50ms'."""
        return f'{FIXED}:{self.fixed_ms:g}ms' if self.model == FIXED else self.model

    def cycle_at(self, now: float) -> tuple[float, CycleResult]:
        """One planning cycle started at `now`: (when its result is published, result)."""
        if self.model == NONE:
            return now, self.cycle.step(now)
        call = self.cycle.begin(now)
        if isinstance(call, CycleResult):  # no fresh ego state: no call to make
            return now, call
        if self._busy is not None and now < self._busy[1] - _EPS:
            running_ms = (now - self._busy[0]) * 1e3
            return now, self.cycle.give_up(call, deadline_cause(running_ms, busy=True),
                                           running_ms)
        self._busy = None
        plan, exception, wall_ms = self.cycle.call_plugin(call)
        took_ms = wall_ms if self.model == MEASURED else self.fixed_ms
        deadline_ms = self.cycle.settings.plan_deadline_ms
        if took_ms > deadline_ms:
            # the node stops waiting at the deadline; the call runs on, its result dropped
            self._busy = (now, now + took_ms * 1e-3)
            return now + deadline_ms * 1e-3, self.cycle.give_up(
                call, deadline_cause(deadline_ms), deadline_ms)
        return now + took_ms * 1e-3, self.cycle.finish(call, plan, exception, took_ms)
