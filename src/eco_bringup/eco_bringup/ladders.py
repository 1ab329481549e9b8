"""Disturbance ladders (config/ladders.yaml): the one definition of each named step.

A ladder is an ordered set of steps; a step is a set of card overrides (dotted paths).
Step names are unique across ladders, so a step is named by itself ('medium',
'paper-vehicle-2'); 'none' is the undisturbed card.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import yaml

from eco_bringup.schema import CardError

NONE = 'none'


def ladders_path() -> Path:
    """The source tree's file (symlink installs share it), else the installed one."""
    src = Path(__file__).resolve().parent.parent / 'config' / 'ladders.yaml'
    if src.is_file():
        return src
    from eco_bringup.node_params import package_share
    share = package_share('eco_bringup')
    return (share / 'config' / 'ladders.yaml') if share is not None else src


@lru_cache(maxsize=1)
def ladders() -> dict[str, dict[str, dict]]:
    """{ladder: {step: {card path: value}}}, in file order."""
    data = yaml.safe_load(ladders_path().read_text()) or {}
    seen: dict[str, str] = {}
    problems = []
    for ladder, steps in data.items():
        if not isinstance(steps, dict):
            problems.append(f'{ladder}: a ladder is a mapping of step names to overrides')
            continue
        for step, overrides in steps.items():
            if step in seen or step == NONE:
                problems.append(f'{ladder}.{step}: step name used twice (also in '
                                f'{seen.get(step, "the built-in none")})')
            if not isinstance(overrides, dict):
                problems.append(f'{ladder}.{step}: overrides must be a mapping')
            seen[step] = ladder
    if problems:
        raise CardError(problems, str(ladders_path()))
    return data


def steps() -> dict[str, dict]:
    """Every step by name, plus 'none'."""
    out: dict[str, dict] = {NONE: {}}
    for ladder_steps in ladders().values():
        out.update(ladder_steps)
    return out


def step(name: str) -> dict:
    """The card overrides of a step; CardError naming the known steps."""
    known = steps()
    if name not in known:
        raise CardError([f'no disturbance step {name!r} (known: {", ".join(known)}; '
                         f'{ladders_path()})'])
    return dict(known[name])
