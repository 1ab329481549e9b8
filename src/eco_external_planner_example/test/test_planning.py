"""The example planner's core: it stops before a red line, goes on green, holds when it
stands at the line, and leaves a stop it cannot make to the bench."""
import json

from eco_external_planner_example.planning import Settings, phases, plan, state_at

RED_THEN_GREEN = json.dumps({'schema': 'eco_spat/1', 'intersection_id': 1, 'revision': 0,
                             'stamp': 0.0, 'stop_line': 160.0, 'groups': [{'id': 1, 'events': [
                                 {'state': 'red', 'start': 0.0, 'min_end': 30.0,
                                  'max_end': 36.0, 'likely_end': 30.0},
                                 {'state': 'green', 'start': 30.0, 'min_end': 80.0,
                                  'max_end': 80.0, 'likely_end': 80.0}]}]})


def test_phases_read_the_wire_document():
    events = phases(RED_THEN_GREEN)
    assert state_at(events, 10.0) == 'red' and state_at(events, 31.0) == 'green'
    assert state_at(events, 90.0) == 'unknown'


def test_it_stops_short_of_a_red_line_and_cruises_through_a_green_one():
    t, s, v, a = plan(10.0, 100.0, 10.0, phases(RED_THEN_GREEN))
    assert max(s) <= 160.0 - 0.3 + 1e-9 and v[-1] == 0.0 and min(a) >= -2.0
    t, s, v, a = plan(25.0, 100.0, 10.0, phases(RED_THEN_GREEN))  # arrives at 31 s: green
    assert max(s) > 160.0 and min(v) > 9.9


def test_it_holds_at_the_line_and_without_spat():
    t, s, v, a = plan(20.0, 159.8, 0.0, phases(RED_THEN_GREEN))
    assert set(v) == {0.0} and set(s) == {159.8}
    t, s, v, a = plan(20.0, 100.0, 10.0, None)
    assert max(s) < 160.0


def test_a_stop_it_cannot_make_is_left_to_the_bench():
    t, s, v, a = plan(10.0, 150.0, 10.0, phases(RED_THEN_GREEN), Settings())
    assert max(s) > 160.0   # 10 m at 10 m/s needs 5 m/s²: it plans on; the bench replaces it
    assert abs(t[1] - t[0] - 0.1) < 1e-9 and len(t) == 151
