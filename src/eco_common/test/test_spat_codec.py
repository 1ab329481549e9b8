"""eco_spat/1 codec: strict validation with named fields, exact round trips, fuzzing."""
from __future__ import annotations

import copy
import json
import math

import pytest
from eco_common.spat_codec import (
    GO_STATES,
    SCHEMA,
    STATES,
    SignalEvent,
    SignalGroup,
    SpatDocument,
    SpatError,
    decode,
    encode,
    from_dict,
    to_dict,
)
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

EXAMPLE = {
    'schema': 'eco_spat/1', 'intersection_id': 1, 'revision': 0, 'stamp': 12.3,
    'stop_line': 160.0,
    'groups': [{'id': 1, 'events': [
        {'state': 'red', 'start': 0.0, 'min_end': 34.8, 'max_end': 40.8, 'likely_end': 34.8},
        {'state': 'green', 'start': 34.8, 'min_end': 89.9, 'max_end': 89.9,
         'likely_end': 89.9},
        {'state': 'yellow', 'start': 89.9, 'min_end': 93.1, 'max_end': 93.1,
         'likely_end': 93.1},
        {'state': 'red', 'start': 93.1, 'min_end': 127.9, 'max_end': 133.9,
         'likely_end': 127.9},
    ]}],
}


def example() -> dict:
    return copy.deepcopy(EXAMPLE)


def rejected(obj_or_text) -> SpatError:
    with pytest.raises(SpatError) as info:
        if isinstance(obj_or_text, (str, bytes)):
            decode(obj_or_text)
        else:
            from_dict(obj_or_text)
    return info.value


def test_example_document_decodes_to_typed_model():
    doc = decode(json.dumps(EXAMPLE))
    assert isinstance(doc, SpatDocument)
    assert doc.stamp == 12.3 and doc.stop_line == 160.0 and doc.revision == 0
    group = doc.group()
    assert isinstance(group, SignalGroup) and group.id == 1
    assert [e.state for e in group.events] == ['red', 'green', 'yellow', 'red']
    assert all(isinstance(e, SignalEvent) for e in group.events)
    assert to_dict(doc) == EXAMPLE


def test_event_lookup_likely_and_conservative():
    group = from_dict(EXAMPLE).group(1)
    assert group.state_at(34.0) == 'red'
    assert group.state_at(35.0) == 'green'
    # Conservative timing holds the red until its max_end (the actuated bound).
    assert group.state_at(35.0, conservative=True) == 'red'
    assert group.state_at(41.0, conservative=True) == 'green'
    assert group.event_at(-1.0) is None
    assert group.events[0].end() == 34.8 and group.events[0].end(conservative=True) == 40.8
    assert 'green' in GO_STATES and 'yellow' not in GO_STATES
    with pytest.raises(KeyError):
        from_dict(EXAMPLE).group(7)


@pytest.mark.parametrize('schema', ['eco_spat/2', 'ECO_SPAT/1', None, 1, ['eco_spat/1']])
def test_unknown_schema_is_rejected(schema):
    obj = example()
    obj['schema'] = schema
    assert rejected(obj).field == 'schema'


@pytest.mark.parametrize('path, field', [
    (('schema',), 'schema'),
    (('revision',), 'document.revision'),
    (('intersection_id',), 'document.intersection_id'),
    (('stamp',), 'document.stamp'),
    (('stop_line',), 'document.stop_line'),
    (('groups',), 'document.groups'),
    (('groups', 0, 'id'), 'groups[0].id'),
    (('groups', 0, 'events'), 'groups[0].events'),
    (('groups', 0, 'events', 1, 'state'), 'groups[0].events[1].state'),
    (('groups', 0, 'events', 1, 'start'), 'groups[0].events[1].start'),
    (('groups', 0, 'events', 2, 'min_end'), 'groups[0].events[2].min_end'),
    (('groups', 0, 'events', 3, 'max_end'), 'groups[0].events[3].max_end'),
    (('groups', 0, 'events', 0, 'likely_end'), 'groups[0].events[0].likely_end'),
])
def test_missing_field_is_named(path, field):
    obj = example()
    parent = obj
    for key in path[:-1]:
        parent = parent[key]
    del parent[path[-1]]
    err = rejected(obj)
    assert err.field == field
    assert err.reason in ('missing', 'must be a non-empty list')
    assert field in str(err)


def test_non_monotonic_events_are_rejected():
    obj = example()
    events = obj['groups'][0]['events']
    events[1], events[2] = events[2], events[1]
    err = rejected(obj)
    assert err.field.startswith('groups[0].events[') and 'non-monotonic' in err.reason


def test_overlapping_start_before_previous_min_end_is_rejected():
    obj = example()
    obj['groups'][0]['events'][1]['start'] = 30.0  # inside the red's guaranteed part
    err = rejected(obj)
    assert err.field == 'groups[0].events[1].start'


@pytest.mark.parametrize('literal', ['NaN', 'Infinity', '-Infinity', '1e400', '-1e999'])
def test_nan_and_inf_are_rejected(literal):
    text = json.dumps(EXAMPLE).replace('"stamp": 12.3', f'"stamp": {literal}')
    assert literal in text
    err = rejected(text)
    assert err.field in ('document', 'document.stamp')


def test_integer_literal_beyond_float_range_is_a_clean_error():
    text = json.dumps(EXAMPLE).replace('"stamp": 12.3', '"stamp": ' + '9' * 400)
    err = rejected(text)
    assert err.field == 'document.stamp' and 'finite' in err.reason


def test_negative_duration_is_rejected():
    obj = example()
    obj['groups'][0]['events'][0]['min_end'] = -1.0
    err = rejected(obj)
    assert err.field == 'groups[0].events[0].min_end' and 'negative duration' in err.reason


def test_max_end_before_min_end_is_rejected():
    obj = example()
    obj['groups'][0]['events'][0]['max_end'] = 30.0
    assert rejected(obj).field == 'groups[0].events[0].max_end'


def test_likely_end_outside_bounds_is_rejected():
    obj = example()
    obj['groups'][0]['events'][0]['likely_end'] = 41.0
    assert rejected(obj).field == 'groups[0].events[0].likely_end'


@pytest.mark.parametrize('key, value', [
    ('revision', -1), ('revision', 1.0), ('revision', True), ('intersection_id', '1'),
    ('intersection_id', 2 ** 64), ('stamp', '12.3'), ('stamp', False), ('stop_line', None),
    ('groups', []), ('groups', {}), ('groups', 'x'),
])
def test_wrong_document_values_are_rejected(key, value):
    obj = example()
    obj[key] = value
    assert key in rejected(obj).field


def test_bad_state_and_bad_group_shapes():
    obj = example()
    obj['groups'][0]['events'][0]['state'] = 'purple'
    err = rejected(obj)
    assert err.field == 'groups[0].events[0].state' and 'purple' in err.reason
    obj = example()
    obj['groups'][0]['events'][0]['state'] = ['red']  # unhashable must not crash
    assert rejected(obj).field == 'groups[0].events[0].state'
    obj = example()
    obj['groups'].append(copy.deepcopy(obj['groups'][0]))
    assert rejected(obj).field == 'document.groups'
    obj = example()
    obj['groups'][0]['events'][0] = 'red'
    assert rejected(obj).field == 'groups[0].events[0]'


@pytest.mark.parametrize('text', ['', '{', '[]', 'null', '"eco_spat/1"', b'\xff\xfe\x00',
                                  '[' * 100000])
def test_not_a_document(text):
    assert rejected(text).field == 'document'


def test_hostile_python_values_give_clean_errors():
    nested: list = []
    for _ in range(100000):
        nested = [nested]
    for value in (10 ** 5000, nested):
        obj = example()
        obj['groups'][0]['events'][0]['state'] = value
        assert rejected(obj).field == 'groups[0].events[0].state'
        obj = example()
        obj['schema'] = value
        assert rejected(obj).field == 'schema'


def test_decode_refuses_non_text():
    with pytest.raises(SpatError):
        decode(None)  # type: ignore[arg-type]


def test_unknown_extra_fields_are_tolerated():
    obj = example()
    obj['vendor'] = {'x': 1}
    obj['groups'][0]['events'][0]['confidence'] = 0.9
    assert from_dict(obj) == from_dict(EXAMPLE)


def test_encode_refuses_an_invalid_document():
    doc = from_dict(EXAMPLE)
    bad = SpatDocument(doc.intersection_id, doc.revision, math.nan, doc.stop_line, doc.groups)
    with pytest.raises(SpatError) as info:
        encode(bad)
    assert info.value.field == 'document.stamp'
    reversed_events = SignalGroup(1, tuple(reversed(doc.group().events)))
    with pytest.raises(SpatError):
        encode(SpatDocument(1, 0, 0.0, 160.0, (reversed_events,)))
    with pytest.raises(SpatError):
        encode('not a document')  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- properties

finite = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False)
duration = st.floats(min_value=0.0, max_value=1e4, allow_nan=False, allow_infinity=False)
int64 = st.integers(min_value=-(2 ** 63), max_value=2 ** 63 - 1)


@st.composite
def valid_groups(draw, gid):
    t = draw(finite)
    events = []
    for _ in range(draw(st.integers(min_value=1, max_value=8))):
        min_end = t + draw(duration)
        likely = min_end + draw(duration)
        max_end = likely + draw(duration)
        assume(math.isfinite(max_end))
        events.append(SignalEvent(draw(st.sampled_from(STATES)), t, min_end, max_end, likely))
        nxt = min_end + draw(duration)
        if nxt <= t:  # zero-length step at this magnitude: start must strictly grow
            nxt = math.nextafter(max(t, min_end), math.inf)
        t = nxt
    return SignalGroup(gid, tuple(events))


@st.composite
def valid_documents(draw):
    ids = draw(st.lists(int64, min_size=1, max_size=3, unique=True))
    groups = tuple(draw(valid_groups(gid)) for gid in ids)
    return SpatDocument(intersection_id=draw(int64),
                        revision=draw(st.integers(min_value=0, max_value=2 ** 63 - 1)),
                        stamp=draw(finite), stop_line=draw(finite), groups=groups)


@settings(max_examples=300, deadline=None, database=None)
@given(valid_documents())
def test_round_trip_is_exact(doc):
    text = encode(doc)
    back = decode(text)
    assert back == doc
    assert encode(back) == text
    assert from_dict(json.loads(text)) == doc


json_leaf = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=12))
json_values = st.recursive(
    json_leaf,
    lambda children: st.one_of(st.lists(children, max_size=5),
                               st.dictionaries(st.text(max_size=12), children, max_size=6)),
    max_leaves=30)


@settings(max_examples=400, deadline=None, database=None)
@given(st.one_of(st.text(), st.binary()))
def test_arbitrary_text_never_crashes(text):
    try:
        doc = decode(text)
    except SpatError as err:
        assert err.field and err.reason
    else:
        assert decode(encode(doc)) == doc


@settings(max_examples=400, deadline=None, database=None)
@given(json_values)
def test_arbitrary_json_values_never_crash(obj):
    try:
        doc = from_dict(obj)
    except SpatError as err:
        assert err.field and err.reason
    else:
        assert decode(encode(doc)) == doc
    try:
        text = json.dumps(obj)
    except (ValueError, TypeError):
        return
    try:
        decode(text)
    except SpatError:
        pass


def _leaf_paths(obj, prefix=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield prefix + (k,)
            yield from _leaf_paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield prefix + (i,)
            yield from _leaf_paths(v, prefix + (i,))


ALL_PATHS = list(_leaf_paths(EXAMPLE))


@settings(max_examples=500, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(ALL_PATHS), st.one_of(json_values, st.just(KeyError))),
                min_size=1, max_size=4))
def test_mutated_documents_are_rejected_or_valid(mutations):
    """Near-valid input is the dangerous kind: every mutation is refused cleanly or valid."""
    obj = example()
    for path, value in mutations:
        parent = obj
        try:
            for key in path[:-1]:
                parent = parent[key]
            if value is KeyError:
                del parent[path[-1]]
            else:
                parent[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue
    try:
        doc = from_dict(obj)
    except SpatError as err:
        assert err.field and err.reason
        return
    assert decode(encode(doc)) == doc
    for group in doc.groups:
        for prev, cur in zip(group.events, group.events[1:], strict=False):
            assert cur.start > prev.start and cur.start >= prev.min_end
        for ev in group.events:
            assert ev.start <= ev.min_end <= ev.likely_end <= ev.max_end


def test_schema_constant():
    assert SCHEMA == 'eco_spat/1'
