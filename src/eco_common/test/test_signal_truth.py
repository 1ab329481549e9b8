"""The signal as it ran (eco_common.signal_truth): the record the judge, eco-eval and J^B
read, its message on /spat/truth, and what a lying message gets."""
from __future__ import annotations

import json
import math

import pytest
from eco_common.signal_truth import (
    MAX_ACTUATIONS,
    SignalRecord,
    TruthError,
    as_document,
    decode,
    encode,
)


def test_a_message_round_trips_and_builds_the_record():
    record = SignalRecord()
    for text in (encode('red', 100.0, 100.1), encode('red', 100.0, 100.2, [100.15]),
                 encode('green', 134.8, 134.9, [134.81, 134.85])):
        assert decode(text).into(record)
    assert record.phases() == [('red', 100.0), ('green', 134.8)]
    assert record.final_until == pytest.approx(134.9)
    assert record.actuations == [100.15, 134.81, 134.85]
    assert record.state_at(120.0) == 'red' and record.state_at(200.0) == 'green'
    assert record.state_at(99.0) == ''
    assert record.green_margin(135.8) == pytest.approx(1.0)
    assert record.green_margin(130.0) == pytest.approx(-4.8)   # before the green began


def test_a_phase_that_does_not_follow_the_record_is_refused():
    record = SignalRecord()
    assert record.add('red', 100.0, 100.1)
    assert not record.add('green', 90.0, 100.2)      # older than the record: a replay
    assert not record.add('green', 100.0, 100.2)     # the same start told as another state
    assert record.phases() == [('red', 100.0)] and record.final_until == pytest.approx(100.1)


@pytest.mark.parametrize('text, why', [
    ('not json', 'not JSON'),
    (json.dumps({'schema': 'eco_signal_truth/1', 'state': 'red', 'start': 1.0,
                 'final_until': True}), "final_until 'True' is not a finite time"),
    (json.dumps({'schema': 'x'}), 'schema must be'),
    (json.dumps({'schema': 'eco_signal_truth/1', 'state': 'blue', 'start': 1.0,
                 'final_until': 2.0}), "state 'blue' is not one of"),
    (json.dumps({'schema': 'eco_signal_truth/1', 'state': 'red', 'start': math.inf,
                 'final_until': 2.0}), 'Infinity is not allowed'),
    (json.dumps({'schema': 'eco_signal_truth/1', 'state': 'red', 'start': 3.0,
                 'final_until': 2.0}), 'final_until 2.0 is before the phase start'),
    (json.dumps({'schema': 'eco_signal_truth/1', 'state': 'red', 'start': 1.0,
                 'final_until': 2.0, 'actuations': [1.5] * (MAX_ACTUATIONS + 1)}),
     'actuations must be a list'),
    (json.dumps({'schema': 'eco_signal_truth/1', 'state': 'red', 'start': 1.0,
                 'final_until': 2.0, 'actuations': ['x']}), 'actuations must be a list'),
])
def test_a_malformed_message_is_one_clear_error(text, why):
    with pytest.raises(TruthError, match=why):
        decode(text)


def test_the_record_as_one_exact_document():
    doc = as_document([('red', 100.0), ('green', 134.8)], 160.0, 101.0)
    red, green = doc.groups[0].events
    assert (red.start, red.min_end, red.max_end, red.likely_end) == (100.0, 134.8, 134.8, 134.8)
    assert green.start == 134.8 and green.max_end == 134.8 + 3600.0
    assert doc.stamp == 101.0 and doc.stop_line == 160.0
    with pytest.raises(TruthError):
        as_document([], 160.0)
