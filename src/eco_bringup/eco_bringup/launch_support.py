"""What launch/eco_test.launch.py does, kept importable without launch (pip-only set-ups).

`prepare(card_path, overrides, run_dir)` validates and resolves the card and maps it onto
every node before anything is created, then creates the run directory with card.yaml
and returns the same ProcessSpecs eco-run starts (eco-monitor among them).

`LaunchRun` is the runner side of a launch: the same protocol eco-run follows with the
monitor (eco_bringup.monitor). Stage 0 starts at once; the ECU sim starts on the
monitor's `ready`; a process that ends on its own is a crash, reported to the monitor
with SIGUSR1 (it waits for the safe stop); when the monitor ends, the processes are
stopped one by one in stop order (SIGINT, then SIGTERM and SIGKILL after the card's
stop_s), the recorder last; then `run_cli.finish_run` checks (and if needed recovers)
the bag, runs eco-eval and writes eco-run.json, exactly as eco-run does. Every process's
output also goes to <run_dir>/logs/<name>.log, so both runners leave the same files.
Only `actions_*` methods import launch.
"""
from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

from eco_bringup.card import Card, CardError, dump_card, load_card, resolve
from eco_bringup.node_params import package_share
from eco_bringup.nodeset import MONITOR, ProcessSpec, node_set


def default_card() -> str:
    share = package_share('eco_bringup')
    return str(share / 'config' / 'cards' / 'default.yaml') if share else 'default.yaml'


def resolve_card(card_path: str, overrides: list[str] | None = None,
                 run_dir: str = '') -> Card:
    """The resolved card, with every node's parameters checked; nothing is created."""
    overrides = list(overrides or [])
    if run_dir:
        overrides.append(f'output.run_dir={run_dir}')
    card = resolve(load_card(card_path, overrides))
    try:
        node_set(card, Path(card.output.run_dir), write=False)
    except CardError as err:
        raise CardError(err.problems, err.source or card_path) from None
    return card


def prepare(card_path: str, overrides: list[str] | None = None,
            run_dir: str = '') -> tuple[Path, list[ProcessSpec]]:
    card = resolve_card(card_path, overrides, run_dir)
    path = Path(card.output.run_dir)
    if path.exists() and any(path.iterdir()):
        raise CardError([f'output.run_dir: {path} exists and is not empty; a run never '
                         'overwrites another'], card_path)
    path.mkdir(parents=True, exist_ok=True)
    dump_card(card, path / 'card.yaml')
    (path / 'logs').mkdir(exist_ok=True)
    return path, node_set(card, path)


def split_overrides(text: str) -> list[str]:
    """The launch argument `set:="a.b=1 c.d=x"` as override strings."""
    return [item for item in text.split() if item]


# How long after a process ended on its own launch_support waits for launch's own shutdown
# before it names the end a crash (LaunchRun.on_exit): launch handles a terminal's SIGINT in
# its event loop, after the fastest child may already have ended.
CRASH_CONFIRM_S = 1.0


@dataclass
class _Proc:
    spec: ProcessSpec
    action: object = None
    pid: int | None = None
    returncode: int | None = None
    stopping: bool = False


@dataclass
class LaunchRun:
    card: Card
    run_dir: Path
    specs: list[ProcessSpec]
    say: object = print
    procs: dict[str, _Proc] = field(default_factory=dict)
    crash: object = None
    stopping: bool = False
    finished: bool = False
    interrupted: bool = False   # launch itself shut down (Ctrl-C) before the verdict
    t_start: float = field(default_factory=time.monotonic)
    _logs: dict = field(default_factory=dict)
    _events: object = None  # monitor.EventReader: the monitor's events and verdict
    _last_progress: float = 0.0

    def __post_init__(self):
        from eco_bringup.monitor import EventReader
        self.procs = {s.name: _Proc(s) for s in self.specs}
        self._events = EventReader()

    @classmethod
    def create(cls, card_path: str, overrides: list[str], run_dir: str) -> LaunchRun:
        path, specs = prepare(card_path, overrides, run_dir)
        return cls(load_card(path / 'card.yaml'), path, specs)

    # -- logs and monitor events ---------------------------------------------------------
    def log(self, name: str, data: bytes) -> None:
        handle = self._logs.get(name)
        if handle is None:
            handle = self._logs[name] = open(self.run_dir / 'logs' / f'{name}.log', 'ab',
                                              buffering=0)
        try:
            handle.write(data)
        except OSError as err:
            from eco_common.safe_output import droppable
            if not droppable(err):
                raise
            # a full disk: the process itself goes on (its output is dropped)

    def on_output(self, name: str, data: bytes):
        """Process output: into its log; the monitor's events (from launch's pipe, which
        needs no disk) drive the run and carry its verdict."""
        self.log(name, data)
        if name != MONITOR:
            return None
        actions = []
        for event in self._events.feed(data):
            actions.extend(self.on_event(event))
        return actions or None

    def on_event(self, event: dict) -> list:
        kind = event['event']
        if kind == 'ready':
            later = [p for p in self.procs.values() if p.spec.start_stage > 0]
            self.say(f'eco_test: graph up after {event.get("after_s", 0):.1f} s; starting '
                     + ', '.join(p.spec.name for p in later))
            return [p.action for p in later]
        if kind == 'testing':
            self.say(f'eco_test: ECU ACTIVE after {event.get("after_s", 0):.1f} s: testing')
        elif kind == 'ending':
            self.say(f'eco_test: {event.get("cause", "")}; waiting for the vehicle to stand '
                     'still')
        elif kind == 'progress' and time.monotonic() - self._last_progress >= 5.0:
            from eco_bringup.progress import progress_text
            self._last_progress = time.monotonic()
            self.say('eco_test: ' + progress_text(
                event.get('stage', '?'), event.get('elapsed', 0.0), event.get('s'),
                self.card.scenario.stop_line, event.get('phase', '?'), event.get('to_change'),
                event.get('v') or 0.0, event.get('plan', ''), event.get('ecu', '')).plain)
        return []

    # -- process events ------------------------------------------------------------------
    def on_start(self, name: str, pid: int) -> None:
        self.procs[name].pid = pid

    def on_exit(self, name: str, returncode: int, launch_shutting_down: bool = False) -> list:
        """A process ended. `launch_shutting_down`: launch's own shutdown has begun (a
        terminal Ctrl-C: launch signals every process itself), so an end before the verdict
        is the interrupt's, not a crash."""
        proc = self.procs[name]
        proc.returncode = returncode
        if launch_shutting_down and not self.stopping and not self.finished:
            self.interrupted = self.stopping = True
            self.say('eco_test: launch is shutting down (Ctrl-C): the processes stop')
        if name == MONITOR:
            self.say(f'eco_test: monitor ended ({returncode}); stopping in order')
            self.stopping = True
            return self._stop_next()
        if self.stopping or proc.stopping:
            return self._stop_next()
        # ended on its own while the test runs: a crash, unless launch's own shutdown comes
        # within CRASH_CONFIRM_S (a terminal Ctrl-C reaches the process and launch at once,
        # and its end can be seen before launch's shutdown has begun: the ECU sim, which
        # ends within milliseconds, was named a crash in a full suite run)
        return self.actions_confirm_crash(name, returncode)

    def confirm_crash(self, name: str, returncode: int, launch_shutting_down: bool) -> None:
        """CRASH_CONFIRM_S after a process ended on its own: a crash if launch is not
        shutting down and no stop or verdict came meanwhile."""
        if launch_shutting_down or self.stopping or self.finished or self.crash is not None:
            return
        from eco_bringup.supervisor import Crash, tail
        self.crash = Crash(name, returncode, tail(self.run_dir / 'logs' / f'{name}.log'))
        self.say(f'eco_test: node crash: {self.crash.describe()}')
        self._signal(self.procs[MONITOR], signal.SIGUSR1)

    @staticmethod
    def _signal(proc: _Proc, sig: int) -> None:
        if proc.pid is not None and proc.returncode is None:
            try:
                os.kill(proc.pid, sig)
            except ProcessLookupError:
                pass

    def _stop_next(self) -> list:
        for proc in sorted(self.procs.values(), key=lambda p: p.spec.stop_order):
            if proc.pid is None or proc.returncode is not None:
                continue  # never started, or already ended
            if proc.stopping:
                return []  # waiting for it to end
            proc.stopping = True
            self.say(f'stopping {proc.spec.name}')
            self._signal(proc, signal.SIGINT)
            return self.actions_escalate(proc)
        return self.actions_finish()

    # -- the end ------------------------------------------------------------------------
    def finish(self) -> int:
        """Bag, eco-eval and eco-run.json as eco-run does them; the exit code."""
        from eco_bringup.outcome import Exit
        from eco_bringup.run_cli import RunResult, finish_run, outcome_from, verdict_text
        self.finished = True
        monitor = self._events.verdict or {}
        outcome = outcome_from(monitor, self.crash, self.interrupted,
                               self.procs[MONITOR].returncode)
        result = RunResult(outcome, self.run_dir)
        result.apply_monitor(monitor)
        result.timings.update(monitor.get('timings_s') or {})
        result.timings['total_s'] = round(time.monotonic() - self.t_start, 2)
        result.stop_codes = {name: p.returncode for name, p in self.procs.items()
                             if p.returncode is not None and name != MONITOR}
        outcome = finish_run(self.card, self.run_dir, result, say=self.say)
        for note in result.notes:
            self.say(f'  note: {note}')
        self.say(f'eco_test: {verdict_text(outcome, result.drive)}: '
                 f'{outcome.cause.splitlines()[0]}\n'
                 f'  run directory: {self.run_dir}')
        for handle in self._logs.values():
            handle.close()
        return int(outcome.code) if outcome.code != Exit.PASS else 0

    # -- launch actions (launch is imported only here) -----------------------------------
    def actions_escalate(self, proc: _Proc) -> list:
        from launch.actions import OpaqueFunction, TimerAction
        stop_s = self.card.run.limits.stop_s

        def escalate(sig):
            def run(_context):
                self._signal(proc, sig)
                return []
            return run
        return [TimerAction(period=stop_s, actions=[OpaqueFunction(
                    function=escalate(signal.SIGTERM))]),
                TimerAction(period=stop_s + max(2.0, stop_s / 2), actions=[OpaqueFunction(
                    function=escalate(signal.SIGKILL))])]

    def actions_confirm_crash(self, name: str, returncode: int) -> list:
        from launch.actions import OpaqueFunction, TimerAction

        def confirm(context):
            self.confirm_crash(name, returncode, context.is_shutdown)
            return []
        # a TimerAction ends with launch's shutdown: then the end was the interrupt's
        return [TimerAction(period=CRASH_CONFIRM_S, actions=[OpaqueFunction(function=confirm)])]

    def actions_finish(self) -> list:
        from launch.actions import EmitEvent, OpaqueFunction
        from launch.events import Shutdown

        def run(_context):
            if self.finished:
                return []
            code = self.finish()
            if code:
                # launch's only way to a non-zero exit: an error in an action
                raise RuntimeError(f'eco_test failed with eco-run exit code {code} '
                                   f'(see {self.run_dir / "eco-run.json"})')
            return [EmitEvent(event=Shutdown(reason='eco_test finished'))]
        return [OpaqueFunction(function=run)]

    def actions(self) -> list:
        """Every process (stage 0 at once, the ECU on `ready`) and its event handlers."""
        from launch.actions import ExecuteProcess, RegisterEventHandler
        from launch.event_handlers import OnProcessExit, OnProcessIO, OnProcessStart
        stop_s = self.card.run.limits.stop_s
        actions = []
        for proc in self.procs.values():
            name = proc.spec.name
            proc.action = ExecuteProcess(
                cmd=list(proc.spec.argv), name=name,
                additional_env=proc.spec.launch_env(),
                output='log' if name == MONITOR else 'screen',
                # the monitor's events stay readable to launch tests (launch_pytest's
                # wait_for_output reads ExecuteProcess.get_stdout())
                cached_output=name == MONITOR,
                # only reached when launch itself shuts down (Ctrl-C): the ordered stop
                # signals and escalates on its own
                sigterm_timeout=str(stop_s), sigkill_timeout=str(stop_s + 5))
            actions += [
                RegisterEventHandler(OnProcessIO(
                    target_action=proc.action,
                    on_stdout=lambda ev, n=name: self.on_output(n, ev.text),
                    on_stderr=lambda ev, n=name: self.on_output(n, ev.text))),
                RegisterEventHandler(OnProcessStart(
                    target_action=proc.action,
                    on_start=lambda ev, _ctx, n=name: self.on_start(n, ev.pid))),
                RegisterEventHandler(OnProcessExit(
                    target_action=proc.action,
                    on_exit=lambda ev, ctx, n=name: self.on_exit(n, ev.returncode,
                                                                 ctx.is_shutdown))),
            ]
        actions += [p.action for p in self.procs.values() if p.spec.start_stage == 0]
        return actions
