"""eco-replan's pure parts: parameters, cycle matching, the comparison, red crossings; and
the exit codes of eco-replay / eco-replan on bad input (no DDS needed for those)."""
from __future__ import annotations

import numpy as np
import pytest
import yaml
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from eco_common.testing import one_line
from eco_common.trajectory import Trajectory
from eco_eval.metrics import EvalConfig
from eval_recorder.synthetic import cruise, write_synthetic_run

from eco_eval import replan as R
from eco_eval import replan_cli
from eval_recorder import replay

STOP = 100.0
CFG = EvalConfig(s_end=130.0)


def doc(red_end: float, stamp: float = 0.0, revision: int = 1) -> SpatDocument:
    """Red until red_end, then green for a minute."""
    events = (SignalEvent('red', -60.0, red_end, red_end, red_end),
              SignalEvent('green', red_end, red_end + 60, red_end + 60, red_end + 60))
    return SpatDocument(1, revision, stamp, STOP, (SignalGroup(1, events),))


def plan(stamp: float, speed: float, s0: float = 0.0, horizon: float = 40.0) -> Trajectory:
    t = stamp + np.arange(0.0, horizon, 0.1)
    return Trajectory.from_arrays(t, s0 + speed * (t - stamp), np.full(len(t), speed),
                                  np.zeros(len(t)), stamp)


def test_signal_at_uses_the_last_document_received_before_the_moment():
    spat = [(0.0, doc(10.0)), (5.0, doc(15.0, revision=2))]   # red extended at t = 5
    assert R.signal_at(spat, 3.0) == 'red'
    assert R.signal_at(spat, 12.0) == 'red'     # by the extended document
    assert R.signal_at(spat, 16.0) == 'green'
    assert R.signal_at([(0.0, doc(10.0))], 12.0) == 'green'
    assert R.signal_at([], 12.0) is None


def test_plan_facts_arrival_speed_utility_and_signal():
    facts = R.plan_facts(plan(0.0, 10.0), STOP, CFG, [(0.0, doc(5.0))], 4.2)
    assert facts.arrival == pytest.approx(10.0)
    assert facts.v_arrival == pytest.approx(10.0)
    assert facts.signal_at_arrival == 'green'
    assert facts.utility is not None and facts.utility < 0
    assert facts.solve_ms == 4.2
    past = R.plan_facts(plan(0.0, 10.0, s0=STOP + 1), STOP, CFG, [], None)
    assert past.arrival is None and past.signal_at_arrival is None
    short = R.plan_facts(plan(0.0, 1.0, horizon=5.0), STOP, CFG, [], None)
    assert short.arrival is None and short.utility is None   # never reaches the line / end


def test_compare_matches_cycles_by_stamp_and_flags_red_crossings():
    spat = [(0.0, doc(12.0))]
    recorded = [plan(k * 0.1 + 0.03, 8.0) for k in range(20)]        # arrive at ~12.5
    new = [plan(k * 0.1, 8.0) for k in range(10)] \
        + [plan(k * 0.1, 10.0) for k in range(10, 20)]                # these arrive on red
    status = [(p.stamp, {'solve_ms': '2.0', 'status': 'ok'}) for p in new]
    status.append((99.0, {'solve_ms': '50.0', 'status': 'error:stale_ego'}))  # not a plan
    status[3][1]['fallback'] = 'true'
    cmp = R.compare(new, status, recorded, [], spat, STOP, CFG, 0.1, 0.0)
    assert len(cmp.rows) == 20 and len(cmp.matched) == 20
    first = cmp.rows[0]
    assert first.recorded.stamp == pytest.approx(0.03)
    assert first.d_arrival == pytest.approx(-0.03, abs=1e-9)
    s = cmp.summary()
    # the new plan 3 fell back: its cycle compares another planner's plan, so it is left
    # out (9 of the other 19 cycles are within the tolerance)
    assert s['arrival_compared'] == 19 and s['arrival_skipped_fallback'] == 1
    assert s['arrival_within_tolerance_share'] == pytest.approx(9 / 19)
    assert s['new_plans_on_red'] == 10 and s['recorded_plans_on_red'] == 0
    assert s['first_on_red_at_s'] == pytest.approx(1.0)
    assert s['solve_ms_new_p50'] == 2.0 and s['solve_ms_new_p99'] == 2.0
    assert s['solve_ms_recorded_p50'] is None
    assert (s['fallbacks_new'], s['fallbacks_recorded']) == (1, 0)
    assert s['stamp_offset_p50_s'] == pytest.approx(-0.03)
    md = cmp.markdown('t')
    assert md.count('| RED |') == 10 and 'crossing on red by the recorded SPaT: 10 new' in md
    assert len(cmp.csv().splitlines()) == 21


def test_a_recorded_fallback_cycle_is_not_held_against_the_replan():
    # the recording fell back in two cycles (a live solve over its deadline gave the
    # analytical plan, arriving 2.5 s later): a re-plan that solves in time differs there,
    # and says nothing about whether the replayed inputs reproduce the planner
    spat = [(0.0, doc(5.0))]
    recorded = [plan(k * 0.1, 8.0 if k not in (4, 5) else 6.7) for k in range(20)]
    rec_status = [(p.stamp, {'solve_ms': '3.0', 'status': 'ok'}) for p in recorded]
    for k in (4, 5):
        rec_status[k][1].update(fallback='true', status='fallback:deadline(31.0ms)')
    new = [plan(k * 0.1, 8.0) for k in range(20)]
    cmp = R.compare(new, [], recorded, rec_status, spat, STOP, CFG, 0.1, 0.0)
    s = cmp.summary()
    assert (s['fallbacks_recorded'], s['arrival_skipped_fallback']) == (2, 2)
    assert s['arrival_compared'] == 18
    assert s['arrival_within_tolerance_share'] == 1.0
    assert s['arrival_abs_diff_max_s'] == pytest.approx(0.0, abs=1e-9)
    assert '2 more left out: a side fell back' in cmp.markdown('t')
    # counted without the rule, the two cycles would be outside the tolerance
    assert sum(abs(r.d_arrival) > R.ARRIVAL_TOLERANCE_S for r in cmp.rows) == 2


def test_plans_made_before_t0_under_provisional_spat_are_not_counted_on_red():
    # a provisional document (green at 12) is replaced at t = 1 by the test's own signal
    # (green at 20); the plan made at 0.5 under the provisional one arrives at 12.5, on red
    # by the later document; t0 (the run enters the evaluation window) is at 1.2
    spat = [(0.0, doc(12.0)), (1.0, doc(20.0, stamp=1.0, revision=2))]
    new = [plan(0.5, 8.5), plan(1.5, 5.0), plan(2.5, 10.0)]     # arrive 12.3, 21.5, 12.5
    recorded = [plan(0.52, 8.5), plan(1.52, 5.0), plan(2.52, 5.0)]
    cmp = R.compare(new, [], recorded, [], spat, STOP, CFG, 1.0, 0.0, t0=1.2)
    s = cmp.summary()
    assert s['new_plans_on_red'] == 1 and s['first_on_red_at_s'] == pytest.approx(2.5)
    assert s['new_plans_on_red_before_t0'] == 1
    assert (s['recorded_plans_on_red'], s['recorded_plans_on_red_before_t0']) == (0, 1)
    assert s['t0_s'] == pytest.approx(1.2)
    assert 'made before t0 under provisional SPaT are not counted' in cmp.markdown('t')
    # without a t0 (a run that never reached the window) every plan is judged
    assert R.compare(new, [], recorded, [], spat, STOP, CFG, 1.0, 0.0).summary()[
        'new_plans_on_red'] == 2


def test_timers_half_a_period_apart_still_match_every_cycle():
    """The replayed planner's timer 0.048 s behind the recorded one, both jittering by a
    few ms (wall time at rate 4): matching each plan to its nearest recorded one flipped
    between neighbours and left 29 of 194 cycles unmatched (the whole suite, 2026-12-24)."""
    rng = np.random.default_rng(3)
    rec_t = np.cumsum(0.1 + rng.normal(0.0, 0.006, 200))
    recorded = [plan(float(t), 8.0) for t in rec_t]
    new = [plan(float(t) + 0.048 + float(rng.normal(0.0, 0.008)), 8.0) for t in rec_t[:-1]]
    assert abs(R.phase_offset([p.stamp for p in new], rec_t, 0.1) - 0.048) < 0.005
    cmp = R.compare(new, [], recorded, [], [], STOP, CFG, 0.1, 0.0)
    assert len(cmp.matched) == len(new)
    # each to its own cycle: the k-th new plan to the k-th recorded one
    assert all(r.recorded.stamp == pytest.approx(rec_t[k]) for k, r in enumerate(cmp.rows))


def test_unmatched_cycles_and_no_recorded_plans():
    cmp = R.compare([plan(0.0, 8.0), plan(5.0, 8.0)], [], [plan(0.02, 8.0)], [], [], STOP,
                    CFG, 0.1, 0.0)
    assert [r.recorded is not None for r in cmp.rows] == [True, False]
    empty = R.compare([plan(0.0, 8.0)], [], [], [], [], STOP, CFG, 0.1, 0.0)
    assert empty.summary()['matched_cycles'] == 0 and empty.notes
    windowed = R.compare([plan(0.0, 8.0), plan(9.0, 8.0)], [], [], [], [], STOP, CFG, 0.1,
                         0.0, window=(1.0, 10.0))
    assert [r.new.stamp for r in windowed.rows] == [9.0]


def test_planner_parameters_recorded_then_set_then_sim_time():
    metadata = {'eco_parameters': {'yaml': yaml.safe_dump({
        '/eval_recorder': {'ros__parameters': {'output_dir': 'x'}},
        'eco_planner': {'planner': 'optimization', 'replan_period': 0.1, 'stop_line': 60.0,
                        'continuity': {'enabled': True}, 'optimization': {'tol': 1e-4}}})}}
    recorded = R.recorded_planner_parameters(metadata)
    assert recorded['continuity.enabled'] is True and recorded['optimization.tol'] == 1e-4
    params = R.planner_parameters(recorded, 'analytical',
                                  R.parse_set(['analytical.horizon=40', 'conservative=true']),
                                  None)
    assert params['planner'] == 'analytical' and params['use_sim_time'] is True
    assert params['analytical.horizon'] == 40 and params['conservative'] is True
    tree = yaml.safe_load(R.params_file_text(params))['/**']['ros__parameters']
    assert tree['continuity'] == {'enabled': True} and tree['stop_line'] == 60.0
    assert R.planner_parameters(None, 'optimization', {}, 42.0)['stop_line'] == 42.0
    typed = R.typed_like({'optimization.tol': 1, 'dt': 1, 'conservative': True, 'n': 3},
                         {'optimization.tol': 1e-4, 'dt': 0.1, 'conservative': False, 'n': 2})
    assert typed == {'optimization.tol': 1.0, 'dt': 1.0, 'conservative': True, 'n': 3}
    assert isinstance(typed['dt'], float) and isinstance(typed['n'], int)
    assert R.recorded_planner_parameters({}) is None
    with pytest.raises(R.ReplanError, match='expected NAME=VALUE'):
        R.parse_set(['horizon'])


@pytest.fixture(scope='module')
def synthetic_run(tmp_path_factory):
    return write_synthetic_run(tmp_path_factory.mktemp('src') / 'run', duration=2.0,
                               reference=cruise(8.0), odom_rate=20.0, plan_period=0.5,
                               horizon=2.0)


def _one_line(capsys) -> str:
    return one_line(capsys.readouterr().err)


def _truncated_copy(run, tmp_path):
    torn = tmp_path / 'torn'
    torn.mkdir()
    data = (run / 'run.mcap').read_bytes()
    (torn / 'run.mcap').write_bytes(data[: len(data) * 2 // 3])
    return torn


@pytest.mark.parametrize('cli', ['replay', 'replan'])
def test_a_truncated_bag_exits_3_naming_eco_bag_recover(synthetic_run, tmp_path, capsys, cli):
    torn = _truncated_copy(synthetic_run, tmp_path)
    main = replay.main if cli == 'replay' else replan_cli.main
    assert main([str(torn)]) == replay.Exit.TRUNCATED == 3
    line = _one_line(capsys)
    assert f'eco-bag recover {torn}' in line and 'truncated' in line
    assert line.count('eco-bag recover') == 1


def test_a_missing_topic_exits_4(synthetic_run, tmp_path, capsys):
    assert replay.main([str(synthetic_run), '--topics', '/nope']) == replay.Exit.MISSING_TOPIC
    line = _one_line(capsys)
    assert 'no topic /nope' in line and '/vehicle/odom' in line
    no_spat = _copy_without(synthetic_run, tmp_path / 'nospat', '/spat')
    assert replan_cli.main([str(no_spat)]) == replay.Exit.MISSING_TOPIC
    assert 'no /spat messages' in _one_line(capsys)


def _copy_without(run, out, dropped: str):
    """The run rewritten by the bench's own writer, without one topic."""
    from eco_bag.bag_reader import channel_offers, read_raw
    from eco_bag.mcap_bag import BagWriter, TopicInfo
    messages, _meta, _torn = read_raw(run / 'run.mcap')
    offers = channel_offers(run / 'run.mcap')
    bag = BagWriter(out)
    types = {m.topic: m.type_name for m in messages}
    for topic, type_name in types.items():
        if topic != dropped:
            bag.add_topic(TopicInfo(topic, type_name, tuple(offers[topic])))
    for m in messages:
        if m.topic != dropped:
            bag.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    bag.close()
    return out


def test_an_unknown_plugin_exits_5_listing_the_installed_ones(synthetic_run, capsys):
    assert replan_cli.main([str(synthetic_run), '--planner', 'warp']) == \
        replay.Exit.UNKNOWN_PLUGIN
    line = _one_line(capsys)
    assert "unknown planner 'warp'" in line and 'optimization' in line and 'analytical' in line


def test_bad_arguments_exit_2(synthetic_run, tmp_path, capsys):
    assert replay.main([str(synthetic_run), '--rate', '0']) == replay.Exit.USAGE
    assert 'rate' in _one_line(capsys)
    bad = tmp_path / 'qos.yaml'
    bad.write_text('/spat:\n  reliability: sometimes\n')
    assert replay.main([str(synthetic_run), '--qos-profile-overrides-path', str(bad)]) == 2
    assert 'sometimes' in _one_line(capsys)
    assert replay.main([str(synthetic_run), '--remap', 'nope']) == 2
    assert 'expected /from:=/to' in _one_line(capsys)
    assert replay.main([str(tmp_path / 'missing')]) == replay.Exit.ERROR
    assert 'no such file' in _one_line(capsys)
