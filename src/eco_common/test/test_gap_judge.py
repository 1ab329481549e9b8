"""The collision and gap judge (eco_common.gap_judge)."""
import pytest
from eco_common.gap_judge import RESTORE_S, GapJudge
from eco_common.lead import predict


def _drive(judge, lead_s0, lead_v, ego_s0, ego_v, t_from, t_to, dt=0.01, report_every=10):
    """Both at constant speed; a lead report every `report_every` steps."""
    k = 0
    t = t_from
    while t < t_to - 1e-9:
        s = ego_s0 + ego_v * (t - t_from)
        if k % report_every == 0:
            ls = lead_s0 + lead_v * (t - t_from)
            judge.on_lead(predict(ls, lead_v, 0.0, 4.6, t), t, s, ego_v)
        judge.on_state(t, s, ego_v)
        t = round(t + dt, 9)
        k += 1


def test_overlap_is_a_collision_and_the_minimum_gaps_are_kept():
    judge = GapJudge()
    _drive(judge, 20.0, 5.0, 0.0, 10.0, 0.0, 5.0)     # closing at 5 m/s from 20 m
    v = judge.verdict
    assert v.collided and v.first_collision_t == pytest.approx(4.0, abs=0.02)
    assert v.min_gap_m < 0.0
    d = v.as_dict()
    assert d['collisions'] == v.collisions and d['min_time_gap_s'] < 0


def test_following_at_the_floor_is_no_violation_and_below_it_is_counted():
    judge = GapJudge()
    _drive(judge, 15.0, 10.0, 0.0, 10.0, 0.0, 5.0)     # 1.5 s time gap
    assert judge.verdict.floor_violations == 0
    assert judge.verdict.min_time_gap_s == pytest.approx(1.5)
    close = GapJudge()
    _drive(close, 20.0, 10.0, 0.0, 10.0, 0.0, 1.0)
    _drive(close, 8.0, 10.0, 0.0, 10.0, 1.0, 2.0)     # the same lead jumps closer: a cut-in
    assert close.verdict.cut_ins == 1 and close.verdict.floor_violations == 0
    inside = GapJudge()    # appearing at 1.2 s, inside the 1.5 s the ego keeps: a cut-in too
    _drive(inside, 14.0, 10.0, 0.0, 10.0, 0.0, 1.0)
    assert inside.verdict.cut_ins == 1
    outside = GapJudge()
    _drive(outside, 20.0, 10.0, 0.0, 10.0, 0.0, 1.0)   # 2 m + 1.5 s x 10 m/s = 17 m: not
    assert outside.verdict.cut_ins == 0


def test_a_cut_in_must_be_restored_within_the_restore_time():
    judge = GapJudge()
    _drive(judge, 6.0, 10.0, 0.0, 10.0, 0.0, RESTORE_S + 2.0)   # cut in and never restored
    judge.finish(RESTORE_S + 2.0)
    v = judge.verdict
    assert v.cut_ins == 1 and v.unrestored_cut_ins == 1
    assert v.floor_violations > 0            # after the window, every step below counts
    restored = GapJudge()
    _drive(restored, 6.0, 10.0, 0.0, 10.0, 0.0, 1.0)
    _drive(restored, 16.0, 20.0, 10.0, 10.0, 1.0, 3.0)   # the lead draws away
    restored.finish(3.0)
    assert restored.verdict.unrestored_cut_ins == 0 and restored.verdict.floor_violations == 0
    # restored at the 1 s floor: a 10 m gap at 10 m/s
    assert restored.verdict.longest_restore_s == pytest.approx(1.4, abs=0.02)


def test_no_lead_no_judgement():
    judge = GapJudge()
    judge.on_state(0.0, 0.0, 10.0)
    judge.on_lead(None, 0.1, 1.0, 10.0)
    judge.on_state(0.2, 2.0, 10.0)
    assert judge.verdict.samples == 0 and judge.verdict.as_dict()['min_gap_m'] is None
