"""Workspace-wide pytest fixtures: the isolated network and the vcan gate."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / 'tools'))

from eco_isolation import IsolatedNetwork, IsolationUnavailable, vcan_required  # noqa: E402


@pytest.fixture
def isolated_net():
    """A private loopback-only network namespace. Fails, never skips, when unavailable."""
    try:
        net = IsolatedNetwork()
    except IsolationUnavailable as err:
        pytest.fail(str(err), pytrace=False)
    try:
        yield net
    finally:
        net.close()


def _vcan_gate(present: bool):
    if present:
        return
    reason = ('no SocketCAN vcan0 here (this kernel has no vcan module); create one with '
              "'modprobe vcan' to run this test")
    if vcan_required():
        pytest.fail('ECO_REQUIRE_VCAN=1 but ' + reason, pytrace=False)
    pytest.skip(reason)


@pytest.fixture
def vcan_net(isolated_net):
    """The isolated namespace, which must also have vcan0 (skip or fail per ECO_REQUIRE_VCAN)."""
    _vcan_gate('vcan0' in isolated_net.interfaces())
    return isolated_net


# A real-time full graph on a shared 2-core host: the one failure the host causes by itself
# is a control-path process not scheduled for more than the ECU's 100 ms command timeout
# (its log says "the process was not scheduled", the ECU answers with reason TIMEOUT). A
# multi-process test that fails that way, and only that way, is run once more; pytest
# reports the rerun (R), so the miss is seen, and a second miss fails the test. Every other
# failure fails at once. Measured: 5 of ~25 full-graph runs under heavy load from other
# jobs' real-time soaks, 1 of ~25 on a quiet host (docs/DEVELOPING.md).
ECU_DEADLINE_MISSED = [r'reason TIMEOUT', r'the process was not scheduled']


def pytest_collection_modifyitems(config, items):
    if not config.pluginmanager.hasplugin('rerunfailures'):
        return  # e.g. the launch_pytest session, which loads its plugins explicitly
    for item in items:
        if item.get_closest_marker('multiprocess') and not item.get_closest_marker('flaky'):
            item.add_marker(pytest.mark.flaky(reruns=1, only_rerun=ECU_DEADLINE_MISSED))

