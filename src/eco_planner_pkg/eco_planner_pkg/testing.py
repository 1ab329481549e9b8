"""Helpers for testing planner plugins: a plugin distribution installed into a directory.

The bench's own tests and a plugin author's use them alike: what they install is a real
distribution (a module and a .dist-info with entry_points.txt), found by the registry
through importlib.metadata exactly as an installed package would be.
"""
from __future__ import annotations

from pathlib import Path

from eco_planner_pkg.registry import GROUP


def write_plugin_distribution(directory: Path, module: str, source: str,
                              entries: dict[str, str]) -> Path:
    """`module`.py holding `source`, its planners registered under the planner group as
    {name: 'module:Class'}; put `directory` on sys.path (pytest: monkeypatch.syspath_prepend)
    to install it."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / f'{module}.py').write_text(source)
    dist = directory / f'{module}-0.0.dist-info'
    dist.mkdir(exist_ok=True)
    (dist / 'METADATA').write_text(f'Metadata-Version: 2.1\nName: {module}\nVersion: 0.0\n')
    (dist / 'entry_points.txt').write_text(
        f'[{GROUP}]\n' + ''.join(f'{name} = {target}\n' for name, target in entries.items()))
    return directory
