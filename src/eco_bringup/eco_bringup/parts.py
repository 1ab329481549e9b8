"""One run's node set split across containers (or machines) that share the run directory.

eco-run stays the run's one supervisor: it resolves the card, writes every parameter file,
starts the recorder and the monitor, and judges the run as always. With
`--remote-parts dbw,planner,...` the processes of the named parts are started by an
`eco-run-part PART` agent in another container instead, from the same `node_set` and the
same parameter files, so the command lines cannot differ from a one-container run.

The two talk through files in <run_dir>/parts/ (the run directory is shared anyway: the
logs, the bag and the parameter files are there), each written atomically:

  plan.json        lead: the parts and their processes; written once the parameters are
  <proc>.start     lead: start this process now (stage 1, the ECU, starts on 'ready')
  <proc>.signal    lead: deliver this signal to the process's group (one name per line)
  <proc>.exit      agent: the process ended: its code and the tail of its log
  <part>.alive     agent: heartbeat, every HEARTBEAT_S: pid, CPU seconds per process
  lead.alive       lead: heartbeat; an agent whose lead fell silent stops its processes
  done             lead: the run is over; agents stop what still runs and exit

A part whose heartbeat stops counts as crashed (its container ended), like a child that
exited on its own, and an agent that loses its lead stops its processes in stop order, so
a tracker never commands a vehicle no supervisor watches.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from eco_common.files import atomic_write_text

from eco_bringup.node_params import BRIDGE, ECU, PLANNER, SPAT, TRACKER, V2X
from eco_bringup.nodeset import EXTERNAL, ProcessSpec

# The parts a run can be split into (the containers): each names the node-set
# processes it runs. eco-run itself keeps the recorder and the monitor. One table, used by
# the lead, the agent and compose's service names.
PARTS: dict[str, tuple[str, ...]] = {
    'dbw': (ECU, BRIDGE),        # the simulated ECU and the CAN-to-ROS bridge
    'spat': (SPAT, V2X),         # spat_sim and, with a V2X transport, the OBU bridge
    'planner': (PLANNER, EXTERNAL),
    'tracker': (TRACKER,),
}
HEARTBEAT_S = 0.5
# a heartbeat older than this: the other side is gone (a container stop, a crash, SIGKILL)
SILENCE_S = 5.0
LEAD = 'lead'
DONE = 'done'


class PartError(ValueError):
    """A part name or a plan that cannot be used; the message says why."""


def parse_parts(text: str) -> tuple[str, ...]:
    """'dbw,planner' or 'all' -> the part names, in PARTS order; unknown names are an
    error that lists the available ones."""
    names = [n.strip() for n in text.split(',') if n.strip()]
    if names == ['all']:
        return tuple(PARTS)
    unknown = [n for n in names if n not in PARTS]
    if unknown:
        raise PartError(f'unknown part {", ".join(unknown)}; the parts are '
                        f'{", ".join(PARTS)} (or all)')
    return tuple(p for p in PARTS if p in names)


def part_of(process: str) -> str | None:
    return next((part for part, names in PARTS.items() if process in names), None)


def parts_dir(run_dir: Path) -> Path:
    return Path(run_dir) / 'parts'


def write_json(path: Path, data: dict) -> None:
    atomic_write_text(path, json.dumps(data, sort_keys=True))


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # absent, or (never with atomic writes) half written


def last_written(path: Path) -> float | None:
    """When `path` was last written (wall clock), or None when it never was."""
    try:
        return path.stat().st_mtime
    except OSError:
        return None


def heartbeat_age(path: Path) -> float | None:
    """Seconds since `path` was last written, or None when it never was."""
    mtime = last_written(path)
    return None if mtime is None else time.time() - mtime


def beat(path: Path, data: dict) -> None:
    # no fsync: a heartbeat only has to reach the other side's view of the directory
    atomic_write_text(path, json.dumps({**data, 'pid': os.getpid(), 't': time.time()}),
                      sync=False)


def write_plan(run_dir: Path, remote: Iterable[str], specs: list[ProcessSpec]) -> dict:
    """The parts the agents run, with the processes this card has in each."""
    present = {s.name for s in specs}
    plan = {'parts': {part: [n for n in PARTS[part] if n in present] for part in remote}}
    parts_dir(run_dir).mkdir(parents=True, exist_ok=True)
    write_json(parts_dir(run_dir) / 'plan.json', plan)
    return plan


class RemoteProcess:
    """A process an agent runs for the lead, seen as much like a Popen as the Supervisor
    needs: poll(), wait(), and signals that travel as files."""

    pid = None

    def __init__(self, run_dir: Path, name: str, part: str):
        self.dir = parts_dir(run_dir)
        self.name = name
        self.part = part
        self.returncode: int | None = None
        self.lost = ''   # why the process counts as ended without its agent saying so

    def start(self) -> None:
        write_json(self.dir / f'{self.name}.start', {'t': time.time()})

    def send_signal(self, sig: int) -> None:
        if self.poll() is not None:
            return
        with open(self.dir / f'{self.name}.signal', 'a') as fh:
            fh.write(signal.Signals(sig).name + '\n')

    def exit_record(self) -> dict | None:
        return read_json(self.dir / f'{self.name}.exit')

    def poll(self) -> int | None:
        if self.returncode is not None:
            return self.returncode
        record = self.exit_record()
        if record is not None:
            self.returncode = int(record.get('code', -1))
            return self.returncode
        age = heartbeat_age(self.dir / f'{self.part}.alive')
        started = heartbeat_age(self.dir / f'{self.name}.start')
        # silent for SILENCE_S once it was asked to start: the agent (its container) is gone
        if started is not None and started > SILENCE_S and (age is None or age > SILENCE_S):
            self.lost = (f'the {self.part} part sent no heartbeat for '
                         f'{SILENCE_S:.0f} s' if age is not None else
                         f'no eco-run-part agent runs the {self.part} part')
            self.returncode = -int(signal.SIGKILL)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(self.name, timeout)
            time.sleep(0.05)
        return self.returncode

    def log_tail(self) -> str:
        if self.lost:
            return self.lost
        return (self.exit_record() or {}).get('tail', '')


def stop_remote(proc: RemoteProcess, steps, on_signal=None) -> int | None:
    """stop_group's escalation for a remote process: each signal travels to its agent."""
    for sig, wait in steps:
        if proc.poll() is not None:
            break
        proc.send_signal(sig)
        if on_signal is not None:
            on_signal(sig)
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            continue
    return proc.poll()


@dataclass
class LeadSide:
    """What the agent sees of the lead: its heartbeat and its end."""
    run_dir: Path

    def done(self) -> bool:
        return (parts_dir(self.run_dir) / DONE).exists()

    def silent(self) -> bool:
        age = heartbeat_age(parts_dir(self.run_dir) / f'{LEAD}.alive')
        return age is None or age > SILENCE_S


class Lead:
    """eco-run's side: the plan, its heartbeat, the agents' CPU figures and the end.

    The heartbeat comes from a thread, so a long ordered stop (each process gets its
    grace) never looks like a lead that has gone."""

    def __init__(self, run_dir: Path, remote: Iterable[str], specs: list[ProcessSpec]):
        self.run_dir = Path(run_dir)
        self.dir = parts_dir(run_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        beat(self.dir / f'{LEAD}.alive', {})  # before the plan: no agent sees a silent lead
        self._stop = threading.Event()
        self._beating = threading.Thread(target=self._beat, name='lead-heartbeat', daemon=True)
        self._beating.start()
        self.plan = write_plan(run_dir, remote, specs)
        self.names = {n for names in self.plan['parts'].values() for n in names}

    def is_remote(self, spec: ProcessSpec) -> bool:
        return spec.name in self.names

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            try:
                beat(self.dir / f'{LEAD}.alive', {})
            except OSError:
                pass  # a full disk: the agents' SILENCE_S then ends the run safely

    def remote_cpu(self) -> dict[str, float]:
        cpu: dict[str, float] = {}
        for part in self.plan['parts']:
            cpu.update((read_json(self.dir / f'{part}.alive') or {}).get('cpu_s') or {})
        return cpu

    def await_heartbeats(self, since_wall: float, timeout_s: float = SILENCE_S) -> None:
        """Wait until every part has beaten after `since_wall`, at most `timeout_s`: a part
        that died just before the verdict (its container gone, the safety layer quicker than
        SILENCE_S) then counts as lost, as a local child's exit is seen at once."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            beats = [last_written(self.dir / f'{part}.alive') for part in self.plan['parts']]
            if all(t is not None and t > since_wall for t in beats):
                return
            time.sleep(0.1)

    def finish(self) -> None:
        self._stop.set()
        write_json(self.dir / DONE, {'t': time.time()})
