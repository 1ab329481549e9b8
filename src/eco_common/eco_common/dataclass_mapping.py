"""Strict mapping -> dataclass conversion: the one rule for configuration tables that are a
dataclass's fields (dbw_can_bridge's EcuConfig and Disturbances build through it).

An unknown key is an error that names the known ones, so a misspelt setting is refused
instead of silently keeping its default; the dataclass itself checks the values.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import TypeVar

T = TypeVar('T')


def dataclass_from_mapping(cls: type[T], data: Mapping | None, what: str) -> T:
    """`cls(**data)` (None: all defaults); a key that is not a field of `cls` raises
    ValueError('unknown <what> keys [...]; known: [...]')."""
    data = dict(data or {})
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f'unknown {what} keys {unknown}; known: {sorted(known)}')
    return cls(**data)
