"""external: a planner that runs as its own process, behind the bench's plan contract.

The planner is any ROS 2 node (any language) that publishes its plans on
/planning/external/trajectory (trajectory_msgs/JointTrajectory in the /planning/trajectory
format, docs/PLANNERS.md). eco_planner_node, with `planner: external`, subscribes to that
topic and hands each plan to this plugin (`offer`); every cycle the plugin returns the
latest one, resampled onto the cycle's grid from `now`, and the cycle checks it like any
plugin's plan (contract, deadline, fallback). A plan older than `max_age`, or none yet, is
an exception here, so the bench publishes its own fallback with the reason.
"""
from __future__ import annotations

import numpy as np
from eco_common.params import ParamSpec
from eco_common.trajectory import Trajectory

from eco_planner_pkg.plugin_api import (
    META_CASE,
    META_FALLBACK,
    META_STATUS,
    META_T_ARRIVAL,
    META_V_ARRIVAL,
    PlannerPlugin,
)

NAME = 'external'


class NoExternalPlan(RuntimeError):
    """The external planner has given no usable plan for this cycle."""


class ExternalPlanner(PlannerPlugin):
    name = NAME
    parameters = (
        ParamSpec('max_age', 0.3, 'an external plan older than this at the call (s, by its '
                  'stamp) is not used: the bench falls back', 0.05, 5.0, read_only=True),
    )

    def configure(self, params):
        self._apply_params(params)
        self._latest: Trajectory | None = None
        self._refused = ''
        self.offered = 0

    def reset(self):
        self._latest = None

    def offer(self, plan: Trajectory) -> None:
        """The external planner's newest plan (the node's subscription calls this)."""
        self._latest = plan  # one reference assignment: the worker thread reads it whole
        self._refused = ''
        self.offered += 1

    def refuse(self, reason: str) -> None:
        """No plan is used until the next one offered: the topic cannot be trusted (e.g. a
        second publisher on it, which could be anyone on the ROS domain)."""
        self._refused = reason
        self._latest = None

    def plan(self, ego, signal, now):
        latest = self._latest
        if latest is None:
            raise NoExternalPlan(getattr(self, '_refused', '') or
                                 'no plan from the external planner yet')
        age = now - latest.stamp
        if age > float(self.params['max_age']):
            raise NoExternalPlan(f'the external planner\'s latest plan is {age:.2f} s old '
                                 f'(max_age {float(self.params["max_age"]):g} s)')
        return resampled(latest, now, self.limits.dt)


def resampled(plan: Trajectory, now: float, dt: float) -> Trajectory:
    """The plan on the grid now + k dt over what is left of it (linear between samples).
    What the external planner sent is otherwise unchanged: the contract judges it."""
    t = plan.t
    n = int(np.floor((float(t[-1]) - now) / dt + 1e-9)) + 1
    if n < 2:
        return plan  # too short: the contract names it
    grid = now + dt * np.arange(n)
    meta = {META_CASE: str(plan.meta.get(META_CASE, 'external')),
            META_T_ARRIVAL: plan.meta.get(META_T_ARRIVAL), META_V_ARRIVAL:
            plan.meta.get(META_V_ARRIVAL), META_FALLBACK: False, META_STATUS: 'ok'}
    return Trajectory(grid, np.interp(grid, t, plan.s), np.interp(grid, t, plan.v),
                      np.interp(grid, t, plan.a), now, plan.planner or NAME, meta)
