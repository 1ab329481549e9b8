"""Start, watch and stop the processes of a run.

Each child runs in its own process group (a node may spawn helpers; the whole group is
signalled) with stdout and stderr in logs/<name>.log; a child started with
`pipe_stdout` (the monitor) writes stdout into a pipe the runner reads instead, so what
it tells the runner needs no disk. Stopping follows the stop order,
SIGINT first (rclpy nodes shut down cleanly and the recorder finalises the MCAP), then
SIGTERM, then SIGKILL, each after a timeout. The recorder has the highest stop order, so
it sees the last messages of every other node.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from eco_common.process_stop import escalation, signal_group, stop_group

from eco_bringup.nodeset import ProcessSpec
from eco_bringup.parts import RemoteProcess, part_of, stop_remote

CLK_TCK = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100


@dataclass
class Child:
    spec: ProcessSpec
    proc: subprocess.Popen
    log_path: Path
    started: float
    stopping: bool = False
    stop_signal: str = ''   # the signal that finally ended it
    cpu_s: float = 0.0      # last sampled user+system CPU time of the process group

    @property
    def remote(self) -> bool:
        """Run by an eco-run-part agent (parts.py): proc is a RemoteProcess."""
        return isinstance(self.proc, RemoteProcess)


@dataclass(frozen=True)
class Crash:
    name: str
    returncode: int
    log_tail: str

    def describe(self) -> str:
        how = (f'killed by signal {signal.Signals(-self.returncode).name}'
               if self.returncode < 0 else f'exited with code {self.returncode}')
        tail = ('\n    ' + '\n    '.join(self.log_tail.splitlines())) if self.log_tail else ''
        return f'{self.name} {how}{tail}'


def tail(path: Path, lines: int = 12) -> str:
    try:
        text = path.read_text(errors='replace')
    except OSError:
        return ''
    return '\n'.join(text.splitlines()[-lines:])


def append_to_log(path: Path, data: bytes) -> None:
    """Append to a child's log; a full disk drops the line (the run goes on)."""
    from eco_common.safe_output import droppable
    try:
        with open(path, 'ab', buffering=0) as fh:
            fh.write(data)
    except OSError as err:
        if not droppable(err):
            raise


def _group_cpu_seconds(pgid: int) -> float:
    """User+system CPU of every live process in the group (children included when reaped)."""
    total = 0
    for entry in os.scandir('/proc'):
        if not entry.name.isdigit():
            continue
        try:
            with open(f'/proc/{entry.name}/stat') as fh:
                stat = fh.read()
        except OSError:
            continue
        fields = stat[stat.rfind(')') + 2:].split()
        # fields[2] is pgrp; 11..14 are utime, stime, cutime, cstime (after the comm field)
        if int(fields[2]) == pgid:
            total += sum(int(x) for x in fields[11:15])
    return total / CLK_TCK


@dataclass
class Supervisor:
    log_dir: Path
    children: list[Child] = field(default_factory=list)

    def start(self, spec: ProcessSpec, extra_env: dict | None = None,
              pipe_stdout: bool = False) -> Child:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f'{spec.name}.log'
        env = dict(os.environ)
        env.update(spec.launch_env())
        if extra_env:
            env.update(extra_env)
        log = open(log_path, 'ab', buffering=0)  # noqa: SIM115 - owned by the child
        try:
            proc = subprocess.Popen(list(spec.argv),
                                    stdout=subprocess.PIPE if pipe_stdout else log,
                                    stderr=log if pipe_stdout else subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, env=env,
                                    start_new_session=True)
        except OSError as err:
            log.close()
            raise RuntimeError(f'cannot start {spec.name} ({spec.argv[0]}): {err.strerror}; '
                               'is the workspace built and sourced '
                               '(source tools/eco_env.sh)?') from err
        log.close()  # the child holds its own descriptor
        child = Child(spec, proc, log_path, time.monotonic())
        self.children.append(child)
        return child

    def start_remote(self, spec: ProcessSpec, run_dir: Path) -> Child:
        """Ask the agent of the spec's part to start it (parts.py); the agent writes its log
        into the same logs/ directory, which the parts share."""
        proc = RemoteProcess(run_dir, spec.name, part_of(spec.name))
        proc.start()
        child = Child(spec, proc, self.log_dir / f'{spec.name}.log', time.monotonic())
        self.children.append(child)
        return child

    def crashed(self, besides: str | None = None) -> Crash | None:
        """The first child that ended on its own (any exit while the run is live is a crash),
        other than the child named `besides`: one whose end is the run's own (eco-run's
        monitor, whose exit is its verdict)."""
        for child in self.children:
            if child.stopping or child.spec.name == besides:
                continue
            code = child.proc.poll()
            if code is not None:
                text = child.proc.log_tail() if child.remote else tail(child.log_path)
                return Crash(child.spec.name, code, text)
        return None

    def sample_cpu(self, remote_cpu: dict[str, float] | None = None) -> dict[str, float]:
        """CPU seconds per child: sampled here, or as the child's agent last reported."""
        for child in self.children:
            if child.remote:
                child.cpu_s = (remote_cpu or {}).get(child.spec.name, child.cpu_s)
            elif child.proc.poll() is None:
                child.cpu_s = _group_cpu_seconds(child.proc.pid)
        return {c.spec.name: c.cpu_s for c in self.children}

    def signal(self, child: Child, sig: int) -> None:
        """Send `sig` to the child's process group (no-op once it has ended)."""
        self._signal(child, sig)

    @staticmethod
    def _signal(child: Child, sig: int) -> None:
        if child.remote:
            child.proc.send_signal(sig)
        else:
            signal_group(child.proc.pid, sig)

    def stop_one(self, child: Child, grace_s: float) -> int:
        """SIGINT, wait; SIGTERM, wait; SIGKILL. Returns the exit code."""
        child.stopping = True

        def sent(sig: int) -> None:
            child.stop_signal = signal.Signals(sig).name
        steps = escalation(grace_s, max(2.0, grace_s / 2))
        if child.remote:
            code = stop_remote(child.proc, steps, sent)
        else:
            code = stop_group(child.proc, steps, sent)
        return code if code is not None else -9

    def stop_all(self, grace_s: float, on_stop=None) -> dict[str, int]:
        """Stop in stop order (recorder last). `on_stop(name)` is called before each."""
        codes: dict[str, int] = {}
        for child in sorted(self.children, key=lambda c: c.spec.stop_order):
            if on_stop:
                on_stop(child.spec.name)
            codes[child.spec.name] = self.stop_one(child, grace_s)
        return codes

    def alive(self) -> list[str]:
        return [c.spec.name for c in self.children if c.proc.poll() is None]
