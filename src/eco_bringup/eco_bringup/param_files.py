"""Generate each node's parameter file (config/*.yaml) from its ParamSpecs.

Every ROS parameter of the bench is an `eco_common.params.ParamSpec` (name, default,
description, range, read_only) in its package's code; that is the one place a default is
written. Each node's installed parameter file, src/<package>/config/<file>.yaml (what
eco-run, the launch file and `node_params(card)` start from), is generated from those specs
by this module, in the format the nodes load (`<node>: ros__parameters:`, nested by dotted
prefix) with each parameter's description and range as a comment above it:

    eco-params [--check]     # exit 1 naming every stale file and its first stale key
    eco-params --write       # regenerate the stale files (also: make params)

(`python -m eco_bringup.param_files` is the same command in a tree not yet rebuilt.)
tests/test_param_files.py runs the check and fails while a committed file differs from
what this generates. Adding a parameter is adding its ParamSpec, then `eco-params --write`.
The generator lives here because it imports every node package's spec table, and only
eco_bringup may (docs/ARCHITECTURE.md, "Package DAG"). Data files under config/ (vehicles,
the signal plan, cards, ladders) and dbw_ecu_sim's plain config (ecu_sim.yaml, not a ROS
node) are not generated.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from eco_common.params import ParamSpec

from eco_bringup.node_params import (
    BRIDGE,
    DEFAULTS,
    PLANNER,
    RECORDER,
    SPAT,
    TRACKER,
    V2X,
    flatten,
)

REGENERATE = 'eco-params --write'
SRC = Path(__file__).resolve().parents[2]   # the workspace's src/ (a symlink install links here)
WIDTH = 99
INDENT = '  '


@dataclass(frozen=True)
class SpecTable:
    """A sequence of ParamSpec in code, named 'module:attribute[.attribute]'; the node
    declares each of them as prefix + name."""
    ref: str
    prefix: str = ''

    def specs(self) -> tuple[ParamSpec, ...]:
        module, _, attrs = self.ref.partition(':')
        obj: Any = importlib.import_module(module)
        for attr in attrs.split('.'):
            obj = getattr(obj, attr)
        return tuple(obj)


@dataclass(frozen=True)
class ParamFile:
    """One node's generated parameter file."""
    key: str                        # the node_params key: DEFAULTS gives package and file
    node: str                       # the file's top-level key: the node's name
    tables: tuple[SpecTable, ...]
    note: str = ''                  # added to the header

    @property
    def path(self) -> Path:
        return SRC / DEFAULTS[self.key].package / 'config' / DEFAULTS[self.key].config

    def specs(self) -> dict[str, ParamSpec]:
        """{full parameter name: spec}, in declaration order."""
        out: dict[str, ParamSpec] = {}
        for table in self.tables:
            for spec in table.specs():
                full = table.prefix + spec.name
                if full in out:
                    raise ValueError(f'{self.node}: {full} is declared twice')
                out[full] = spec
        return out

    def render(self) -> str:
        return render(self.node, self.specs(), self.header())

    def header(self) -> str:
        sources = ', '.join(t.ref for t in self.tables)

        def wrap(text: str) -> list[str]:
            return textwrap.wrap(text, WIDTH - 2, break_on_hyphens=False)
        lines = wrap(f'GENERATED from the ParamSpecs of {self.node} ({sources}): do not edit. '
                     'To change a default, description or range, edit the spec and run')
        lines += [f'  {REGENERATE}',
                  *wrap('(`eco-params --check`, run by tests/test_param_files.py, fails while '
                        'this file is not what the specs generate).'),
                  'Above each parameter: its description; [min, max]; choices; read-only.']
        if self.note:
            lines += wrap(self.note)
        return '\n'.join('# ' + line for line in lines)


def _planner_tables() -> tuple[SpecTable, ...]:
    """The node's own table, then each planner this package ships, as '<plugin>.<name>'
    (the node declares only the chosen plugin's; the file holds every shipped one's)."""
    from eco_planner_pkg.registry import shipped_planners
    plugins = shipped_planners()
    return (SpecTable('eco_planner_pkg.parameters:NODE_PARAMS'),
            *(SpecTable(f'{plugins[name].value}.parameters', f'{name}.')
              for name in sorted(plugins)))


def param_files() -> list[ParamFile]:
    """Every generated node parameter file."""
    return [
        ParamFile(RECORDER, 'eval_recorder', (SpecTable('eval_recorder.recorder_node:PARAMS'),)),
        ParamFile(BRIDGE, 'dbw_bridge', (SpecTable('dbw_can_bridge.bridge_node:PARAMS'),)),
        ParamFile(SPAT, 'spat_sim_node', (SpecTable('spat_sim.node:PARAMS'),),
                  note='The defaults are the reference experiment of docs/METHOD.md (NGSIM '
                       'Peachtree Street): red begins at t0 (the vehicle crossing s = 0); the '
                       'actuated red extension fires once, 50 m before the stop line; the '
                       'resilience campaign sets red_extension_s to 0, 2, 4 and 6.'),
        ParamFile(PLANNER, 'eco_planner_node', _planner_tables()),
        ParamFile(TRACKER, 'eco_tracker_node', (SpecTable('eco_control_pkg.parameters:SPECS'),),
                  note='The gains are tuned for dbw_can_bridge vehicle "default" (0.05 s + '
                       '0.25 s powertrain, 0.03 s + 0.15 s brake); docs/packages/'
                       'eco_control_pkg.md gives the figures.'),
        ParamFile(V2X, 'v2x_bridge', (SpecTable('v2x_bridge.node:PARAMS'),),
                  note='Started by eco-run where the card sets scenario.v2x.transport; in a '
                       'vehicle, point the OBU forwarder at listen_address:port (docs/V2X.md).'),
    ]


# ---- rendering --------------------------------------------------------------------------

def yaml_value(value: Any) -> str:
    """`value` as one line of YAML that PyYAML (YAML 1.1) reads back as the same type and
    value: a float always has a '.' and a signed exponent (1.0e-06, not 1e-06, which is a
    string), and strings that would read as something else are quoted."""
    text = yaml.safe_dump(value, default_flow_style=True, width=float('inf'),
                          allow_unicode=True)
    text = text.removesuffix('\n...\n').removesuffix('\n')
    back = yaml.safe_load(text)
    if '\n' in text or type(back) is not type(value) or back != value:
        raise ValueError(f'{value!r} does not survive YAML as one line ({text!r})')
    return text


def _number(x: float | None, missing: str) -> str:
    return missing if x is None else repr(x)


def comment(spec: ParamSpec) -> str:
    """The parameter's description, range, choices and read-only flag."""
    parts = [spec.description.rstrip('.')]
    if spec.min is not None or spec.max is not None:
        parts.append(f'[{_number(spec.min, "-inf")}, {_number(spec.max, "inf")}]')
    if spec.choices:
        parts.append('one of: ' + ', '.join(c if c else "''" for c in spec.choices))
    if spec.read_only:
        parts.append('read-only')
    return '; '.join(parts)


def _tree(specs: dict[str, ParamSpec]) -> dict:
    """Nested by dotted prefix, in declaration order (a prefix where it first appears)."""
    root: dict = {}
    for full, spec in specs.items():
        node = root
        *parents, leaf = full.split('.')
        for part in parents:
            node = node.setdefault(part, {})
            if isinstance(node, ParamSpec):
                raise ValueError(f'{full}: {part} is a parameter and a prefix')
        if leaf in node:
            raise ValueError(f'{full}: a parameter and a prefix')
        node[leaf] = spec
    return root


def _lines(tree: dict, depth: int) -> list[str]:
    pad = INDENT * depth
    out: list[str] = []
    for key, item in tree.items():
        if isinstance(item, dict):
            out.append(f'{pad}{key}:')
            out.extend(_lines(item, depth + 1))
            continue
        out.extend(textwrap.wrap(comment(item), WIDTH, initial_indent=pad + '# ',
                                 subsequent_indent=pad + '#   ', break_on_hyphens=False))
        out.append(f'{pad}{key}: {yaml_value(item.default)}')
    return out


def render(node: str, specs: dict[str, ParamSpec], header: str = '') -> str:
    """A ROS 2 parameter file for `node`: {full name: spec} with their defaults."""
    lines = [header] if header else []
    lines += [f'{node}:', f'{INDENT}ros__parameters:', *_lines(_tree(specs), 2)]
    return '\n'.join(lines) + '\n'


# ---- check / write ----------------------------------------------------------------------

def _first_changed_line(text: str, expected: str) -> int:
    have, want = text.splitlines(), expected.splitlines()
    pairs = enumerate(zip(have, want, strict=False), 1)
    return next((i for i, (a, b) in pairs if a != b), min(len(have), len(want)) + 1)


def difference(pf: ParamFile, text: str | None = None) -> str:
    """'' when the file on disk is what the specs generate; else the first difference,
    naming the parameter when a value differs."""
    if text is None:
        text = pf.path.read_text() if pf.path.is_file() else None
    if text is None:
        return 'missing'
    expected = pf.render()
    if text == expected:
        return ''
    try:
        doc = yaml.safe_load(text)
        values = flatten(doc[pf.node]['ros__parameters'])
    except (yaml.YAMLError, KeyError, TypeError):
        return f'not a parameter file of {pf.node}'
    specs = pf.specs()
    for name, spec in specs.items():
        if name not in values:
            return f'{name} is missing'
        value = values[name]
        if type(value) is not type(spec.default) or value != spec.default:
            return f'{name} is {value!r} in the file, {spec.default!r} in its ParamSpec'
    extra = sorted(set(values) - set(specs))
    if extra:
        return f'{extra[0]} is not a declared parameter'
    return ('the values are the specs\' defaults; the comments or the layout differ from line '
            f'{_first_changed_line(text, expected)}')


def stale_message(pf: ParamFile, why: str) -> str:
    rel = pf.path.relative_to(SRC.parent)
    return (f'{rel}: not what its ParamSpecs generate ({why}); edit the spec, not the file, '
            f'then run `{REGENERATE}`')


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='eco-params', description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument('--check', action='store_true',
                      help='exit 1 naming every stale file (the default)')
    mode.add_argument('--write', action='store_true', help='rewrite every file that differs')
    args = parser.parse_args(argv)
    if not (SRC / 'eco_bringup' / 'package.xml').is_file():
        print(f'eco-params: {SRC} is not the workspace\'s src/ (build with colcon '
              '--symlink-install, or run from the source tree)', file=sys.stderr)
        return 2
    stale = 0
    for pf in param_files():
        why = difference(pf)
        if not why:
            continue
        if args.write:
            pf.path.write_text(pf.render())
            print(f'wrote {pf.path.relative_to(SRC.parent)} ({why})')
        else:
            stale += 1
            print(stale_message(pf, why), file=sys.stderr)
    return 1 if stale else 0


if __name__ == '__main__':
    sys.exit(main())
