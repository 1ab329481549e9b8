"""eco-bench planner --breakdown: the part timers see every part of a real replan and leave
the planner as it was."""
from __future__ import annotations

import inspect

from eco_common.trajectory import EgoState, Trajectory
from eco_planner_pkg.plugin_api import SignalView
from eco_planner_pkg.registry import load_planner
from eco_planner_pkg.scenarios import reference_spat

from eco_planner_pkg import bench, ocp


def _raw():
    return [inspect.getattr_static(owner, attr) for owner, attr, _ in bench.BREAKDOWN_PARTS] \
        + [inspect.getattr_static(ocp.QpBackend, '_package')]


def test_every_part_of_a_replan_is_timed_and_the_originals_come_back():
    before = _raw()
    view = SignalView(reference_spat())
    planner = load_planner('optimization', {'qp_solver': 'hpipm'})
    states = [(0.1 * k, EgoState(5.0 * 0.1 * k, 5.0, 0.0, 0.1 * k)) for k in range(4)]
    with bench.part_timers() as times:
        plans = [planner.plan(ego, view, now) for now, ego in states]
    assert all(not p.meta['fallback'] for p in plans)
    for _owner, _attr, label in bench.BREAKDOWN_PARTS:
        assert len(times[label]) >= len(states), label
        assert min(times[label]) > 0.0, label
    # HPIPM's own time is inside the QP call's
    qp = bench.QP_CALL
    assert all(0 < own <= whole for own, whole in zip(times[bench.HPIPM_OWN], times[qp], strict=True))
    after = _raw()
    assert all(a is b for a, b in zip(before, after, strict=True))
    # from_arrays is still a classmethod, and timing stopped
    assert isinstance(inspect.getattr_static(Trajectory, 'from_arrays'), classmethod)
    n = len(times[qp])
    planner.reset()
    planner.plan(states[0][1], view, states[0][0])
    assert len(times[qp]) == n
