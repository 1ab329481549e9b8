"""Vehicles ahead from SUMO (spat_sim.sumo): a queue on the ego's own movement, the lead
in the bench's frame, its recorded truth, and SPaT unchanged by asking for it. Real SUMO
(libsumo, netconvert), no mock: the ego is mirrored in at the positions a simple
kinematic driver gives it."""
from __future__ import annotations

import math
from dataclasses import replace

import pytest
from eco_common.lead import lead_problem
from eco_common.trajectory import OdomSample
from spat_sim.sumo.intersection import (
    ENTRY_CLEARANCE_M,
    LEAD_RANGE_M,
    SumoIntersection,
    bench_position,
    bench_rear,
    network_x,
)
from spat_sim.sumo.scenario import EGO_ID, ScenarioError, SumoScenario, build
from spat_sim.sumo.source import SumoSpatSource

START = 100.0
DT = 0.1
EGO_LENGTH = 4.6   # ego_type's length in the route file
EGO_MIN_GAP = 2.5  # ego_type's minGap: SUMO's getLeader distance starts there
QUEUE = SumoScenario(seed=2).with_queue(400.0)   # a seed with vehicles ahead at the start


def _driver(s: float, lead_rear: float | None, red: bool, stop_line: float) -> float:
    """The next s of a simple driver: at most 10 m/s, 15 m behind the lead's rear, and
    1 m before the line while the ego's movement is not green."""
    target = s + 10.0 * DT
    if lead_rear is not None:
        target = min(target, lead_rear - 15.0)
    if red and s < stop_line:
        target = min(target, stop_line - 1.0)
    return max(s, target)


def _overlaps(sig: SumoIntersection, ego_s: float) -> list[str]:
    """The SUMO vehicles on the ego's lanes whose extent overlaps the ego's (bench frame)."""
    vehicle, lane = sig._sumo.vehicle, sig._sumo.lane
    found = []
    for lane_id in sig._ego_lanes:
        for vid in lane.getLastStepVehicleIDs(lane_id):
            if vid == EGO_ID:
                continue
            length = vehicle.getLength(vid)
            rear = bench_rear(sig.built, sig.scenario, vehicle.getPosition(vid)[0], length)
            if rear < ego_s and rear + length > ego_s - EGO_LENGTH:
                found.append(vid)
    return found


def test_queue_demand_is_checked_like_every_demand():
    assert SumoScenario().queue_demand == 0.0
    queue = SumoScenario().with_queue(400.0)
    assert queue.queue_demand == 400.0 and queue.demand['W-E'] == 400.0
    assert queue.major_demand == SumoScenario().major_demand   # the rest is kept
    assert SumoScenario().with_queue(0.0).queue_demand == 0.0
    cases = [(-5.0, 'scenario.signal.sumo.demand.W-E: must be >= 0, got -5.0'),
             (3601.0, 'scenario.signal.sumo.demand.W-E: 3601 veh/h is more than one vehicle '
                      'a second'),
             (math.nan, 'scenario.signal.sumo.demand.W-E: must be a finite number'),
             ('400', 'scenario.signal.sumo.demand.W-E: must be a finite number')]
    for vph, text in cases:
        with pytest.raises(ScenarioError) as info:
            SumoScenario().with_queue(vph)
        assert str(info.value).startswith(text) and '\n' not in str(info.value)


def test_the_lead_mapping_is_one_function_and_round_trips(tmp_path, sumo):
    scenario = SumoScenario()
    built = build(scenario, tmp_path)
    assert network_x(built, scenario, scenario.stop_line) == pytest.approx(built.x_stop_line)
    for s in (-40.0, -10.0, 0.0, 80.0, 159.9, 160.0, 175.0, 300.0):
        for length in (0.0, 4.6, 5.0, 18.0):
            assert bench_rear(built, scenario, network_x(built, scenario, s, length),
                              length) == pytest.approx(s)
    # on the approach lane (straight along +x, ending at the stop line) it is
    # bench_position of SUMO's lane position, less the length
    x_lane_start = built.x_stop_line - built.approach_lane_length
    for lane_pos in (5.0, 50.0, 120.0, built.approach_lane_length):
        assert bench_rear(built, scenario, x_lane_start + lane_pos, 5.0) == \
            pytest.approx(bench_position(built, scenario, lane_pos) - 5.0)


def test_a_queue_gives_a_lead_ahead_of_the_ego_as_sumo_sees_it(tmp_path, sumo):
    scenario = QUEUE
    built = build(scenario, tmp_path)
    with SumoIntersection(scenario, built, START, warmup_s=60.0) as sig:
        assert sig._ego_lanes[0] == 'W2C_0' and sig._ego_lanes[-1] == 'C2E_0'
        assert len(sig._ego_lanes) >= 3   # the junction's W-E lane in between
        s, leads, crossed_leads, on_lane, sumo_agrees = scenario.start_s, 0, 0, 0, 0
        lead = None
        for k in range(600):
            now = round(START + DT * k, 6)
            red = sig.record.state_at(now) != 'green'
            s_next = _driver(s, None if lead is None else lead.s[0], red, scenario.stop_line)
            sig.on_odom(s_next, (s_next - s) / DT)
            s = s_next
            lead = sig.lead(now)
            assert _overlaps(sig, s) == [], k
            assert sumo.simulation.getCollisions() == ()
            assert EGO_ID in sumo.vehicle.getIDList()   # in SUMO from its first step on
            if lead is None:
                continue
            leads += 1
            sample = sig.lead_record[-1]
            assert lead_problem(lead, s, now) == ''       # ahead of the ego, fresh
            assert s < lead.s[0] <= s + LEAD_RANGE_M
            assert now < lead.stamp <= now + scenario.step_s + 1e-6   # SUMO's time
            assert lead.stamp == round(sig.now(), 6)
            assert (lead.s[0], lead.v[0], lead.length, lead.stamp) == \
                (sample.s, sample.v, sample.length, sample.t)
            # a standing lead does not brake on (eco_common.lead.predict)
            assert lead.a[0] == (0.0 if sample.v <= 0 and sample.a < 0 else sample.a)
            assert lead.source == f'sumo:{sample.vehicle_id}'
            lane_id = sumo.vehicle.getLaneID(sample.vehicle_id)
            assert lane_id in sig._ego_lanes
            crossed_leads += lane_id != 'W2C_0'
            if lane_id == 'W2C_0':   # the one mapping against SUMO's lane position
                on_lane += 1
                assert sample.s == pytest.approx(bench_position(
                    built, scenario, sumo.vehicle.getLanePosition(sample.vehicle_id))
                    - sample.length, abs=1e-6)
            # and against SUMO's own leader of the ego (its distance starts at minGap)
            leader = sumo.vehicle.getLeader(EGO_ID, LEAD_RANGE_M)
            if leader and leader[0] == sample.vehicle_id:
                sumo_agrees += 1
                ego_s = bench_rear(built, scenario, sumo.vehicle.getPosition(EGO_ID)[0], 0.0)
                assert sample.s - ego_s == pytest.approx(leader[1] + EGO_MIN_GAP, abs=1e-6)
        assert leads > 100 and on_lane > 0 and crossed_leads > 0
        assert sumo_agrees >= 0.95 * leads
        record = sig.lead_record
        assert len(record) >= leads and all(r.vehicle_id != EGO_ID for r in record)
        times = [r.t for r in record]
        assert times == sorted(times) and len(set(times)) == len(times)
        assert all(r.length > 0 and r.v >= 0 for r in record)


def test_inserting_the_queue_never_overlaps_the_ego(tmp_path, sumo):
    base = SumoScenario().with_queue(900.0)
    built = build(base, tmp_path)
    behind = 0
    for seed in range(1, 7):
        scenario = replace(base, seed=seed)
        with SumoIntersection(scenario, built, START, warmup_s=60.0) as sig:
            # the entry is clear at the start: nothing inside or just ahead of the ego
            for vid in sumo.lane.getLastStepVehicleIDs('W2C_0'):
                rear = bench_rear(built, scenario, sumo.vehicle.getPosition(vid)[0],
                                  sumo.vehicle.getLength(vid))
                assert rear >= scenario.start_s + ENTRY_CLEARANCE_M
            s, lead, seen = scenario.start_s, None, set()
            for k in range(300):
                now = round(START + DT * k, 6)
                red = sig.record.state_at(now) != 'green'
                s_next = _driver(s, None if lead is None else lead.s[0], red, scenario.stop_line)
                sig.on_odom(s_next, (s_next - s) / DT)
                s = s_next
                lead = sig.lead(now)
                assert EGO_ID in sumo.vehicle.getIDList(), (seed, k)
                assert _overlaps(sig, s) == [], (seed, k)
                assert sumo.simulation.getCollisions() == (), (seed, k)
                ego_x = sumo.vehicle.getPosition(EGO_ID)[0]
                for vid in sumo.lane.getLastStepVehicleIDs('W2C_0'):
                    if vid != EGO_ID and sumo.vehicle.getPosition(vid)[0] < ego_x:
                        seen.add(vid)
            behind += len(seen)
    assert behind >= 10   # the flow went on entering behind the ego, and never into it


def test_without_demand_on_the_ego_movement_there_is_never_a_lead(tmp_path, sumo):
    scenario = SumoScenario(seed=2)
    with SumoIntersection(scenario, build(scenario, tmp_path), START, warmup_s=60.0) as sig:
        assert sig.cleared == ()
        s = scenario.start_s
        for k in range(600):
            now = round(START + DT * k, 6)
            red = sig.record.state_at(now) != 'green'
            s_next = _driver(s, None, red, scenario.stop_line)
            sig.on_odom(s_next, (s_next - s) / DT)
            s = s_next
            assert sig.lead(now) is None
        assert s > scenario.stop_line   # it drove through the junction
        assert sig.lead_record == []


def _spat_run(tmp_path, ask_for_the_lead: bool):
    """60 s of documents from SUMO, the ego driven behind the recorded lead (which exists
    whether or not anyone asks); with the lead asked for before or after each document and
    at a time SUMO has passed."""
    source = SumoSpatSource(QUEUE, START, 60.0, directory=str(tmp_path))
    try:
        docs, s, leads = [], QUEUE.start_s, 0
        for k in range(600):
            now = round(START + DT * k, 6)
            red = source.record.state_at(now) != 'green'
            truth = source.lead_record[-1] if source.lead_record else None
            current = truth is not None and truth.t == round(source.sumo.now(), 6)
            s_next = _driver(s, truth.s if current else None, red, QUEUE.stop_line)
            source.on_odom(OdomSample(now, s_next, (s_next - s) / DT))
            s = s_next
            if ask_for_the_lead and k % 2 == 0:
                leads += source.lead(now) is not None
            docs.append(source.document(now))
            if ask_for_the_lead:
                leads += source.lead(now) is not None
                leads += source.lead(now - 0.05) is not None
        return (docs, list(source.record.states), list(source.record.starts),
                list(source.record.actuations), source.sumo.steps, leads,
                list(source.lead_record))
    finally:
        source.close()


def test_asking_for_the_lead_changes_no_spat(tmp_path, sumo):
    docs, states, starts, hits, steps, _none, truth = _spat_run(tmp_path / 'a', False)
    docs_b, states_b, starts_b, hits_b, steps_b, leads, truth_b = _spat_run(tmp_path / 'b',
                                                                           True)
    assert leads > 0   # the lead was there to ask for
    assert docs_b == docs
    assert (states_b, starts_b, hits_b, steps_b) == (states, starts, hits, steps)
    assert truth_b == truth and truth   # the recorded lead is the same, asked for or not
