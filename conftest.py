"""Workspace-wide pytest fixtures: the isolated network, the vcan gate, process hygiene."""
from __future__ import annotations

import os
import signal
import sys
import time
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


def optional_group(module: str, required_by: str, setup: str):
    """The module of an optional dependency group; `make test` installs the group and sets
    `required_by`=1, so CI fails here instead of skipping the tests that need it."""
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError:
        if os.environ.get(required_by) == '1':
            pytest.fail(f'{required_by}=1 but {module} is not importable ({setup})',
                        pytrace=False)
        pytest.skip(f'{module} is an optional group ({setup})')


@pytest.fixture(scope='session')
def etsi_asn1_dir():
    """The ETSI ASN.1 of SPATEM (make setup-etsi-asn1); skipped without it, failed under
    make test (ECO_REQUIRE_V2X_ASN1=1)."""
    from v2x_bridge.testing import ASN1_DIR, REQUIRED_BY, asn1_problem
    problem = asn1_problem()
    if problem is not None:
        if os.environ.get(REQUIRED_BY) == '1':
            pytest.fail(f'{REQUIRED_BY}=1 but {problem}', pytrace=False)
        pytest.skip(problem)
    return ASN1_DIR


@pytest.fixture(scope='session')
def etsi_spatem(etsi_asn1_dir):
    """asn1tools' SPATEM compiled from ETSI's ASN.1 source: the independent decoder."""
    from v2x_bridge.testing import compile_etsi_spatem
    return compile_etsi_spatem()


@pytest.fixture
def ros():
    """(context, executor, add): an rclpy graph of the test's own (eco_common.testing)."""
    from eco_common.testing import ros_graph
    with ros_graph() as graph:
        yield graph


@pytest.fixture
def sumo():
    """libsumo (make setup-sumo), required under make test (ECO_REQUIRE_SUMO=1)."""
    return optional_group('libsumo', 'ECO_REQUIRE_SUMO', 'make setup-sumo')


@pytest.fixture
def ray_group():
    """ray (make setup-ray), required under make test (ECO_REQUIRE_RAY=1)."""
    return optional_group('ray', 'ECO_REQUIRE_RAY', 'make setup-ray')


def _cpu_times() -> tuple[list[int], dict[int, tuple[int, str]]]:
    """The machine's /proc/stat cpu line and every process's user+system ticks."""
    with open('/proc/stat') as fh:
        machine = [int(x) for x in fh.readline().split()[1:]]
    procs = {}
    for entry in os.scandir('/proc'):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(entry.path, 'stat').read_text()
        except OSError:
            continue
        fields = stat[stat.rfind(')') + 2:].split()
        procs[int(entry.name)] = (int(fields[11]) + int(fields[12]),
                                  stat[stat.find('(') + 1:stat.rfind(')')])
    return machine, procs


_LOAD_AT_START = pytest.StashKey()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):
    if item.get_closest_marker('multiprocess') and Path('/proc/stat').exists():
        item.stash[_LOAD_AT_START] = (time.monotonic(), *_cpu_times())
    yield


def host_load_text(start) -> str:
    """How busy the host was since `start`, and who kept it busy: a full-graph test that
    failed on time names the load it ran beside (steal: the hypervisor's, which no
    priority inside the machine can win back)."""
    began, machine0, procs0 = start
    machine1, procs1 = _cpu_times()
    delta = [b - a for a, b in zip(machine0, machine1, strict=True)]
    total = sum(delta[:8]) or 1  # user nice system idle iowait irq softirq steal
    busy = total - delta[3] - delta[4]
    own = {os.getpid(), *(pid for pid, _ in _descendants(os.getpid()))}
    outside = sorted(((ticks - procs0.get(pid, (0, ''))[0], pid, name)
                      for pid, (ticks, name) in procs1.items() if pid not in own),
                     reverse=True)[:3]
    hz = os.sysconf('SC_CLK_TCK')
    seconds = time.monotonic() - began
    top = ', '.join(f'{name} (pid {pid}) {ticks / hz / seconds:.0%}'
                    for ticks, pid, name in outside if ticks > 0) or 'none'
    return (f'over {seconds:.0f} s: CPU {busy / total:.0%} busy of {os.cpu_count()} cores, '
            f'steal {delta[7] / total:.0%}; busiest processes outside this test: {top}')


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    start = item.stash.get(_LOAD_AT_START, None)
    if start is None or call.when not in ('setup', 'call'):
        return
    report = outcome.get_result()
    if report.failed:
        report.sections.append(('host load during the test', host_load_text(start)))


@pytest.fixture(autouse=True)
def _signal_handlers_restored():
    """A test that runs a bench main() in this process installs that process's signal rule
    (eco_common.shutdown ignores every signal once cleanup is done). Left in place, it makes
    this pytest deaf to Ctrl-C and hands SIG_IGN to every process forked later, which then
    outlives its SIGTERM; so each test gets the handlers back as they were."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        if handler is not None:
            signal.signal(sig, handler)


def _descendants(root: int) -> list[tuple[int, str]]:
    parents: dict[int, int] = {}
    names: dict[int, str] = {}
    for entry in os.scandir('/proc'):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(entry.path, 'stat').read_text()
            cmdline = Path(entry.path, 'cmdline').read_bytes()
        except OSError:
            continue  # gone meanwhile
        pid = int(entry.name)
        parents[pid] = int(stat.rpartition(')')[2].split()[1])
        names[pid] = cmdline.replace(b'\0', b' ').decode(errors='replace').strip()[:120]
    found, frontier = [], [root]
    while frontier:
        parent = frontier.pop()
        for pid, ppid in parents.items():
            if ppid == parent and pid != root:
                found.append((pid, names[pid]))
                frontier.append(pid)
    return found


# multiprocessing's own helpers end with this process (their pipe closes)
_OWN_HELPERS = ('multiprocessing.forkserver', 'multiprocessing.resource_tracker')


def pytest_sessionfinish(session, exitstatus):
    """No process outlives the suite: a leftover child (a hung worker, a node a failed test
    did not stop) would keep the CI job's output open, or block the interpreter's exit
    while multiprocessing joins it. Each is named on one line, then killed."""
    if not Path('/proc/self/stat').exists():
        return
    leftovers = [(pid, name) for pid, name in _descendants(os.getpid())
                 if not any(helper in name for helper in _OWN_HELPERS)]
    for pid, name in leftovers:
        sys.stderr.write(f'\nconftest: process {pid} outlived the tests, killed: {name}\n')
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
