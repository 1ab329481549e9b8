"""The launch_pytest test of eco_test.launch.py (launch_tests/eco_test_launch.py), run in
its own pytest session inside the private network namespace.

Its own session because the launch must run in the namespace, and because launch_pytest's
plugin is loaded explicitly there: `-p launch_pytest.plugin` with plugin autoloading off.
The vendored tools' dist-info make launch_testing's and launch_testing_ros's pytest11
entry points visible too, and those Jazzy hooks no longer load under pytest 9.
launch_pytest comes from the system ROS or from .ros2-tools (eco_ros2.ros2_env); without
either the test is skipped with the reason. One whole launch run, about 45-60 s.
"""
from __future__ import annotations

import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from eco_ros2 import NO_ROS2, ros2_env

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[3]
LAUNCH_TEST = Path(__file__).resolve().parent / 'launch_tests' / 'eco_test_launch.py'
# the launch fixture's three tests and its shutdown test
LAUNCH_TESTS = 4


def launch_pytest_argv(basetemp: Path, junit: Path) -> list[str]:
    return [sys.executable, '-m', 'pytest', '-p', 'launch_pytest.plugin', '-p', 'pytest_timeout',
            str(LAUNCH_TEST), '-v', f'--basetemp={basetemp}', f'--junitxml={junit}']


@pytest.mark.timeout(480)
def test_eco_test_launch_under_launch_pytest(isolated_net, tmp_path):
    extra = ros2_env()
    if extra is None:
        pytest.skip(NO_ROS2)
    env = {**extra, 'PYTEST_DISABLE_PLUGIN_AUTOLOAD': '1'}
    probe = isolated_net.run([sys.executable, '-c', 'import launch_pytest'], env=env)
    if probe.returncode != 0:
        pytest.skip('launch_pytest is not installed with this ROS 2 (apt install '
                    f'ros-jazzy-launch-pytest): {probe.stderr.strip().splitlines()[-1:]}')
    junit = tmp_path / 'launch-pytest.xml'
    started = time.monotonic()
    result = isolated_net.run(launch_pytest_argv(tmp_path / 'session', junit), env=env,
                              timeout=450, cwd=ROOT)
    took = time.monotonic() - started
    out = result.stdout + result.stderr
    assert result.returncode == 0, out[-6000:]
    suite = ET.parse(junit).getroot().find('testsuite')
    counts = {k: int(suite.get(k)) for k in ('tests', 'failures', 'errors', 'skipped')}
    assert counts == {'tests': LAUNCH_TESTS, 'failures': 0, 'errors': 0, 'skipped': 0}, out[-6000:]
    print(f'launch_pytest session: {counts["tests"]} passed in {took:.1f} s')
