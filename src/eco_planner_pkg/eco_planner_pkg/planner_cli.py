"""eco-planner: the front door for planner plugin authors.

  eco-planner list           the installed planners, their API version and parameters
  eco-planner new NAME       write a working plugin package (entry point, parameter, README,
                             test) to ./eco_planner_NAME, ready for `pip install -e`
  eco-planner check NAME     what the bench requires of a plugin, one line per check
                             (eco_planner_pkg.checks); exit 1 when one fails

docs/PLANNERS.md walks from `eco-planner new` to an R/G table.
"""
from __future__ import annotations

import argparse
import keyword
import re
import sys
from pathlib import Path

from eco_planner_pkg.plugin_api import api_label
from eco_planner_pkg.registry import GROUP, available_planners, loadable_planners

NAME_RULE = re.compile(r'^[a-z][a-z0-9_]{0,39}$')

PYPROJECT = '''[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "eco-planner-{dash}"
version = "0.1.0"
description = "The {name} planner plugin for the eco-driving test bench"
requires-python = ">=3.11"

[project.entry-points."{group}"]
{name} = "{module}.planner:{cls}"

[tool.setuptools]
packages = ["{module}"]
'''

PLANNER = '''"""The {name} planner: cruise towards v_exp, and where that would cross the stop line while
the signal view forbids it, a jerk-limited stop at the line instead.

Replace `plan()` with your own planner. What the bench checks on every plan is its plan
contract (eco_planner_pkg.contract); this planner asks the contract itself before it
returns, which is one way to never have a plan replaced.
"""
from __future__ import annotations

from eco_common.params import ParamSpec
from eco_planner_pkg.composite import bounded_stop, compose, cruise_from
from eco_planner_pkg.contract import PlanContract
from eco_planner_pkg.plugin_api import PlannerPlugin
from eco_planner_pkg.profiles import Kinematic


class {cls}(PlannerPlugin):
    name = "{name}"
    # Each parameter is a card parameter: planner.plugin_params.<name> (checked against the
    # type and range given here before anything starts).
    parameters = (
        ParamSpec("horizon", 30.0, "plan length (s)", 5.0, 120.0, read_only=True),
    )

    def configure(self, params):
        self._apply_params(params)  # self.limits (PlannerLimits) and self.params
        self.contract = PlanContract(self.limits)

    def reset(self):
        pass  # nothing is carried between calls

    def plan(self, ego, signal, now):
        horizon = float(self.params["horizon"])
        cruise = cruise_from(now, Kinematic(ego.s, ego.v, ego.a), self.limits)
        plan = compose(now, [cruise], self.limits, horizon, self.name, case="cruise",
                       t_arrival=cruise.time_at_position(self.limits.stop_line),
                       v_arrival=None, fallback=False, status="ok")
        if not self.contract.problem(plan, now, signal):
            return plan
        pieces = bounded_stop(ego, now, self.limits).pieces
        plan = compose(now, pieces, self.limits, horizon, self.name, case="stop",
                       t_arrival=None, v_arrival=0.0, fallback=False, status="ok")
        broken = self.contract.problem(plan, now, signal)
        if broken:  # e.g. no stop ends before the line: say so; the bench decides then
            plan = compose(now, pieces, self.limits, horizon, self.name, case="stop",
                           t_arrival=None, v_arrival=0.0, fallback=True,
                           status=f"fallback:{{broken}}")
        return plan
'''

TEST = '''"""The bench's own checks on this plugin: the same as `eco-planner check {name}`."""
from eco_planner_pkg.checks import check_plugin


def test_the_bench_accepts_{name}():
    results = check_plugin("{name}")
    assert all(r.ok is not False for r in results), "\\n".join(map(str, results))
'''

README = '''# {name}: a planner plugin for the eco-driving test bench

Registered under the entry-point group `{group}` as `{name}`
(`pyproject.toml`); the class is `{module}.planner.{cls}`.

    pip install --no-build-isolation -e .    # into the bench's venv (make setup)
    eco-planner check {name}                 # the bench's checks, one line each
    python -m pytest tests                   # the same checks, as a test

Then name it wherever a planner is named: a card's `planner.plugin: {name}` (its parameters
under `planner.plugin_params`), `eco-sweep --planners {name} optimization`,
`eco-campaign paper-resilience --planners {name} optimization --lockstep --repeat 5`,
`eco-replan RUN --planner {name}`. The bench's docs/PLANNERS.md has the whole walk.
'''


def _class_name(name: str) -> str:
    return ''.join(part.capitalize() for part in name.split('_') if part) + 'Planner'


def name_problem(name: str) -> str:
    """Why NAME cannot be a new plugin's name, or ''."""
    if not NAME_RULE.match(name) or keyword.iskeyword(name):
        return (f'{name!r} is not a plugin name: lower-case letters, digits and _, starting '
                'with a letter, at most 40 characters')
    if name in available_planners():
        return f'a planner named {name!r} is installed already ({available_planners()[name].value})'
    return ''


def write_package(name: str, directory: Path) -> list[Path]:
    """The plugin package's files under `directory` (which must not exist yet)."""
    module = f'eco_planner_{name}'
    fields = {'name': name, 'dash': name.replace('_', '-'), 'module': module,
              'cls': _class_name(name), 'group': GROUP}
    files = {
        directory / 'pyproject.toml': PYPROJECT,
        directory / 'README.md': README,
        directory / module / '__init__.py': '',
        directory / module / 'planner.py': PLANNER,
        directory / 'tests' / f'test_{name}.py': TEST,
    }
    directory.mkdir(parents=True)
    for path, template in files.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(template.format(**fields))
    return list(files)


def _list() -> int:
    for name, cls in loadable_planners().items():
        params = ', '.join(f'{p.name}={p.default!r}' for p in cls.parameters) or '(none)'
        print(f'{name}: {api_label(cls)}; parameters: {params}')
    return 0


def _new(name: str, directory: str | None) -> int:
    problem = name_problem(name)
    if problem:
        print(f'eco-planner new: {problem}', file=sys.stderr)
        return 2
    target = Path(directory) if directory else Path(f'eco_planner_{name}')
    if target.exists():
        print(f'eco-planner new: {target} exists already; choose another --dir',
              file=sys.stderr)
        return 2
    for path in write_package(name, target):
        print(f'wrote {path}')
    print(f'next: pip install --no-build-isolation -e {target} && eco-planner check {name}')
    return 0


def _check(name: str, count: int, seed: int) -> int:
    from eco_planner_pkg.checks import check_plugin
    results = check_plugin(name, count, seed)
    for result in results:
        print(result)
    failed = [r.name for r in results if r.ok is False]
    print(f'{name}: ' + (f'FAILED ({", ".join(failed)})' if failed else 'all checks passed'))
    return 1 if failed else 0


def main(args=None) -> int:
    from eco_planner_pkg.checks import SEED, SITUATIONS
    parser = argparse.ArgumentParser(prog='eco-planner', description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog='docs/PLANNERS.md: from a new plugin to an R/G '
                                            'table')
    sub = parser.add_subparsers(dest='command', required=True)
    sub.add_parser('list', help='the installed planners')
    new = sub.add_parser('new', help='write a working plugin package')
    new.add_argument('name')
    new.add_argument('--dir', help='where (default ./eco_planner_NAME)')
    check = sub.add_parser('check', help="the bench's checks on an installed plugin")
    check.add_argument('name')
    check.add_argument('--situations', type=int, default=SITUATIONS,
                       help=f'random situations to plan (default {SITUATIONS})')
    check.add_argument('--seed', type=int, default=SEED, help='their seed')
    opts = parser.parse_args(args)
    if opts.command == 'list':
        return _list()
    if opts.command == 'new':
        return _new(opts.name, opts.dir)
    if opts.situations < 1:
        parser.error('--situations must be at least 1')
    return _check(opts.name, opts.situations, opts.seed)


if __name__ == '__main__':
    sys.exit(main())
