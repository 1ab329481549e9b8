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
