import pytest
from eco_common.trajectory import EgoState, Trajectory
from eco_planner_pkg.replan_start import ContinuityConfig, replan_start

PLAN = Trajectory.from_arrays([10.0, 11.0, 12.0], [0.0, 5.0, 10.0], [5.0, 5.0, 5.0],
                              [0.0, 0.0, 0.0], 10.0)
CFG = ContinuityConfig()


def test_a_vehicle_on_the_plan_restarts_from_the_plan_at_now():
    start = replan_start(EgoState(5.3, 5.2, -0.4, 11.0), PLAN, 11.05, CFG)
    assert start.continued
    assert (start.state.s, start.state.v, start.state.a) == pytest.approx((5.25, 5.0, 0.0))
    assert start.state.stamp == 11.05


@pytest.mark.parametrize('measured, why', [
    (EgoState(3.0, 5.0, 0.0, 11.0), 'off the previous plan'),
    (EgoState(5.0, 3.5, 0.0, 11.0), 'off the previous plan'),
    (EgoState(5.0, 5.0, 0.0, 13.0), 'does not cover now'),
])
def test_a_vehicle_off_the_plan_restarts_from_its_measured_state(measured, why):
    start = replan_start(measured, PLAN, measured.stamp, CFG)
    assert not start.continued and start.state == measured and why in start.reason


def test_first_plan_and_disabled_continuity_use_the_measurement():
    ego = EgoState(5.0, 5.0, 0.0, 11.0)
    assert replan_start(ego, None, 11.0, CFG).state == ego
    assert not replan_start(ego, PLAN, 11.0, ContinuityConfig(enabled=False)).continued
    with pytest.raises(ValueError):
        ContinuityConfig(max_position_error=0.0)

