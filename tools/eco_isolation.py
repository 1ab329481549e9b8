"""Run sets of processes inside a private, loopback-only network namespace.

One holder process owns the namespace (created with `unshare --net`); every process the
test starts joins it with `nsenter`, so they see each other and nothing else. Loopback is
up with multicast on and 224.0.0.0/4 routed to it, which is what Fast DDS discovery and
python-can's UDP multicast transport need. Where the kernel has the vcan module, a vcan0
is created inside the namespace too, so SocketCAN tests run there.
"""
from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys

import eco_shm

HOW_TO_RUN = ('network namespaces need root (or CAP_SYS_ADMIN): run the suite as root, '
              "e.g. 'sudo make test', or in a container started with --cap-add SYS_ADMIN")

_SETUP = """
set -e
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
if [ -d /sys/module/vcan ]; then
  ip link add dev vcan0 type vcan 2>/dev/null && ip link set up vcan0 || true
fi
echo ready
exec sleep infinity
"""


class IsolationUnavailable(RuntimeError):
    pass


def fresh_domain_id() -> int:
    # Fast DDS keeps its shared-memory port files in /dev/shm, which network namespaces do
    # not separate: concurrent isolated runs on one domain id collide on those files.
    return random.randint(1, 100)


def isolated_env(extra: dict | None = None, domain_id: int | None = None) -> dict:
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ECO_NETNS'] = '1'
    env['PYTHONUNBUFFERED'] = '1'
    env.pop('ROS_STATIC_PEERS', None)
    if extra:
        env.update(extra)
    return env


class IsolatedNetwork:
    """A private network namespace; start processes in it with `popen` or `run`."""

    def __init__(self):
        for tool in ('unshare', 'nsenter', 'ip'):
            if shutil.which(tool) is None:
                raise IsolationUnavailable(f'{tool} is not installed (util-linux / iproute2)')
        self._holder = subprocess.Popen(
            ['unshare', '--net', '--', 'bash', '-c', _SETUP],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self._holder.stdout.readline().strip()
        if line != 'ready':
            err = self._holder.stderr.read() if self._holder.poll() is not None else ''
            self._holder.kill()
            raise IsolationUnavailable(f'cannot create a network namespace ({err.strip()}); '
                                       + HOW_TO_RUN)
        self.netns = f'/proc/{self._holder.pid}/ns/net'
        self.domain_id = fresh_domain_id()
        self._procs: list[subprocess.Popen] = []
        self._shm_before = eco_shm.fast_dds_files()  # what close() must leave alone

    def command(self, argv: list[str]) -> list[str]:
        return ['nsenter', f'--net={self.netns}', '--', *argv]

    def popen(self, argv: list[str], env: dict | None = None, **kwargs) -> subprocess.Popen:
        """Start a process in the namespace (its own process group, for clean stops)."""
        kwargs.setdefault('start_new_session', True)
        proc = subprocess.Popen(self.command(argv), env=self.env(env), **kwargs)
        self._procs.append(proc)
        return proc

    def run(self, argv: list[str], env: dict | None = None, timeout: float = 60.0,
            **kwargs) -> subprocess.CompletedProcess:
        kwargs.setdefault('capture_output', True)
        kwargs.setdefault('text', True)
        return subprocess.run(self.command(argv), env=self.env(env), timeout=timeout,
                              **kwargs)

    def env(self, extra: dict | None = None) -> dict:
        """The environment every process of this namespace gets."""
        return isolated_env(extra, self.domain_id)

    def python(self, *args: str) -> list[str]:
        return [sys.executable, *args]

    def interfaces(self) -> list[str]:
        out = self.run(['ip', '-o', 'link', 'show']).stdout
        return [line.split(':')[1].strip().split('@')[0] for line in out.splitlines() if line]

    @staticmethod
    def stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal the process group, wait, escalate to SIGKILL; return the exit code."""
        from eco_common.process_stop import KILL_WAIT_S, stop_group
        return stop_group(proc, ((sig, timeout), (signal.SIGKILL, KILL_WAIT_S)))

    def close(self) -> list[str]:
        """Stop every process, then remove the Fast DDS shared-memory files they left
        (eco_shm: new since __init__, used by nothing alive); the names removed."""
        for proc in reversed(self._procs):
            self.stop(proc, signal.SIGTERM, timeout=5.0)
        self._holder.kill()
        self._holder.wait(5)
        return eco_shm.remove_left_behind(self._shm_before)


def record_card_run(card: str, run_dir, *overrides: str,
                    timeout: float = 240.0) -> subprocess.CompletedProcess:
    """eco-run CARD (with `--set` overrides, no evaluation) in a namespace of its own, into
    run_dir: a real recorded run for a test, whatever its outcome."""
    net = IsolatedNetwork()
    try:
        sets = [arg for override in overrides for arg in ('--set', override)]
        return net.run([sys.executable, '-m', 'eco_bringup.run_cli', str(card), *sets,
                        '--no-eval', '--run-dir', str(run_dir)], timeout=timeout)
    finally:
        net.close()


def vcan_required() -> bool:
    return os.environ.get('ECO_REQUIRE_VCAN', '') == '1'
