from dataclasses import dataclass

import pytest
from eco_common.dataclass_mapping import dataclass_from_mapping


@dataclass
class Table:
    gain: float = 1.0
    name: str = 'x'

    def __post_init__(self):
        if self.gain <= 0:
            raise ValueError('gain must be > 0')


def test_known_keys_build_the_dataclass_and_none_gives_the_defaults():
    assert dataclass_from_mapping(Table, {'gain': 2.0}, 'table') == Table(gain=2.0)
    assert dataclass_from_mapping(Table, None, 'table') == Table()


def test_an_unknown_key_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown table keys \['gian'\]; known: \['gain', 'name'\]"):
        dataclass_from_mapping(Table, {'gian': 2.0}, 'table')


def test_the_dataclass_still_checks_the_values():
    with pytest.raises(ValueError, match='gain must be > 0'):
        dataclass_from_mapping(Table, {'gain': 0.0}, 'table')
