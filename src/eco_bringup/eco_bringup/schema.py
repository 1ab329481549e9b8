"""A small typed-schema loader: nested dataclasses described by field metadata.

Each field carries its unit, range, choices and a one-line description, so the same
table validates a card, fills its defaults and renders the schema documentation.
Validation collects every problem with its key path (`scenario.signal.red_s`) before
failing, so one edit cycle fixes them all.
"""
from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import MISSING, dataclass, field
from typing import Any


class CardError(ValueError):
    """A card is invalid. `problems` lists 'key.path: reason' strings."""

    def __init__(self, problems: list[str], source: str = ''):
        self.problems = list(problems)
        self.source = source
        head = f'invalid test card {source}' if source else 'invalid test card'
        super().__init__(head + ':\n  - ' + '\n  - '.join(self.problems))


def spec(default: Any = MISSING, *, doc: str, unit: str = '', min: float | None = None,
         max: float | None = None, choices: tuple[str, ...] | None = None,
         default_factory: Any = MISSING):
    """A dataclass field with the metadata the loader and the docs use."""
    meta = {'doc': doc, 'unit': unit, 'min': min, 'max': max, 'choices': choices}
    if default_factory is not MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


def _is_dataclass_type(tp) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _type_name(value) -> str:
    return type(value).__name__


def _check_scalar(tp, value, path: str, meta: dict, problems: list[str]):
    """Return the converted value, or None after recording a problem."""
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f'{path}: must be a number, got {_type_name(value)} {value!r}')
            return None
        value = float(value)
        if not math.isfinite(value):
            problems.append(f'{path}: must be finite, got {value}')
            return None
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            problems.append(f'{path}: must be an integer, got {_type_name(value)} {value!r}')
            return None
    elif tp is bool:
        if not isinstance(value, bool):
            problems.append(f'{path}: must be true or false, got {_type_name(value)} {value!r}')
            return None
    elif tp is str:
        if not isinstance(value, str):
            problems.append(f'{path}: must be a string, got {_type_name(value)} {value!r}')
            return None
    unit = f' {meta["unit"]}' if meta.get('unit') else ''
    if meta.get('min') is not None and value < meta['min']:
        problems.append(f'{path}: {value}{unit} is below the minimum {meta["min"]}{unit}')
        return None
    if meta.get('max') is not None and value > meta['max']:
        problems.append(f'{path}: {value}{unit} is above the maximum {meta["max"]}{unit}')
        return None
    if meta.get('choices') and value not in meta['choices']:
        problems.append(f'{path}: {value!r} is not one of {", ".join(meta["choices"])}')
        return None
    return value


def _check_params(value, path: str, problems: list[str]):
    """A free parameter table: str keys, scalar or list-of-scalar values (ROS types)."""
    if not isinstance(value, dict):
        problems.append(f'{path}: must be a mapping of parameter names to values')
        return None
    ok = True
    for key, item in value.items():
        if not isinstance(key, str) or not key:
            problems.append(f'{path}: parameter name {key!r} must be a non-empty string')
            ok = False
            continue
        scalars = (bool, int, float, str)
        if isinstance(item, float) and not math.isfinite(item):
            problems.append(f'{path}.{key}: must be finite, got {item}')
            ok = False
        elif isinstance(item, list):
            if not all(isinstance(x, scalars) for x in item):
                problems.append(f'{path}.{key}: a list parameter holds only scalars')
                ok = False
        elif not isinstance(item, scalars):
            problems.append(f'{path}.{key}: ROS parameters are scalars or lists, '
                            f'got {_type_name(item)}')
            ok = False
    return dict(value) if ok else None


def _check_tables(value, path: str, problems: list[str]):
    """Named free parameter tables ({name: {parameter: value}}), each as _check_params."""
    if not isinstance(value, dict):
        problems.append(f'{path}: must be a mapping of names to parameter tables')
        return None
    tables = {key: _check_params(item, _join(path, str(key)), problems)
              for key, item in value.items()}
    return None if any(t is None for t in tables.values()) else tables


def build(cls, data, path: str, problems: list[str]):
    """Build dataclass `cls` from a mapping, recording problems instead of raising."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        problems.append(f'{path or "card"}: must be a mapping, got {_type_name(data)}')
        return None
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            known = ', '.join(fields)
            problems.append(f'{_join(path, key)}: unknown key (known keys: {known})')
    kwargs = {}
    failed = False
    for name, fld in fields.items():
        tp = hints[name]
        sub = _join(path, name)
        if name not in data:
            if fld.default is MISSING and fld.default_factory is MISSING:
                problems.append(f'{sub}: missing (required)')
                failed = True
            continue
        value = data[name]
        if _is_dataclass_type(tp):
            built = build(tp, value, sub, problems)
        elif typing.get_origin(tp) is dict and \
                typing.get_origin(typing.get_args(tp)[1]) is dict:
            built = _check_tables(value, sub, problems)
        elif typing.get_origin(tp) is dict:
            built = _check_params(value, sub, problems)
        else:
            built = _check_scalar(tp, value, sub, fld.metadata, problems)
        if built is None:
            failed = True
        else:
            kwargs[name] = built
    if failed:
        return None
    return cls(**kwargs)


def _join(path: str, key: str) -> str:
    return f'{path}.{key}' if path else str(key)


def to_dict(obj) -> dict:
    """Plain nested dict of a schema dataclass (for YAML)."""
    out = {}
    for fld in dataclasses.fields(obj):
        value = getattr(obj, fld.name)
        out[fld.name] = to_dict(value) if dataclasses.is_dataclass(value) else (
            dict(value) if isinstance(value, dict) else value)
    return out


@dataclass(frozen=True)
class FieldDoc:
    path: str
    type: str
    default: Any
    unit: str
    doc: str
    constraint: str


def describe(cls, path: str = '') -> list[FieldDoc]:
    """Every leaf field of the schema, for the documentation table and `--schema`."""
    rows: list[FieldDoc] = []
    hints = typing.get_type_hints(cls)
    for fld in dataclasses.fields(cls):
        tp = hints[fld.name]
        sub = _join(path, fld.name)
        if _is_dataclass_type(tp):
            rows.extend(describe(tp, sub))
            continue
        meta = fld.metadata
        if fld.default is not MISSING:
            default = fld.default
        elif fld.default_factory is not MISSING:
            default = fld.default_factory()
        else:
            default = '(required)'
        parts = []
        if meta.get('min') is not None:
            parts.append(f'≥ {meta["min"]}')
        if meta.get('max') is not None:
            parts.append(f'≤ {meta["max"]}')
        if meta.get('choices'):
            parts.append(' \\| '.join(meta['choices']))
        type_name = 'params' if typing.get_origin(tp) is dict else tp.__name__
        rows.append(FieldDoc(sub, type_name, default, meta.get('unit', ''),
                             meta.get('doc', ''), ', '.join(parts)))
    return rows


def set_path(data: dict, dotted: str, value, schema=None) -> None:
    """Set `a.b.c` in a nested dict, creating mappings as needed (for overrides).

    With `schema` (the root dataclass, e.g. Card), a free parameter table takes the rest of
    the path as one parameter name: `planner.params.continuity.enabled` sets the parameter
    'continuity.enabled' of planner.params. This is the only set_path of the bench.
    """
    keys = dotted.split('.')
    cur = data
    tp = schema
    for i, key in enumerate(keys[:-1]):
        sub = typing.get_type_hints(tp).get(key) if tp is not None else None
        nxt = cur.get(key)
        if nxt is None:
            nxt = cur[key] = {}
        if not isinstance(nxt, dict):
            raise CardError([f'{dotted}: cannot set below {key}, which is not a mapping'])
        if sub is not None and typing.get_origin(sub) is dict:
            nxt['.'.join(keys[i + 1:])] = value
            return
        tp = sub if _is_dataclass_type(sub) else None
        cur = nxt
    cur[keys[-1]] = value


def deep_merge(base: dict, over: dict) -> dict:
    """`over` merged into a copy of `base`; mappings merge, everything else replaces."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out
