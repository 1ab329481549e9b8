"""eco-run CARD: one bench run through the full graph, from card to report.

Lifecycle: validate and resolve the card and map it onto every node (errors before
anything is created), check the free space, create the run directory, start the node set
(recorder first, eco-monitor beside it), start the ECU sim when the monitor says the
graph is ready, follow the monitor's events and verdict on its stdout pipe (t0, red-light
check on every odometry sample, exit point or time limit; after a fault or a crash it
waits for the safe stop; a pipe, so a full run directory cannot silence it),
stop the processes in order (recorder last, so the MCAP is finalised), check the bag
(recovering it when the recorder died), run eco-eval and print the table. The exit code
names the cause of failure (see outcome.Exit); a disk that filled up during the run gives
DISK_FULL with the drive's own outcome named beside it. `finish_run` is shared with the
launch file, so both leave the same files.
"""
from __future__ import annotations

import argparse
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from eco_common.files import describe_os_error

from eco_bringup.card import Card, CardError, dump_card, load_card, resolve
from eco_bringup.nodeset import node_set
from eco_bringup.outcome import Exit, Outcome

REQUIRED_TOPICS = ('/vehicle/odom', '/spat', '/planning/trajectory', '/control/status',
                   '/dbw/status')
# where eco-run's file operations happen, for describe_os_error's text
IN_RUN_DIR = 'in the run directory'


def network_refusal(interface: str, env, allow_network: bool) -> str | None:
    """Why the run must not start on this network, or None."""
    if allow_network or env.get('ECO_NETNS') == '1':
        return None
    if interface == 'udp_multicast':
        return ('refusing to run: the CAN transport is udp_multicast and this is not an '
                'isolated network namespace. CAN frames would go out as UDP multicast and DDS '
                'discovery could reach other hosts, so another bench on the same network '
                'would receive this run\'s throttle and brake commands. Run it isolated: '
                '`tools/netns-run eco-run CARD` (or `make demo`), use SocketCAN (vcan0), or '
                'pass --allow-network if this host is alone on its network.')
    return None


@dataclass
class RunResult:
    outcome: Outcome
    run_dir: Path
    # the monitor's verdict on the drive (or the crash), before the bag and report checks
    drive: Outcome | None = None
    notes: list[str] = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    cpu_s: dict = field(default_factory=dict)
    t0: float | None = None
    crossing_time: float | None = None
    crossing_state: str = ''
    crossing_margin_s: float | None = None
    dbw: dict = field(default_factory=dict)
    stop_codes: dict = field(default_factory=dict)
    envelope: dict = field(default_factory=dict)   # v_peak, v_max, v_over and the counts

    def apply_monitor(self, monitor: dict) -> None:
        """The lifecycle facts the monitor judged (its verdict, what monitor.json holds)."""
        self.t0 = monitor.get('t0')
        self.crossing_time = monitor.get('stop_line_crossing_time')
        self.crossing_state = monitor.get('stop_line_crossing_state') or ''
        self.crossing_margin_s = monitor.get('stop_line_crossing_after_green_onset_s')
        self.dbw = dict(monitor.get('dbw_status_at_end') or {})
        self.envelope = dict(monitor.get('envelope') or {})
        if self.envelope.get('dilemma_entries'):
            # its own outcome beside the verdict: the vehicle could no longer stop on red
            self.notes.append(f"the tracker's stop-line guard met the dilemma zone "
                              f"{self.envelope['dilemma_entries']} time(s): the vehicle could "
                              'not stop before the line on red and went on')
        if self.envelope.get('v_over'):
            self.notes.append(f"measured speed {self.envelope['v_peak']:.2f} m/s, "
                              f"{self.envelope['v_over']:.2f} m/s above v_max "
                              f"{self.envelope['v_max']:.2f} (sensor noise included)")


class Interrupt:
    """Ctrl-C/SIGTERM: the first stops in order, later ones are ignored (bounded)."""

    def __init__(self, name: str = 'eco-run'):
        from eco_common.shutdown import ShutdownGuard
        # the bound: the monitor's end, the ordered stop of every process, eco-eval
        self.guard = ShutdownGuard(name, deadline_s=0, raise_first=False)

    def __call__(self, signum, frame):
        self.guard(signum, frame)

    @property
    def count(self) -> int:
        return self.guard.count

    @property
    def requested(self) -> bool:
        return self.guard.requested


class MonitorPipe:
    """The monitor's stdout pipe: its events and verdict for eco-run, a copy for its log.

    A pipe needs no disk. eco-run used to read the events back from logs/monitor.log; with
    the run directory's disk full that log stopped growing, the live progress stopped and
    the verdict never arrived. The copy into logs/monitor.log is dropped as far as the disk
    refuses it.
    """

    def __init__(self, proc: subprocess.Popen, log_path: Path):
        from eco_bringup.monitor import EventReader
        self.stream = proc.stdout
        os.set_blocking(self.stream.fileno(), False)
        self.log_path = log_path
        self.reader = EventReader()
        self.closed = False

    @property
    def verdict(self) -> dict:
        return self.reader.verdict or {}

    def poll(self) -> list[dict]:
        from eco_bringup.supervisor import append_to_log
        chunks = []
        while not self.closed:
            try:
                data = os.read(self.stream.fileno(), 65536)
            except BlockingIOError:
                break
            if not data:
                self.closed = True
            chunks.append(data)
        data = b''.join(chunks)
        if not data:
            return []
        append_to_log(self.log_path, data)
        return self.reader.feed(data)

    def drain(self, timeout_s: float = 2.0) -> list[dict]:
        """After the monitor ended: what it wrote last (its verdict), up to EOF."""
        deadline = time.monotonic() + timeout_s
        events = []
        while True:
            events += self.poll()
            if self.closed or time.monotonic() > deadline:
                return events
            time.sleep(0.01)

    def close(self) -> None:
        self.stream.close()


def outcome_from(monitor: dict, crash, interrupted: bool, monitor_code: int | None) -> Outcome:
    """The run's outcome: a crash the runner saw, else the monitor's verdict."""
    if crash is not None:
        return Outcome(Exit.NODE_CRASH, f'node crash: {crash.describe()}')
    if monitor.get('outcome') in Exit.__members__:
        return Outcome(Exit[monitor['outcome']], monitor.get('cause', ''))
    if interrupted:
        return Outcome(Exit.INTERRUPTED, 'interrupted')
    return Outcome(Exit.ERROR, f'the monitor ended without a verdict (exit {monitor_code}); '
                   'see logs/monitor.log')


# After the monitor was told of a crash or an interrupt: how long it may take to end.
MONITOR_GRACE_S = 15.0


def supervise(card: Card, run_dir: Path, interrupt: Interrupt,
              remote_parts: tuple[str, ...] = ()) -> RunResult:
    """Run the node set and follow the monitor to its verdict. The processes of
    `remote_parts` are started by eco-run-part agents that share run_dir (parts.py)."""
    from eco_bringup.monitor import ENDING_MAX_S
    from eco_bringup.nodeset import MONITOR
    from eco_bringup.parts import Lead
    from eco_bringup.progress import ProgressLine, progress_text
    from eco_bringup.supervisor import Supervisor

    specs = node_set(card, run_dir)
    result = RunResult(Outcome(Exit.ERROR, 'not started'), run_dir)
    limits = card.run.limits
    sup = Supervisor(run_dir / 'logs')
    lead = Lead(run_dir, remote_parts, specs) if remote_parts else None

    def start(spec, **kwargs):
        if lead is not None and lead.is_remote(spec):
            return sup.start_remote(spec, run_dir)
        return sup.start(spec, **kwargs)
    t_start = time.monotonic()
    crash = None
    told_at: float | None = None
    stage = 'starting'
    events: MonitorPipe | None = None
    try:
        with ProgressLine() as ui:
            first = [s for s in specs if s.start_stage == 0]
            later = [s for s in specs if s.start_stage > 0]
            for spec in first:
                start(spec, pipe_stdout=spec.name == MONITOR)
            monitor = next(c for c in sup.children if c.spec.name == MONITOR)
            events = MonitorPipe(monitor.proc, monitor.log_path)
            ui.note(f'started {", ".join(s.name for s in first)}; logs in {run_dir / "logs"}')
            while True:
                time.sleep(0.05)
                now = time.monotonic()
                for event in events.poll():
                    kind = event['event']
                    if kind == 'ready' and stage == 'starting':
                        for spec in later:
                            start(spec)
                        stage = 'engaging'
                        ui.note(f'{", ".join(s.name for s in first if s.name != MONITOR)} up '
                                f'after {event.get("after_s", 0):.1f} s; started '
                                f'{", ".join(s.name for s in later)}')
                    elif kind == 'testing':
                        stage = 'testing'
                        ui.note(f'all nodes up, ECU ACTIVE after {event.get("after_s", 0):.1f} s')
                    elif kind == 'ending':
                        ui.note(f'{event.get("cause", "")}; waiting for the vehicle to stand '
                                f'still (at most {event.get("max_s", ENDING_MAX_S):.0f} s)')
                    elif kind == 'progress':
                        ui.update(progress_text(
                            event.get('stage', stage), event.get('elapsed', 0.0), event.get('s'),
                            card.scenario.stop_line, event.get('phase', '?'),
                            event.get('to_change'), event.get('v') or 0.0,
                            event.get('plan', ''), event.get('ecu', '')))
                if monitor.proc.poll() is not None:
                    monitor.stopping = True
                    break
                if interrupt.requested and told_at is None:
                    sup.signal(monitor, signal.SIGINT)
                    told_at = now
                # the monitor's own end is its verdict, read above: it is no crash even when
                # it ends between that check and this one (a split run's lead named its
                # TRACKER_EMERGENCY exit "node crash: monitor", 2026-12-25)
                ended = sup.crashed(besides=MONITOR)
                if ended is not None and crash is None:
                    crash = ended
                    next(c for c in sup.children if c.spec.name == ended.name).stopping = True
                    ui.note(f'[red]node crash: {ended.name}; the monitor waits for the safe stop')
                    sup.signal(monitor, signal.SIGUSR1)
                    told_at = now if told_at is None else told_at
                if told_at is not None and now - told_at > MONITOR_GRACE_S:
                    result.notes.append('the monitor did not end in time; stopped it')
                    break
                if now - t_start > limits.ready_s + limits.time_s + ENDING_MAX_S + 30:
                    result.notes.append('the monitor gave no verdict in time; stopped it')
                    break
                if now % 1.0 < 0.05:
                    sup.sample_cpu()  # a /proc scan: about once a second is plenty
            events.drain()
            verdict = events.verdict
            if lead is not None and crash is None:
                lead.await_heartbeats(time.time())
                crash = sup.crashed(besides=MONITOR)
            outcome = outcome_from(verdict, crash, interrupt.requested, monitor.proc.poll())
            result.timings.update(verdict.get('timings_s') or {})
            ui.note(('[green]' if outcome.code == Exit.PASS else '[red]') + outcome.cause)
            remote_cpu = lead.remote_cpu() if lead is not None else None
            result.cpu_s = {k: round(v, 2) for k, v in sup.sample_cpu(remote_cpu).items()}
            own = os.times()
            result.cpu_s['eco-run'] = round(own.user + own.system, 2)
            t_stop = time.monotonic()
            result.stop_codes = sup.stop_all(
                limits.stop_s, on_stop=lambda name: ui.note(f'stopping {name}'))
            result.timings['stop_s'] = round(time.monotonic() - t_stop, 2)
    finally:
        for child in sup.children:  # anything the orderly stop did not reach
            if child.proc.poll() is None:
                sup.stop_one(child, 2.0)
        if lead is not None:
            lead.finish()
        if events is not None:
            events.close()
    result.outcome = outcome
    result.apply_monitor(verdict)
    return result


def eco_eval_command(card: Card, run_dir: Path, *extra: str) -> list[str]:
    """eco-eval's command line for a run of this card (its kind and weights)."""
    exe = shutil.which('eco-eval')
    if exe is None:
        from eco_bringup.nodeset import resolve_executable
        exe = resolve_executable('eco_eval', 'eco-eval')
    return [exe, str(run_dir), '--kind', card.run.kind,
            '--w1', str(card.evaluation.w1), '--w2', str(card.evaluation.w2), *extra]


def evaluate(card: Card, run_dir: Path, timeout_s: float = 600.0) -> tuple[Outcome | None, str]:
    """Run eco-eval on the run directory; (failure or None, its output)."""
    argv = eco_eval_command(card, run_dir)
    log = run_dir / 'logs' / 'eco-eval.log'
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s)
    except FileNotFoundError:
        return Outcome(Exit.NO_REPORT, 'eco-eval is not installed (eco_eval); '
                       'source tools/eco_env.sh'), ''
    except subprocess.TimeoutExpired:
        return Outcome(Exit.NO_REPORT, f'eco-eval did not finish in {timeout_s:.0f} s'), ''
    log.write_text(f'$ {" ".join(argv)}\n{proc.stdout}\n{proc.stderr}')
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ['no output'])[-1]
        return Outcome(Exit.NO_REPORT, f'eco-eval failed (exit {proc.returncode}): {last}; '
                       f'see {log}'), proc.stdout
    missing = [name for name in ('report.json', 'report.md') if not (run_dir / name).is_file()]
    if missing:
        return Outcome(Exit.NO_REPORT, f'eco-eval wrote no {", ".join(missing)}'), proc.stdout
    return None, proc.stdout


def run_summary(result: RunResult, card: Card) -> dict:
    """What eco-run.json holds (the launch file's and a split run's too)."""
    drive = result.drive or result.outcome
    return {
        'card': card.name, 'exit_code': int(result.outcome.code),
        'outcome': result.outcome.code.name, 'cause': result.outcome.cause,
        'drive_outcome': drive.code.name, 'drive_cause': drive.cause,
        't0': result.t0, 'stop_line_crossing_time': result.crossing_time,
        'stop_line_crossing_state': result.crossing_state,
        'stop_line_crossing_after_green_onset_s': result.crossing_margin_s,
        'timings_s': result.timings, 'cpu_s': result.cpu_s, 'dbw_status_at_end': result.dbw,
        'stop_exit_codes': result.stop_codes, 'envelope': result.envelope,
        'notes': result.notes,
    }


def write_summary(result: RunResult, card: Card) -> bool:
    """eco-run.json, atomically; on stderr when the disk refuses it. True if written."""
    from eco_common.files import atomic_write_text

    from eco_bringup.outcome import RUN_SUMMARY
    text = json.dumps(run_summary(result, card), indent=2, default=str)
    try:
        atomic_write_text(result.run_dir / RUN_SUMMARY, text)
        return True
    except OSError as err:
        print(f'eco-run: cannot write {RUN_SUMMARY}: {describe_os_error(err, IN_RUN_DIR)}; the summary '
              f'follows on stderr\n{text}', file=sys.stderr)
        return False


# What one second of a full-graph run puts on disk, with a margin: the MCAP (zstd chunks),
# can.log and the logs; measured on the default card (docs/BENCHMARKS.md, "Whole tests
# under ros2 launch").
RUN_BYTES_PER_S = 400_000
RUN_BYTES_FIXED = 2_000_000  # card, parameters, report, plots


def expected_run_bytes(card: Card) -> int:
    """Disk space a run of this card may need: its time limits at the measured rate."""
    limits = card.run.limits
    per_s = RUN_BYTES_PER_S if card.recorder.compression != 'none' else 4 * RUN_BYTES_PER_S
    return int(RUN_BYTES_FIXED + per_s * (limits.time_s + limits.ready_s))


def space_problem(card: Card, run_dir: Path) -> str | None:
    """ENOSPC before the start: the free space below what the card's run may need."""
    parent = run_dir
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    try:
        free = shutil.disk_usage(parent).free
    except OSError:
        return None
    need = expected_run_bytes(card)
    if free >= need:
        return None
    return (f'ENOSPC (not enough free space): {parent} has {free / 1e6:.1f} MB free, a run of '
            f'card {card.name} may need {need / 1e6:.1f} MB (limits.time_s + ready_s = '
            f'{card.run.limits.time_s + card.run.limits.ready_s:.0f} s at '
            f'{RUN_BYTES_PER_S / 1e3:.0f} kB/s). Free space, choose another --output-dir, '
            'or pass --skip-space-check to run anyway')


def check_bag(run_dir: Path, outcome: Outcome, result: RunResult) -> str:
    """Recover a bag the recorder did not finish; note what the file holds; its problem."""
    from eco_bag.bag_check import check_mcap, find_bag
    from eco_bag.bag_reader import is_complete
    from eco_bag.bag_recover import RecoverError, recover_bag
    bag = find_bag(run_dir)
    if bag is None:
        return 'no run.mcap in the run directory (see logs/recorder.log)'
    if not is_complete(bag):
        code = result.stop_codes.get('recorder')
        why = f'the recorder ended with code {code}' if code else 'the recorder did not finish it'
        try:
            for done in recover_bag(run_dir):
                if done.original is not None:
                    result.notes.append(f'{why}; eco-bag recover: {done.describe()}')
        except (RecoverError, OSError) as err:
            cause = err.__cause__ if isinstance(err, RecoverError) else err
            later = (f' (the disk is full: free space, then eco-bag recover {run_dir})'
                     if getattr(cause, 'errno', None) in (errno.ENOSPC, errno.EDQUOT) else '')
            result.notes.append(f'{why}; eco-bag recover failed: {err}{later}')
    info = check_mcap(bag, REQUIRED_TOPICS if outcome.passed else ())
    result.notes.append(f'{bag.name}: {info.messages} messages on {len(info.topics)} topics')
    return f'{bag.name}: ' + '; '.join(info.problems) if info.problems else ''


def recording_failure(run_dir: Path, recorder_code: int | None) -> str | None:
    """Why the recorder's file failed (its log line from 'recording failed' on), else None.

    The log is on the same disk: when even that line was dropped, a recorder that ended
    with WRITE_FAILED_EXIT on a disk with less than a second of a run left failed of ENOSPC.
    """
    from eval_recorder.recording import WRITE_FAILED_EXIT

    from eco_bringup.supervisor import tail
    log = tail(run_dir / 'logs' / 'recorder.log', 40)
    if recorder_code != WRITE_FAILED_EXIT and 'ENOSPC' not in log:
        return None
    line = next((line.strip() for line in log.splitlines()
                 if 'recording failed' in line or 'FAILED' in line), '')
    if 'recording failed' in line:
        return line[line.find('recording failed'):]
    if line:
        return line
    try:
        free = shutil.disk_usage(run_dir).free
    except OSError:
        free = None
    if free is not None and free < RUN_BYTES_PER_S:
        return (f'ENOSPC: the recorder ended with code {recorder_code} and the run '
                f'directory\'s disk has {free / 1e3:.0f} kB free (its log line was dropped)')
    return f'the recorder exited with code {recorder_code}'


def disk_full_outcome(failure: str, drive: Outcome, run_dir: Path) -> Outcome:
    """DISK_FULL, naming the drive's own outcome: the vehicle finished its run and the
    monitor judged it; what the full disk cost is the record (the bag is incomplete), so
    the exit code is DISK_FULL whatever the drive gave."""
    return Outcome(Exit.DISK_FULL, f'the disk filled up during the run; drive outcome '
                   f'{drive.code.name}: {drive.cause.splitlines()[0] if drive.cause else "-"}'
                   f'; {failure}' + ('' if 'eco-bag recover' in failure else
                                     f' (free space, then: eco-bag recover {run_dir})'))


def verdict_text(outcome: Outcome, drive: Outcome | None) -> str:
    """PASS, or FAIL (CODE) with the drive's outcome when the record changed the code."""
    if outcome.passed:
        return 'PASS'
    if drive is not None and drive.code != outcome.code:
        return f'FAIL ({outcome.code.name}; drive {drive.code.name})'
    return f'FAIL ({outcome.code.name})'


def finish_run(card: Card, run_dir: Path, result: RunResult, run_eval: bool = True,
               say=print) -> Outcome:
    """After the processes stopped: bag check/recovery, eco-eval, eco-run.json.

    The same for eco-run and the launch file, so both leave the same files. Returns the
    final outcome (a pass becomes NO_REPORT when the bag or the report is missing).
    """
    outcome = result.drive = result.outcome
    failure = recording_failure(run_dir, result.stop_codes.get('recorder'))
    if failure is not None:
        result.notes.append(f'recorder: {failure}')
        if 'ENOSPC' in failure:
            outcome = disk_full_outcome(failure, outcome, run_dir)
        elif outcome.passed:
            outcome = Outcome(Exit.NO_REPORT, f'the recording failed: {failure}')
    bag_problem = check_bag(run_dir, outcome, result)
    if bag_problem:
        result.notes.append(bag_problem)
        if outcome.passed:
            outcome = Outcome(Exit.NO_REPORT, f'invalid bag: {bag_problem}')
    if outcome.code == Exit.INTERRUPTED:
        say(f'eco-run: {outcome.cause}; processes stopped in order; '
            f'{"bag finalised" if not bag_problem else bag_problem}. '
            f'Evaluate later with: eco-eval {run_dir}')
    elif card.evaluation.enabled and run_eval and not bag_problem \
            and outcome.code != Exit.DISK_FULL:
        failure, _ = evaluate(card, run_dir)
        if failure is not None:
            result.notes.append(failure.cause)
            if outcome.passed:
                outcome = failure
        else:
            print_report(run_dir, say)
    result.outcome = outcome
    if not write_summary(result, card) and outcome.passed:
        result.outcome = outcome = Outcome(Exit.DISK_FULL, 'cannot write eco-run.json '
                                           '(ENOSPC?); the summary is on stderr')
    return outcome


def print_report(run_dir: Path, say=print) -> None:
    md = run_dir / 'report.md'
    if md.is_file():
        say(md.read_text().rstrip())
    pngs = sorted(run_dir.glob('*.png'))
    if pngs:
        say('plots:\n' + '\n'.join(f'  {png}' for png in pngs))


def missing_card(path: str, env) -> str:
    """One line for a card path that names no file; inside the bench's image it says
    that a host file has to be mounted to be seen."""
    text = f'no test card at {path}'
    if env.get('ECO_CONTAINER') == '1':
        text += (' inside the container (the image has the cards of '
                 'src/eco_bringup/config/cards; a card of your own must be mounted, e.g. '
                 '`-v $PWD/my-cards:/cards` and eco-run /cards/NAME.yaml)')
    return text


def parse_args(args):
    parser = argparse.ArgumentParser(
        prog='eco-run', description='Run one test card through the full graph.',
        epilog='exit codes: ' + ', '.join(f'{e.value} {e.name}' for e in Exit))
    parser.add_argument('card', nargs='?', help='test card (YAML)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='KEY=VALUE', help='override a card field, e.g. '
                        '--set planner.plugin=analytical (repeatable)')
    parser.add_argument('--output-dir', help='parent of the run directory (card output.dir)')
    parser.add_argument('--run-dir', help='exact run directory (card output.run_dir)')
    parser.add_argument('--allow-network', action='store_true',
                        help='run outside an isolated namespace even with UDP multicast CAN')
    parser.add_argument('--no-eval', action='store_true', help='skip eco-eval')
    parser.add_argument('--check', action='store_true',
                        help='validate and resolve the card, print it, start nothing')
    parser.add_argument('--dry-run', action='store_true',
                        help='also print the command line of every process, start nothing')
    parser.add_argument('--schema', action='store_true', help='print the card schema')
    parser.add_argument('--remote-parts', default='', metavar='PART,...',
                        help='the parts of the node set that eco-run-part agents run, in '
                             'other containers sharing the run directory (dbw, spat, '
                             'planner, tracker, or all); eco-run keeps the recorder and '
                             'the monitor')
    parser.add_argument('--skip-space-check', action='store_true',
                        help='start even when the free space is below what the card may need '
                             '(for full-disk fault tests)')
    return parser.parse_args(args)


def main(args=None) -> int:
    from eco_common import safe_output
    safe_output.install()  # eco-run's own output sent to a full disk must not end the run
    opts = parse_args(sys.argv[1:] if args is None else args)
    if opts.schema:
        from eco_bringup.schema import describe
        for row in describe(Card):
            unit = f' [{row.unit}]' if row.unit else ''
            print(f'{row.path}: {row.type} = {row.default!r}{unit}  {row.doc}'
                  + (f' ({row.constraint})' if row.constraint else ''))
        return 0
    if not opts.card:
        print('eco-run: a card is needed, e.g. eco-run src/eco_bringup/config/cards/default.yaml',
              file=sys.stderr)
        return Exit.BAD_CARD
    if not Path(opts.card).is_file():
        print(f'eco-run: {missing_card(opts.card, os.environ)}', file=sys.stderr)
        return Exit.BAD_CARD
    from eco_bringup.parts import PartError, parse_parts
    try:
        remote_parts = parse_parts(opts.remote_parts)
    except PartError as err:
        print(f'eco-run: --remote-parts: {err}', file=sys.stderr)
        return Exit.BAD_CARD
    overrides = list(opts.overrides)
    if opts.output_dir:
        overrides.append(f'output.dir={opts.output_dir}')
    if opts.run_dir:
        overrides.append(f'output.run_dir={opts.run_dir}')
    try:
        card = resolve(load_card(opts.card, overrides))
        run_dir = Path(card.output.run_dir)
        # Every node's parameters are checked here, before anything is created.
        specs = node_set(card, run_dir, write=False)
    except CardError as err:
        if not err.source:
            err = CardError(err.problems, opts.card)
        print(f'eco-run: {err}', file=sys.stderr)
        return Exit.BAD_CARD
    except ValueError as err:  # TransportError and friends
        print(f'eco-run: {err}', file=sys.stderr)
        return Exit.BAD_CARD
    if opts.check or opts.dry_run:
        import yaml
        print(yaml.safe_dump(card.to_dict(), sort_keys=False).rstrip())
        if opts.dry_run:
            for spec in specs:
                print(f'# {spec.name} (stop order {spec.stop_order})\n  ' + ' '.join(spec.argv))
        return 0
    refusal = network_refusal(card.can.interface, os.environ, opts.allow_network)
    if refusal:
        print(f'eco-run: {refusal}', file=sys.stderr)
        return Exit.NETWORK_REFUSED
    if run_dir.exists() and any(run_dir.iterdir()):
        print(f'eco-run: run directory {run_dir} exists and is not empty; a run never '
              'overwrites another', file=sys.stderr)
        return Exit.BAD_CARD
    problem = None if opts.skip_space_check else space_problem(card, run_dir)
    if problem:
        print(f'eco-run: {problem}', file=sys.stderr)
        return Exit.DISK_FULL
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        dump_card(card, run_dir / 'card.yaml')
    except OSError as err:
        print(f'eco-run: cannot create the run directory {run_dir}: {describe_os_error(err, IN_RUN_DIR)}',
              file=sys.stderr)
        return Exit.DISK_FULL if err.errno == errno.ENOSPC else Exit.ERROR
    print(f'eco-run: card {card.name}, planner {card.planner.plugin}, CAN '
          f'{card.can.interface}:{card.can.channel}, run directory {run_dir}')
    interrupt = Interrupt()
    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    t_start = time.monotonic()
    try:
        try:
            result = supervise(card, run_dir, interrupt, remote_parts)
        except OSError as err:
            print(f'eco-run: {describe_os_error(err, IN_RUN_DIR)}', file=sys.stderr)
            return Exit.DISK_FULL if err.errno == errno.ENOSPC else Exit.ERROR
        except RuntimeError as err:
            print(f'eco-run: {err}', file=sys.stderr)
            return Exit.ERROR
        result.timings['total_s'] = round(time.monotonic() - t_start, 2)
        outcome = finish_run(card, run_dir, result, run_eval=not opts.no_eval)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    for note in result.notes:
        print(f'  note: {note}')
    print(f'eco-run: {verdict_text(outcome, result.drive)}: {outcome.cause.splitlines()[0]}\n'
          f'  run directory: {run_dir}')
    return int(outcome.code)


if __name__ == '__main__':
    sys.exit(main())
