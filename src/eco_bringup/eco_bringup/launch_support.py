"""What the launch file starts, without importing launch (testable on a pip-only set-up).

`prepare(card_path, overrides, run_dir)` validates and resolves the card, creates the run
directory with card.yaml and returns the same ProcessSpecs eco-run starts.
"""
from __future__ import annotations

from pathlib import Path

from eco_bringup.card import dump_card, load_card, node_set, resolve
from eco_bringup.nodeset import ProcessSpec, package_share


def default_card() -> str:
    share = package_share('eco_bringup')
    return str(share / 'config' / 'cards' / 'default.yaml') if share else 'default.yaml'


def prepare(card_path: str, overrides: list[str] | None = None,
            run_dir: str = '') -> tuple[Path, list[ProcessSpec]]:
    overrides = list(overrides or [])
    if run_dir:
        overrides.append(f'output.run_dir={run_dir}')
    card = resolve(load_card(card_path, overrides))
    path = Path(card.output.run_dir)
    path.mkdir(parents=True, exist_ok=True)
    dump_card(card, path / 'card.yaml')
    (path / 'logs').mkdir(exist_ok=True)
    return path, node_set(card, path)


def split_overrides(text: str) -> list[str]:
    """The launch argument `set:="a.b=1 c.d=x"` as override strings."""
    return [item for item in text.split() if item]
