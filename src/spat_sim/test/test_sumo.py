"""SUMO's actuated intersection as the signal source (spat_sim.sumo): the scenario from
the card, the ego mirrored in, SPaT honest against what SUMO then did, a fault that is one
clear line. Real SUMO (libsumo, netconvert), no mock."""
from __future__ import annotations

import math

import pytest
from eco_common.spat_revision import start_range
from eco_common.spat_trust import SpatTrust
from spat_sim.factory import sumo_flat, sumo_scenario
from spat_sim.sumo.honesty import measure
from spat_sim.sumo.intersection import (
    RED,
    SumoFault,
    SumoIntersection,
    bench_position,
    ego_lane_position,
)
from spat_sim.sumo.scenario import (
    EGO_ID,
    GreenBounds,
    ScenarioError,
    SumoScenario,
    build,
)

from eco_common import spat_codec


def test_bad_scenarios_are_one_line_naming_the_key():
    cases = [({'demand': {'N-X': 100.0}}, 'scenario.signal.sumo.demand.N-X: unknown movement'),
             ({'demand': {'N-Z': 100.0}}, 'did you mean'),
             ({'demand': {'N-S': -5.0}}, 'scenario.signal.sumo.demand.N-S: must be >= 0'),
             ({'major_green': GreenBounds(40.0, 30.0)},
              'scenario.signal.sumo.major_green: minDur 40 s > maxDur 30 s'),
             ({'minor_green': GreenBounds(10.0, math.nan)},
              'scenario.signal.sumo.minor_green.max_s: must be a finite number')]
    for change, text in cases:
        with pytest.raises(ScenarioError) as info:
            SumoScenario(**change)
        assert text in str(info.value) and '\n' not in str(info.value)


def test_the_flat_node_parameters_are_the_scenario_both_ways():
    scenario = SumoScenario(demand={'N-S': 700.0, 'S-N': 650.0, 'E-N': 30.0}, seed=7,
                            major_green=GreenBounds(20.0, 40.0), step_s=0.2)
    flat = {**sumo_flat(scenario, 120.0), 'stop_line': scenario.stop_line,
            'yellow_s': scenario.yellow_s, 'seed': 7}
    assert sumo_scenario(flat) == scenario
    with pytest.raises(ScenarioError, match="sumo_demand: 'N-S' is not MOVEMENT=veh/h"):
        sumo_scenario({**flat, 'sumo_demand': ['N-S']})


def test_the_network_has_the_cards_actuated_program(tmp_path, sumo):
    scenario = SumoScenario(major_green=GreenBounds(25.0, 31.0), all_red_s=1.5)
    built = build(scenario, tmp_path)
    assert built.net_file.exists() and built.config_file.exists()
    sumo.start(['sumo', '-c', str(built.config_file), '--no-step-log', 'true'])
    try:
        logic = sumo.trafficlight.getAllProgramLogics('C')[0]
        bounds = {(p.minDur, p.maxDur) for p in logic.phases}
        assert bounds == {(25.0, 31.0), (3.2, 3.2), (1.5, 1.5), (15.0, 55.1)}
        ego = [p.state[built.ego_link] for p in logic.phases]
        # the ego's movement is green exactly in the minor green, yellow in its yellow
        assert ego.count('G') == 1 and ego.count('y') == 1
        links = sumo.trafficlight.getControlledLinks('C')[built.ego_link]
        assert links[0][:2] == ('W2C_0', 'C2E_0')
        assert sumo.lane.getLength('W2C_0') == pytest.approx(built.approach_lane_length)
    finally:
        sumo.close()


def test_the_ego_is_where_the_bench_says_and_the_mapping_is_one_function(tmp_path, sumo):
    scenario = SumoScenario()
    built = build(scenario, tmp_path)
    for s in (-10.0, 0.0, 80.0, 159.9):
        assert bench_position(built, scenario, ego_lane_position(built, scenario, s)) == \
            pytest.approx(s)
    assert ego_lane_position(built, scenario, scenario.stop_line) == \
        pytest.approx(built.approach_lane_length)  # the lane ends at the stop line
    with SumoIntersection(scenario, built, 100.0, warmup_s=30.0) as intersection:
        s, seen = -10.0, []
        for k in range(200):
            intersection.on_odom(s, 8.0)
            intersection.advance(100.0 + 0.1 * k)
            if EGO_ID in sumo.vehicle.getIDList() and sumo.vehicle.getLaneID(EGO_ID) == 'W2C_0':
                seen.append((bench_position(built, scenario,
                                            sumo.vehicle.getLanePosition(EGO_ID)), s))
            s += 0.8
        assert len(seen) > 150
        # SUMO shows the ego where the bench put it at its last step: this call's position,
        # or the previous call's when SUMO was already past this call's time
        assert max(min(abs(got - given), abs(got - (given - 0.8)))
                   for got, given in seen[1:]) < 0.01


def test_spat_is_honest_and_needs_no_revision_over_ten_minutes(sumo):
    honesty = measure(SumoScenario().with_demand(1500.0), hours=10 / 60)
    assert len(honesty.ends) >= 25
    assert honesty.outside == []          # every end inside the range announced 5 s before
    assert honesty.revisions == 0
    assert all(0.0 <= x <= 6.0 + 1e-6 for x in honesty.extensions)


def test_documents_pass_the_codec_and_the_consumers_trust(tmp_path, sumo):
    scenario = SumoScenario().with_demand(900.0)
    trust = SpatTrust()
    with SumoIntersection(scenario, build(scenario, tmp_path), 100.0, ego=False) as sig:
        assert sig.record.states == [RED] and sig.record.starts[0] < 100.0  # red onset
        for k in range(1200):
            now = round(100.0 + 0.1 * k, 6)
            doc = spat_codec.decode(spat_codec.encode(sig.document(now)))
            assert trust.on_document(doc, now).accepted, trust.last_rejection
            events = doc.groups[0].events
            first = events[0]
            assert first.start <= now < first.max_end + 1e-6
            assert first.state == sig.record.state_at(now)
            for i in range(1, len(events)):  # each later event starts when the last ends
                assert start_range(events, i) == (events[i - 1].min_end,
                                                  events[i - 1].max_end)


def test_cross_traffic_actuations_are_recorded_from_the_major_detectors(tmp_path, sumo):
    scenario = SumoScenario().with_demand(1500.0)
    with SumoIntersection(scenario, build(scenario, tmp_path), 100.0, ego=False) as sig:
        sig.advance(220.0)
        hits = sig.record.actuations
    # 1500 veh/h on the major road: ~50 in two minutes, each once, in time order
    assert 25 <= len(hits) <= 90, len(hits)
    assert hits == sorted(hits) and len(set(hits)) == len(hits)
    assert 100.0 - 0.2 <= hits[0] and hits[-1] <= 220.2


def test_a_dead_simulation_is_one_clear_fault(tmp_path, sumo):
    scenario = SumoScenario()
    with SumoIntersection(scenario, build(scenario, tmp_path), 100.0, warmup_s=10.0,
                          fault_after_s=2.0) as sig:
        sig.document(101.0)
        with pytest.raises(SumoFault, match=r'^SUMO stopped [12]\.\d s after the start: '):
            sig.document(103.0)
