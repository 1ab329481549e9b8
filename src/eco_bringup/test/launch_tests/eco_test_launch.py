"""eco_test.launch.py as a launch_pytest test: one whole test of the default card.

The launch file is included the way a user's own launch file would include it
(IncludeLaunchDescription, card:= and run_dir:=) and runs to its own end: the monitor
ends it after the exit point, the processes stop in order, eco-eval writes the report.
The tests follow the monitor's events on its stdout with launch_pytest's process tools;
the shutdown test, run after launch has ended by itself with code 0, checks every
process's exit code and what the run directory holds.

Not collected by the workspace suite (its name is not test_*.py): it needs launch_pytest's
plugin and must run inside the private network namespace, so test_launch_pytest.py starts
this file in its own pytest session there. By hand (docs/packages/eco_bringup.md):

    tools/netns-run env PYTEST_DISABLE_PLUGIN_AUTOLOAD=1 python -m pytest \\
        -p launch_pytest.plugin -p pytest_timeout src/eco_bringup/test/launch_tests/eco_test_launch.py
"""
from __future__ import annotations

import asyncio
import json
from pathlib import Path

import launch_pytest
import pytest
from eco_bringup.launch_support import default_card, resolve_card
from eco_bringup.monitor import parse_event
from eco_bringup.node_params import package_share
from eco_bringup.nodeset import MONITOR, node_set
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription, RegisterEventHandler
from launch.event_handlers import OnProcessExit, OnProcessStart
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch_pytest.tools import process as process_tools

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

CARD = default_card()
LAUNCH_FILE = package_share('eco_bringup') / 'launch' / 'eco_test.launch.py'
RESOLVED = resolve_card(CARD)
LIMITS = RESOLVED.run.limits
NODES = [spec.name for spec in node_set(RESOLVED, Path(RESOLVED.output.run_dir), write=False)]
START_S = 30.0  # interpreter and rclpy imports of every node on a loaded 2-core machine


class Graph:
    """The processes the launch starts, as launch reports them: actions and exit codes."""

    def __init__(self):
        self.actions: dict = {}
        self.exit_codes: dict[str, int] = {}
        self.exit_order: list[str] = []
        self._seen: dict[str, asyncio.Event] = {}

    @staticmethod
    def _name(event) -> str:
        return event.process_name.rsplit('-', 1)[0]  # launch appends '-<counter>'

    def _event(self, name: str) -> asyncio.Event:
        return self._seen.setdefault(name, asyncio.Event())

    def on_start(self, event, _context) -> None:
        self.actions[self._name(event)] = event.action
        self._event(self._name(event)).set()

    def on_exit(self, event, _context) -> None:
        self.exit_codes[self._name(event)] = event.returncode
        self.exit_order.append(self._name(event))

    async def action(self, name: str, timeout: float):
        await asyncio.wait_for(self._event(name).wait(), timeout)
        return self.actions[name]


def events(output: str) -> list[dict]:
    return [e for e in map(parse_event, output.splitlines()) if e is not None]


def has_event(kind: str):
    return lambda output: any(e['event'] == kind for e in events(output))


@pytest.fixture(scope='module')
def graph():
    return Graph()


@pytest.fixture(scope='module')
def run_dir(tmp_path_factory):
    return tmp_path_factory.mktemp('launch-pytest') / 'run'


@launch_pytest.fixture(scope='module', auto_shutdown=False)
def whole_test(graph, run_dir):
    """The launch file included with the default card; it ends by itself (no auto shutdown)."""
    return LaunchDescription([
        RegisterEventHandler(OnProcessStart(on_start=graph.on_start)),
        RegisterEventHandler(OnProcessExit(on_exit=graph.on_exit)),
        IncludeLaunchDescription(PythonLaunchDescriptionSource(str(LAUNCH_FILE)),
                                 launch_arguments={'card': CARD,
                                                   'run_dir': str(run_dir)}.items()),
        launch_pytest.actions.ReadyToTest(),
    ])


# launch_pytest 3.4.3 (Jazzy) reads a launch fixture's scope from `_pytestfixturefunction`,
# which pytest 8.4 removed when fixtures became FixtureFunctionDefinition objects
# (ros2/launch#947, fixed upstream in #949). Give the fixture type that attribute, with
# the value pytest keeps as `_fixture_function_marker`, before the tests are collected.
if not hasattr(type(whole_test), '_pytestfixturefunction'):
    type(whole_test)._pytestfixturefunction = property(
        lambda fixture: fixture._fixture_function_marker)


async def monitor_output(graph, launch_context, kind: str, timeout: float) -> list[dict]:
    monitor = await graph.action(MONITOR, START_S)
    seen = await process_tools.wait_for_output(launch_context, monitor, has_event(kind),
                                               timeout=timeout)
    output = monitor.get_stdout()
    assert seen, f'no monitor {kind!r} event within {timeout:.0f} s; its events: ' \
                 f'{[e["event"] for e in events(output)][-10:]}'
    return events(output)


@pytest.mark.timeout(START_S + LIMITS.ready_s + 30)
@pytest.mark.launch(fixture=whole_test)
async def test_monitor_finds_the_graph_ready(graph, launch_context):
    found = await monitor_output(graph, launch_context, 'ready', START_S + LIMITS.ready_s)
    assert next(e for e in found if e['event'] == 'ready')['after_s'] <= LIMITS.ready_s
    assert graph.exit_codes == {}, f'ended before the graph was ready: {graph.exit_codes}'


@pytest.mark.timeout(LIMITS.ready_s + 30)
@pytest.mark.launch(fixture=whole_test)
async def test_the_ecu_engages_and_the_test_starts(graph, launch_context):
    await monitor_output(graph, launch_context, 'testing', LIMITS.ready_s)
    # the ECU sim is started on the monitor's `ready`, and then the whole node set runs
    assert set(graph.actions) == set(NODES), sorted(graph.actions)
    assert graph.exit_codes == {}, f'ended before the test: {graph.exit_codes}'


@pytest.mark.timeout(LIMITS.time_s + 60)
@pytest.mark.launch(fixture=whole_test)
async def test_the_monitor_ends_the_test_after_the_exit_point(graph, launch_context):
    found = await monitor_output(graph, launch_context, 'end', LIMITS.time_s + 30)
    end = next(e for e in found if e['event'] == 'end')
    assert end['outcome'] == 'PASS', end
    assert 'passed the exit point' in end['cause'], end
    assert end['stop_line_crossing_state'] == 'green', end


@pytest.mark.timeout(LIMITS.stop_s * 10 + 120)
@pytest.mark.launch(fixture=whole_test, shutdown=True)
def test_every_process_ends_cleanly_and_the_run_is_evaluated(graph, run_dir):
    """After launch has ended by itself with exit code 0 (checked by launch_pytest)."""
    assert set(graph.exit_codes) == set(graph.actions), (graph.exit_codes, graph.actions)
    assert graph.exit_codes == dict.fromkeys(graph.exit_codes, 0), graph.exit_codes
    assert graph.exit_order[0] == MONITOR and graph.exit_order[-1] == 'recorder', \
        graph.exit_order  # the monitor ends the test, the recorder stops last
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert summary['outcome'] == 'PASS', summary
    assert json.loads((run_dir / 'monitor.json').read_text())['outcome'] == 'PASS'
    assert json.loads((run_dir / 'report.json').read_text()), 'empty report.json'
    assert list(run_dir.glob('*.png')), f'no plots in {sorted(p.name for p in run_dir.iterdir())}'
    assert (run_dir / 'run.mcap').stat().st_size > 0
