"""Property-based: random states and signal timings, every plugin.

Every call returns a plan on the dt grid from `now`, without NaN; a plan that is not a
flagged fallback keeps the bounds and crosses the stop line only when the signal allows
it; an optimization plan that is not a fallback was solved within its deadline.
"""
import numpy as np
import pytest
from eco_common.crossing import crossing_time
from eco_common.spat_codec import STATES, SignalEvent, SignalGroup, SpatDocument
from eco_common.trajectory import EgoState
from eco_planner_pkg.openloop import bound_problems, crossing_problem
from eco_planner_pkg.plugin_api import META_KEYS, PlannerLimits, SignalView
from eco_planner_pkg.registry import load_planner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

LIM = PlannerLimits()
DEADLINE_MS = 250.0   # generous: unit tests must not depend on machine load
PLANNERS = {}


def planner(name):
    if name not in PLANNERS:
        params = {'deadline_ms': DEADLINE_MS} if name == 'optimization' else {}
        PLANNERS[name] = load_planner(name, params)
    return PLANNERS[name]


@st.composite
def signal_views(draw):
    now = draw(st.floats(0.0, 100.0))
    t = now - draw(st.floats(0.0, 40.0))
    events = []
    for _ in range(draw(st.integers(1, 7))):
        state = draw(st.sampled_from(('red', 'green', 'yellow', 'red', 'green') + STATES))
        likely = draw(st.floats(0.5, 60.0))
        extra = draw(st.floats(0.0, 6.0))
        events.append(SignalEvent(state, t, t + likely, t + likely + extra, t + likely))
        t += likely
    doc = SpatDocument(1, draw(st.integers(0, 5)), now, 160.0,
                       (SignalGroup(1, tuple(events)),))
    view = SignalView(doc, None, draw(st.booleans()), draw(st.sampled_from([False] * 9 + [True])))
    return now, view


states = st.builds(EgoState, s=st.floats(0.0, 200.0), v=st.floats(0.0, LIM.v_max),
                   a=st.floats(LIM.a_min, LIM.a_max))


@pytest.mark.parametrize('name', ['stop_and_go', 'analytical', 'optimization'])
@settings(max_examples=400, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(case=signal_views(), ego=states, fresh=st.booleans())
def test_every_call_gives_a_valid_plan_or_a_flagged_fallback(name, case, ego, fresh):
    now, view = case
    p = planner(name)
    if fresh:
        p.reset()
    traj = p.plan(ego, view, now)
    assert traj.t[0] == pytest.approx(now)
    np.testing.assert_allclose(np.diff(traj.t), LIM.dt, atol=1e-9)
    assert traj.s[0] == pytest.approx(ego.s)
    assert len(traj) >= 2
    for key in META_KEYS:
        assert key in traj.meta
    if traj.meta['fallback']:
        assert traj.meta['status'] != 'ok'
        return
    assert traj.meta['status'] == 'ok'
    problems = bound_problems(traj.t, traj.s, traj.v, traj.a, LIM,
                              check_jerk=name != 'analytical')
    assert problems == []
    if ego.s < LIM.stop_line:
        t_cross = crossing_time(traj.t, traj.s, LIM.stop_line, traj.v)
        # the benchmark driver may enter on a yellow it cannot stop for (dilemma zone)
        allow_yellow = name == 'stop_and_go'
        assert crossing_problem(t_cross, view, allow_yellow) is None
        # the plugin's own (exact) arrival time, where it reports one
        if traj.meta['t_arrival'] is not None and t_cross is not None:
            assert crossing_problem(traj.meta['t_arrival'], view, allow_yellow) is None
    if name == 'optimization':
        assert traj.meta['solve_ms'] <= DEADLINE_MS
