import numpy as np
import pytest
from eco_common.plan_msg import msg_to_trajectory, trajectory_to_msg
from eco_common.trajectory import Trajectory


def test_round_trip_keeps_samples_and_absolute_times():
    t = 1234.5 + 0.1 * np.arange(50)
    traj = Trajectory.from_arrays(t, np.linspace(0, 40, 50), np.linspace(5, 9, 50),
                                  np.full(50, 0.3), stamp=1234.5, planner='x')
    msg = trajectory_to_msg(traj)
    assert msg.joint_names == ['s'] and msg.header.frame_id == 'approach'
    assert msg.header.stamp.sec == 1234 and msg.header.stamp.nanosec == 500_000_000
    p = msg.points[3]
    assert p.positions[0] == pytest.approx(traj.s[3])
    assert p.time_from_start.sec == 0 and p.time_from_start.nanosec == pytest.approx(3e8, abs=2)
    back = msg_to_trajectory(msg)
    assert back.stamp == pytest.approx(1234.5)
    np.testing.assert_allclose(back.t, t, atol=2e-9)
    np.testing.assert_allclose(back.s, traj.s)
    np.testing.assert_allclose(back.v, traj.v)
    np.testing.assert_allclose(back.a, traj.a)


def test_wrong_joint_is_rejected():
    traj = Trajectory.from_arrays([0.0, 0.1], [0, 1], [1, 1], [0, 0], stamp=0.0)
    msg = trajectory_to_msg(traj)
    msg.joint_names = ['x']
    with pytest.raises(ValueError):
        msg_to_trajectory(msg)
