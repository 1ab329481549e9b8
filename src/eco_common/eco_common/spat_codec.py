"""The `eco_spat/1` SPaT document: typed model, strict validation and JSON codec.

Every consumer parses /spat through `decode`. It returns a SpatDocument or raises
SpatError naming the field and the reason; it never guesses a missing value.
Times are ROS time in seconds (no J2735 tenths, no minute-of-year).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

from eco_common.errors import FieldError

SCHEMA = 'eco_spat/1'
STATES = ('red', 'yellow', 'green', 'dark', 'flashing_red', 'flashing_yellow')
GO_STATES = frozenset({'green'})  # protected and permissive green are both 'green'
# A two-cycle document is ~1 KiB; 64 KiB leaves room for many groups and long horizons
# while a 10 MB document (three of them doubled the tracker's command gap) is refused
# before any parsing. Consumers take their limit from a `spat_max_bytes` parameter.
MAX_DOCUMENT_BYTES = 64 * 1024
MAX_SOURCE_CHARS = 128


class SpatError(FieldError):
    """A SPaT document failed validation."""


@dataclass(frozen=True)
class SignalEvent:
    """One phase interval. The phase ends between min_end and max_end, likely at likely_end."""
    state: str
    start: float
    min_end: float
    max_end: float
    likely_end: float

    def end(self, conservative: bool = False) -> float:
        return self.max_end if conservative else self.likely_end


@dataclass(frozen=True)
class SignalGroup:
    id: int
    events: tuple[SignalEvent, ...]

    def event_at(self, t: float, conservative: bool = False) -> SignalEvent | None:
        """The event in force at time t by the (likely or conservative) timing."""
        for ev in self.events:
            if ev.start <= t < ev.end(conservative):
                return ev
        return None

    def state_at(self, t: float, conservative: bool = False) -> str | None:
        ev = self.event_at(t, conservative)
        return ev.state if ev else None


@dataclass(frozen=True)
class SpatDocument:
    intersection_id: int
    revision: int
    stamp: float
    stop_line: float
    groups: tuple[SignalGroup, ...]
    # who produced it where that is not the bench's own simulator ('' then): the V2X bridge
    # names the message format and the roadside station ('etsi_spatem station 42'). Trust
    # (eco_common.spat_trust) takes a change of source for a second source.
    source: str = ''

    def group(self, group_id: int | None = None) -> SignalGroup:
        """The group by id; the first group when id is None."""
        if group_id is None:
            return self.groups[0]
        for g in self.groups:
            if g.id == group_id:
                return g
        raise KeyError(f'signal group {group_id} not in SPaT of intersection '
                       f'{self.intersection_id}')


def _number(obj: dict, key: str, where: str) -> float:
    if key not in obj:
        raise SpatError(f'{where}.{key}', 'missing')
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpatError(f'{where}.{key}', f'must be a number, got {type(value).__name__}')
    try:
        number = float(value)
    except OverflowError:  # a JSON integer literal beyond the float range
        raise SpatError(f'{where}.{key}', 'must be finite (integer out of range)') from None
    if not math.isfinite(number):
        raise SpatError(f'{where}.{key}', 'must be finite')
    return number


# Ids and revisions travel through JSON consumers that hold them in 64-bit integers.
_INT_MIN, _INT_MAX = -(2 ** 63), 2 ** 63 - 1


def _integer(obj: dict, key: str, where: str) -> int:
    if key not in obj:
        raise SpatError(f'{where}.{key}', 'missing')
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpatError(f'{where}.{key}', f'must be an integer, got {type(value).__name__}')
    if not _INT_MIN <= value <= _INT_MAX:
        raise SpatError(f'{where}.{key}', 'outside the signed 64-bit range')
    return value


def _event(obj, where: str) -> SignalEvent:
    if not isinstance(obj, dict):
        raise SpatError(where, 'must be an object')
    if 'state' not in obj:
        raise SpatError(f'{where}.state', 'missing')
    state = obj['state']
    if not isinstance(state, str) or state not in STATES:
        raise SpatError(f'{where}.state', f'{_short(state)} is not one of {", ".join(STATES)}')
    start = _number(obj, 'start', where)
    min_end = _number(obj, 'min_end', where)
    max_end = _number(obj, 'max_end', where)
    likely_end = _number(obj, 'likely_end', where)
    if min_end < start:
        raise SpatError(f'{where}.min_end', f'negative duration: min_end {min_end} < start {start}')
    if max_end < min_end:
        raise SpatError(f'{where}.max_end', f'max_end {max_end} < min_end {min_end}')
    if not min_end <= likely_end <= max_end:
        raise SpatError(f'{where}.likely_end',
                        f'{likely_end} is outside [min_end {min_end}, max_end {max_end}]')
    return SignalEvent(state, start, min_end, max_end, likely_end)


def _short(value, limit: int = 40) -> str:
    """repr for error messages, cut so a hostile document cannot flood the log."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # e.g. a 5000-digit int, a deeply nested list
        return f'<{type(value).__name__}>'
    return text if len(text) <= limit else text[:limit] + '...'


def _group(obj, where: str) -> SignalGroup:
    if not isinstance(obj, dict):
        raise SpatError(where, 'must be an object')
    gid = _integer(obj, 'id', where)
    raw = obj.get('events')
    if not isinstance(raw, list) or not raw:
        raise SpatError(f'{where}.events', 'must be a non-empty list')
    events = tuple(_event(e, f'{where}.events[{i}]') for i, e in enumerate(raw))
    for i in range(1, len(events)):
        prev, cur = events[i - 1], events[i]
        if cur.start <= prev.start or cur.start < prev.min_end:
            raise SpatError(f'{where}.events[{i}].start',
                            f'non-monotonic: {cur.start} does not follow the previous event '
                            f'(start {prev.start}, min_end {prev.min_end})')
    return SignalGroup(gid, events)


def from_dict(obj) -> SpatDocument:
    if not isinstance(obj, dict):
        raise SpatError('document', 'must be a JSON object')
    if 'schema' not in obj:
        raise SpatError('schema', 'missing')
    schema = obj['schema']
    if not isinstance(schema, str) or schema != SCHEMA:
        raise SpatError('schema', f'unknown schema {_short(schema)}, expected {SCHEMA!r}')
    revision = _integer(obj, 'revision', 'document')
    if revision < 0:
        raise SpatError('document.revision', 'must be non-negative')
    groups_raw = obj.get('groups')
    if not isinstance(groups_raw, list) or not groups_raw:
        raise SpatError('document.groups', 'must be a non-empty list')
    groups = tuple(_group(g, f'groups[{i}]') for i, g in enumerate(groups_raw))
    ids = [g.id for g in groups]
    if len(set(ids)) != len(ids):
        raise SpatError('document.groups', f'duplicate group ids {ids}')
    source = obj.get('source', '')
    if not isinstance(source, str) or len(source) > MAX_SOURCE_CHARS \
            or not source.isprintable():
        raise SpatError('document.source', f'must be printable text of at most '
                                           f'{MAX_SOURCE_CHARS} characters, got {_short(source)}')
    return SpatDocument(
        intersection_id=_integer(obj, 'intersection_id', 'document'),
        revision=revision,
        stamp=_number(obj, 'stamp', 'document'),
        stop_line=_number(obj, 'stop_line', 'document'),
        groups=groups,
        source=source,
    )


def validate(doc: SpatDocument) -> SpatDocument:
    """A document built in code (a V2X decoder's), held to the same eco_spat/1 rules as one
    parsed from JSON: through its dict form, so the rules stay in from_dict alone. Raises
    SpatError."""
    return from_dict(to_dict(doc))


def _reject_constant(name: str):
    raise SpatError('document', f'{name} is not allowed in SPaT')


def document_size(text: str | bytes, limit: int) -> int:
    """The UTF-8 size of the text in bytes, or a value > limit once it surely exceeds it.

    A str of n characters takes n to 4n bytes, so a long one is refused by its length
    alone and only a short one is encoded to count.
    """
    if isinstance(text, str):
        if len(text) > limit:
            return len(text)
        return len(text.encode('utf-8', 'surrogatepass')) if len(text) * 4 > limit \
            else len(text)
    return len(text)


def within_limit(text: str | bytes, max_bytes: int) -> bool:
    """The document is no larger than `max_bytes` (UTF-8): the rule `decode` applies first,
    for a consumer that has the text and its own limit (the lockstep's planner and tracker)."""
    return document_size(text, max_bytes) <= max_bytes


def decode(text: str | bytes, max_bytes: int = MAX_DOCUMENT_BYTES) -> SpatDocument:
    """Parse and validate a JSON SPaT document of at most `max_bytes` bytes (UTF-8).

    The size is checked first, on the raw text, so an oversized document costs no parsing.
    """
    if not isinstance(text, (str, bytes, bytearray)):
        raise SpatError('document', f'must be JSON text, got {type(text).__name__}')
    if not within_limit(text, max_bytes):
        raise SpatError('document', f'too large: at least {document_size(text, max_bytes)} '
                        f'bytes, the limit is {max_bytes} (spat_max_bytes)')
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except SpatError:
        raise
    except (ValueError, TypeError, RecursionError) as err:
        raise SpatError('document', f'not valid JSON: {err}') from None
    return from_dict(obj)


def to_dict(doc: SpatDocument) -> dict:
    source = {'source': doc.source} if doc.source else {}  # absent for the bench's own
    return {
        'schema': SCHEMA,
        **source,
        'intersection_id': doc.intersection_id,
        'revision': doc.revision,
        'stamp': doc.stamp,
        'stop_line': doc.stop_line,
        'groups': [{'id': g.id, 'events': [
            {'state': e.state, 'start': e.start, 'min_end': e.min_end,
             'max_end': e.max_end, 'likely_end': e.likely_end} for e in g.events]}
            for g in doc.groups],
    }


def encode(doc: SpatDocument) -> str:
    """Serialise a document; `decode(encode(doc)) == doc` exactly (repr-precise floats).

    The document is validated first, with the rules `decode` applies, so a producer can
    never publish what its consumers would reject: an invalid one raises SpatError.
    """
    try:
        obj = to_dict(doc)
    except (AttributeError, TypeError) as err:
        raise SpatError('document', f'not a SpatDocument: {err}') from None
    from_dict(obj)
    return json.dumps(obj, separators=(',', ':'), allow_nan=False)
