"""Helpers for tests of cards (the bench's own and a plugin author's): the shipped default
card resolved with overrides into a temporary runs directory, or the problems it raises.

CAN runs over python-can's udp_multicast in these tests (the card is resolved, nothing
starts), so they hold on a machine without SocketCAN.
"""
from __future__ import annotations

from pathlib import Path

from eco_bringup.card import CardError, load_card, resolve
from eco_bringup.launch_support import default_card as default_card_path

DEFAULT_CARD = Path(default_card_path())
TEST_ENV = {'ECO_CAN_INTERFACE': 'udp_multicast'}


def default_card(tmp_path: Path, *overrides: str):
    """The default card with `key=value` overrides, resolved; runs go under tmp_path."""
    return resolve(load_card(DEFAULT_CARD, list(overrides)),
                   env={**TEST_ENV, 'ECO_RUNS_DIR': str(Path(tmp_path) / 'runs')})


def card_problems(tmp_path: Path, *overrides: str) -> list[str]:
    """The problems the default card with these overrides is refused with (AssertionError
    when it is accepted)."""
    try:
        default_card(tmp_path, *overrides)
    except CardError as err:
        return err.problems
    raise AssertionError(f'the card with {list(overrides)} was accepted')


def run_tail(run_dir: Path, text: str, lines: int = 8) -> str:
    """A failed run's story for an assertion message: the end of its output, then the last
    lines of each process log of the run directory."""
    logs_dir = Path(run_dir) / 'logs'
    logs = [f'--- {log.name}\n' + '\n'.join(log.read_text(errors='replace').splitlines()[-lines:])
            for log in (sorted(logs_dir.glob('*.log')) if logs_dir.is_dir() else [])]
    return text[-4000:] + '\n' + '\n'.join(logs)
