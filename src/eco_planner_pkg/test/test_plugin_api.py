import pytest
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from eco_planner_pkg.plugin_api import (
    GO,
    PLANNER_API_VERSION,
    STOP,
    STOP_THEN_PROCEED,
    PlannerLimits,
    PlannerPlugin,
    SignalView,
)
from eco_planner_pkg.scenarios import reference_spat


def doc_of(*events, stamp=0.0):
    return SpatDocument(1, 0, stamp, 160.0, (SignalGroup(1, tuple(
        SignalEvent(st, a, b, c, d) for st, a, b, c, d in events)),))


def test_limits_defaults_follow_method():
    lim = PlannerLimits()
    assert (lim.v_exp, lim.v_max, lim.a_min, lim.a_max, lim.j_min, lim.j_max) == (
        10.0, 11.0, -2.0, 2.0, -0.5, 0.5)
    assert (lim.dt, lim.stop_line, lim.exit_s) == (0.1, 160.0, 190.0)
    assert PlannerLimits.from_params({'v_exp': 12.0, 'v_max': -1.0}).v_max == 13.0


def test_limits_reject_inconsistent_values():
    with pytest.raises(ValueError, match='a_min'):
        PlannerLimits(a_min=1.0)
    with pytest.raises(ValueError, match='exit_s'):
        PlannerLimits(exit_s=100.0)


def test_api_version_and_abstract_base():
    assert PLANNER_API_VERSION == 3 and PlannerPlugin.api_version == 3
    with pytest.raises(TypeError):
        PlannerPlugin()


def test_reference_windows_and_phases():
    view = SignalView(reference_spat())
    assert view.phase_at(0.0) == 'red'
    assert view.phase_at(34.8) == 'green'
    assert view.phase_at(34.8 + 55.1 + 1.0) == 'yellow'
    w = view.first_window(17.6)
    assert (w.start, w.end) == pytest.approx((34.8, 89.9))
    # an arrival too late for the first green goes to the next one
    w2 = view.first_window(89.95)
    assert w2.start == pytest.approx(93.1 + 34.8)


def test_conservative_uses_max_end_of_red_and_min_end_of_green():
    doc = doc_of(('red', 0.0, 30.0, 36.0, 32.0), ('green', 32.0, 50.0, 70.0, 60.0),
                 ('yellow', 60.0, 63.0, 63.0, 63.0))
    likely = SignalView(doc).first_window(10.0)
    cons = SignalView(doc, conservative=True).first_window(10.0)
    assert (likely.start, likely.end) == (32.0, 60.0)
    assert (cons.start, cons.end) == (36.0, 50.0)


@pytest.mark.parametrize('state,rule', [('green', GO), ('flashing_yellow', GO), ('yellow', STOP),
                                        ('red', STOP), ('flashing_red', STOP_THEN_PROCEED),
                                        ('dark', STOP_THEN_PROCEED)])
def test_every_state_has_a_rule(state, rule):
    view = SignalView(doc_of((state, 0.0, 100.0, 100.0, 100.0)))
    assert view.rule_at(50.0) == rule
    windows = list(view.windows())
    if rule == STOP:
        assert windows == []
    else:
        assert len(windows) == 1 and windows[0].must_stop == (rule == STOP_THEN_PROCEED)


def test_green_and_flashing_yellow_merge_into_one_window():
    view = SignalView(doc_of(('green', 0.0, 10.0, 10.0, 10.0),
                             ('flashing_yellow', 10.0, 20.0, 20.0, 20.0),
                             ('red', 20.0, 30.0, 30.0, 30.0)))
    (w,) = list(view.windows())
    assert (w.start, w.end) == (0.0, 20.0)


def test_stale_missing_and_unknown_group_give_no_window():
    doc = reference_spat()
    for view in (SignalView(doc, stale=True), SignalView(None), SignalView(doc, group_id=7)):
        assert not view.valid
        assert view.first_window(0.0) is None
        assert view.rule_at(40.0) == STOP
    assert SignalView(doc).phase_at(1e6) == 'unknown'
    assert SignalView(doc).rule_at(1e6) == STOP
