"""eco-run CARD: one bench run through the full graph, from card to report.

Lifecycle: validate and resolve the card, create the run directory, start the node set
(recorder first), wait until every node is up and the ECU is ACTIVE, watch the test
(t0, red-light check at control rate, exit point or time limit) with a live progress
line, stop the processes in order (recorder last, so the MCAP is finalised), check the
bag, run eco-eval and print the table. The exit code names the first cause of failure
(see outcome.Exit).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from eco_bringup.card import Card, CardError, dump_card, load_card, node_set, resolve
from eco_bringup.outcome import Exit, Outcome

REQUIRED_TOPICS = ('/vehicle/odom', '/spat', '/planning/trajectory', '/control/status',
                   '/dbw/status')
# What the recorder must be recording before the vehicle (the ECU sim) starts.
RECORDED_BEFORE_START = ('/vehicle/odom', '/spat', '/dbw/status', '/planning/status',
                         '/planning/trajectory', '/control/status')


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
    notes: list[str] = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    cpu_s: dict = field(default_factory=dict)
    t0: float | None = None
    crossing_time: float | None = None
    crossing_state: str = ''
    crossing_margin_s: float | None = None
    dbw: dict = field(default_factory=dict)
    stop_codes: dict = field(default_factory=dict)


class Interrupt:
    """First Ctrl-C/SIGTERM: stop in order. The handler only sets a flag."""

    def __init__(self):
        self.count = 0

    def __call__(self, signum, frame):
        self.count += 1
        if self.count >= 3:
            # A third Ctrl-C means the user really wants out; children are still signalled
            # by the supervisor's finally-block as far as it gets.
            raise KeyboardInterrupt

    @property
    def requested(self) -> bool:
        return self.count > 0


def _not_ready(monitor, specs) -> list[str]:
    """What is still missing: ROS nodes in the graph, the recorder's subscriptions."""
    nodes = monitor.graph_nodes()
    missing = [s.name for s in specs if s.ready_check.kind == 'ros_node'
               and s.ready_check.value not in nodes]
    recorder = next((s.ready_check.value for s in specs if s.name == 'recorder'), None)
    if recorder and recorder in nodes:
        # The recorder subscribes to topics as it discovers them.
        late = [t for t in RECORDED_BEFORE_START
                if recorder not in monitor.subscriber_nodes(t)]
        if late:
            missing.append(f'recorder (not yet recording {", ".join(late)})')
    return missing


def supervise(card: Card, run_dir: Path, interrupt: Interrupt) -> RunResult:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from eco_bringup.lifecycle import Lifecycle
    from eco_bringup.monitor import RunMonitor
    from eco_bringup.progress import ProgressLine, progress_text
    from eco_bringup.supervisor import Supervisor

    specs = node_set(card, run_dir)
    result = RunResult(Outcome(Exit.ERROR, 'not started'), run_dir)
    limits = card.run.limits
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    lifecycle = Lifecycle.from_card(card, time.time())  # ROS time is wall time here
    monitor = RunMonitor(lifecycle)
    executor = SingleThreadedExecutor()
    executor.add_node(monitor)
    sup = Supervisor(run_dir / 'logs')
    t_start = time.monotonic()
    stage = 'starting'
    test_start = None
    baseline_timeouts: dict[str, int] = {}
    outcome: Outcome | None = None
    last_ui = last_cpu = last_graph = 0.0
    try:
        with ProgressLine() as ui:
            first = [s for s in specs if s.start_stage == 0]
            later = [s for s in specs if s.start_stage > 0]
            for spec in first:
                sup.start(spec)
            ui.note(f'started {", ".join(s.name for s in first)}; logs in {run_dir / "logs"}')
            while outcome is None:
                executor.spin_once(timeout_sec=0.02)
                now = time.monotonic()
                if interrupt.requested:
                    outcome = Outcome(Exit.INTERRUPTED, f'interrupted during {stage}')
                    break
                crash = sup.crashed()
                if crash:
                    outcome = Outcome(Exit.NODE_CRASH, f'node crash: {crash.describe()}')
                    break
                seen = monitor.seen
                # Graph queries cost CPU that the tracker needs right at engagement (2 cores):
                # readiness is checked at 4 Hz, the test checks on every pass.
                check_graph = now - last_graph >= 0.25
                if check_graph:
                    last_graph = now
                if stage in ('starting', 'engaging') and not check_graph:
                    pass
                elif stage == 'starting':
                    missing = _not_ready(monitor, first)
                    if not missing:
                        for spec in later:
                            sup.start(spec)
                        ui.note(f'{", ".join(s.name for s in first)} up after '
                                f'{now - t_start:.1f} s; started '
                                f'{", ".join(s.name for s in later)}')
                        stage = 'engaging'
                    elif seen.dbw_state == 'FAULT':
                        outcome = Outcome(Exit.ECU_FAULT, 'ECU FAULT during start-up: '
                                          + _dbw_reason(seen.dbw))
                    elif now - t_start > limits.ready_s:
                        outcome = Outcome(Exit.TIMEOUT, f'start-up timeout after '
                                          f'{limits.ready_s:.0f} s: waiting for '
                                          + ', '.join(missing))
                elif stage == 'engaging':
                    missing = [] if seen.dbw_state else \
                        ['ecu (no ECU state on /dbw/status yet)']
                    was_active = any(state == 'ACTIVE' for _, state in seen.dbw_states)
                    if was_active and seen.dbw_state not in ('ACTIVE', ''):
                        outcome = Outcome(Exit.ECU_FAULT, 'ECU disengaged right after the '
                                          'tracker engaged it: ' + _dbw_reason(seen.dbw)
                                          + _tracker_note(seen))
                    elif not missing and seen.dbw_state == 'ACTIVE':
                        stage = 'testing'
                        test_start = now
                        result.timings['ready_s'] = round(now - t_start, 2)
                        baseline_timeouts = ecu_timeouts(seen.dbw)
                        ui.note(f'all nodes up, ECU ACTIVE after {now - t_start:.1f} s')
                    elif seen.dbw_state == 'FAULT':
                        outcome = Outcome(Exit.ECU_FAULT, 'ECU FAULT during start-up: '
                                          + _dbw_reason(seen.dbw))
                    elif now - t_start > limits.ready_s:
                        what = ', '.join(missing) if missing else \
                            f'ECU state {seen.dbw_state}, never ACTIVE (the tracker enables it)'
                        outcome = Outcome(Exit.TIMEOUT, f'start-up timeout after '
                                          f'{limits.ready_s:.0f} s: waiting for {what}')
                elif stage == 'testing':
                    outcome = _test_checks(card, lifecycle, seen, baseline_timeouts,
                                           now - test_start)
                if now - last_cpu > 1.0:
                    last_cpu = now
                    sup.sample_cpu()  # a /proc scan: once a second is plenty
                if now - last_ui > 0.125:
                    last_ui = now
                    phase, to_change = monitor.spat_phase()
                    plan = _plan_text(seen)
                    ui.update(progress_text(stage, now - t_start, seen.s, card.scenario.stop_line,
                                            phase, to_change, seen.v, plan,
                                            seen.dbw_state))
            if test_start is not None:
                result.timings['test_s'] = round(time.monotonic() - test_start, 2)
            ui.note(('[green]' if outcome.code == Exit.PASS else '[red]') + outcome.cause)
            sup.sample_cpu()
            result.cpu_s = {k: round(v, 2) for k, v in sup.sample_cpu().items()}
            own = os.times()
            result.cpu_s['eco-run'] = round(own.user + own.system, 2)  # monitor + supervisor
            result.dbw = dict(monitor.seen.dbw)
            t_stop = time.monotonic()
            result.stop_codes = sup.stop_all(
                limits.stop_s, on_stop=lambda name: ui.note(f'stopping {name}'))
            result.timings['stop_s'] = round(time.monotonic() - t_stop, 2)
    finally:
        for child in sup.children:  # anything the orderly stop did not reach
            if child.proc.poll() is None:
                sup.stop_one(child, 2.0)
        executor.shutdown()
        monitor.destroy_node()
        rclpy.try_shutdown()
    result.outcome = outcome
    result.t0 = lifecycle.t0
    result.crossing_time = lifecycle.crossing_time
    result.crossing_state = lifecycle.crossing_state
    result.crossing_margin_s = lifecycle.crossing_margin_s
    return result


# The ECU's own count of command timeouts (SYSTEM_RPT), as the bridge relays it. The
# bridge's report_timeouts (VEHICLE_STATE gaps seen by the bridge) are reported, not judged.
ECU_TIMEOUT_KEYS = ('timeouts',)


def ecu_timeouts(dbw: dict) -> dict[str, int]:
    out = {}
    for key in ECU_TIMEOUT_KEYS:
        try:
            out[key] = int(dbw[key])
        except (KeyError, ValueError):
            continue
    return out


def _tracker_note(seen) -> str:
    mode = seen.control.get('mode')
    if not mode:
        return ''
    error = seen.control.get('error')
    return f' (tracker mode {mode}' + (f': {error}' if error else '') + ')'


def _plan_text(seen) -> str:
    if not seen.planning_count:
        return 'waiting'
    p = seen.planning
    solve = p.get('solve_ms', '')
    text = f"{p.get('status', '?')} {p.get('case', '')}".strip()
    if solve:
        text += f' {float(solve):.0f} ms'
    if p.get('fallback') == 'true':
        text += ' FALLBACK'
    return text[:32]


def _dbw_reason(dbw: dict) -> str:
    reason = dbw.get('reason') or dbw.get('message') or 'no reason given'
    text = f'state {dbw.get("state", "?")}, reason {reason}'
    if dbw.get('timeouts', '0') != '0':
        text += f', ECU command timeouts {dbw["timeouts"]}'
    return text


def _test_checks(card, lifecycle, seen, baseline_timeouts, elapsed) -> Outcome | None:
    if lifecycle.violation is not None:
        return Outcome(Exit.RED_LIGHT, lifecycle.violation.describe(lifecycle.t0))
    if seen.dbw_state == 'FAULT':
        return Outcome(Exit.ECU_FAULT, 'ECU FAULT: ' + _dbw_reason(seen.dbw))
    if seen.dbw_state and seen.dbw_state != 'ACTIVE':
        return Outcome(Exit.ECU_FAULT, 'ECU disengaged during the test: '
                       + _dbw_reason(seen.dbw) + _tracker_note(seen))
    if seen.control.get('mode') in ('EMERGENCY_STOP', 'FAULT'):
        reason = seen.control.get('error') or seen.control.get('message') or 'no reason given'
        return Outcome(Exit.TRACKER_EMERGENCY, f'tracker {seen.control["mode"]}: {reason}')
    now_timeouts = ecu_timeouts(seen.dbw)
    grown = {k: v - baseline_timeouts.get(k, 0) for k, v in now_timeouts.items()
             if v > baseline_timeouts.get(k, 0)}
    if grown:
        return Outcome(Exit.ECU_FAULT, 'ECU command timeouts during the test: '
                       + ', '.join(f'{k} +{v}' for k, v in grown.items()))
    if lifecycle.ended:
        margin = lifecycle.crossing_margin_s
        when = f' {margin:.2f} s after its onset' if margin is not None else ''
        return Outcome(Exit.PASS, f'passed the exit point s = {lifecycle.exit_point:.0f} m '
                       f'after {elapsed:.1f} s; stop line crossed on '
                       f'{lifecycle.crossing_state}{when}')
    if elapsed > card.run.limits.time_s:
        if not card.run.limits.end_on_exit:
            return Outcome(Exit.PASS, f'time limit {card.run.limits.time_s:.0f} s reached '
                           '(end_on_exit is false)')
        where = f's = {lifecycle.last_s:.1f} m' if lifecycle.last_s is not None else \
            'no odometry'
        return Outcome(Exit.TIMEOUT, f'time limit {card.run.limits.time_s:.0f} s expired at '
                       f'{where} (exit point {lifecycle.exit_point:.0f} m)')
    return None


def evaluate(card: Card, run_dir: Path, timeout_s: float = 600.0) -> tuple[Outcome | None, str]:
    """Run eco-eval on the run directory; (failure or None, its output)."""
    exe = shutil.which('eco-eval')
    if exe is None:
        from eco_bringup.nodeset import resolve_executable
        exe = resolve_executable('eval_recorder', 'eco-eval')
    argv = [exe, str(run_dir), '--kind', card.run.kind,
            '--w1', str(card.evaluation.w1), '--w2', str(card.evaluation.w2)]
    log = run_dir / 'logs' / 'eco-eval.log'
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s)
    except FileNotFoundError:
        return Outcome(Exit.NO_REPORT, 'eco-eval is not installed (eval_recorder); '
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


def write_summary(result: RunResult, card: Card) -> None:
    summary = {
        'card': card.name, 'exit_code': int(result.outcome.code),
        'outcome': result.outcome.code.name, 'cause': result.outcome.cause,
        't0': result.t0, 'stop_line_crossing_time': result.crossing_time,
        'stop_line_crossing_state': result.crossing_state,
        'stop_line_crossing_after_green_onset_s': result.crossing_margin_s,
        'timings_s': result.timings, 'cpu_s': result.cpu_s, 'dbw_status_at_end': result.dbw,
        'stop_exit_codes': result.stop_codes, 'notes': result.notes,
    }
    (result.run_dir / 'eco-run.json').write_text(json.dumps(summary, indent=2, default=str))


def print_report(run_dir: Path) -> None:
    md = run_dir / 'report.md'
    if md.is_file():
        print(md.read_text().rstrip())
    pngs = sorted(run_dir.glob('*.png'))
    if pngs:
        print('plots:')
        for png in pngs:
            print(f'  {png}')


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
    return parser.parse_args(args)


def main(args=None) -> int:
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
    overrides = list(opts.overrides)
    if opts.output_dir:
        overrides.append(f'output.dir={opts.output_dir}')
    if opts.run_dir:
        overrides.append(f'output.run_dir={opts.run_dir}')
    try:
        card = resolve(load_card(opts.card, overrides))
    except CardError as err:
        print(f'eco-run: {err}', file=sys.stderr)
        return Exit.BAD_CARD
    except ValueError as err:  # TransportError and friends
        print(f'eco-run: {err}', file=sys.stderr)
        return Exit.BAD_CARD
    run_dir = Path(card.output.run_dir)
    if opts.check or opts.dry_run:
        import yaml
        print(yaml.safe_dump(card.to_dict(), sort_keys=False).rstrip())
        if opts.dry_run:
            import tempfile
            with tempfile.TemporaryDirectory() as tmp:
                try:
                    specs = node_set(card, Path(tmp))
                except CardError as err:
                    print(f'eco-run: {err}', file=sys.stderr)
                    return Exit.BAD_CARD
                for spec in specs:
                    print(f'# {spec.name} (stop order {spec.stop_order})\n  '
                          + ' '.join(spec.argv).replace(tmp, str(run_dir)))
        return 0
    refusal = network_refusal(card.can.interface, os.environ, opts.allow_network)
    if refusal:
        print(f'eco-run: {refusal}', file=sys.stderr)
        return Exit.NETWORK_REFUSED
    if run_dir.exists() and any(run_dir.iterdir()):
        print(f'eco-run: run directory {run_dir} exists and is not empty; a run never '
              'overwrites another', file=sys.stderr)
        return Exit.BAD_CARD
    run_dir.mkdir(parents=True, exist_ok=True)
    dump_card(card, run_dir / 'card.yaml')
    print(f'eco-run: card {card.name}, planner {card.planner.plugin}, CAN '
          f'{card.can.interface}:{card.can.channel}, run directory {run_dir}')
    interrupt = Interrupt()
    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    t_start = time.monotonic()
    try:
        try:
            result = supervise(card, run_dir, interrupt)
        except CardError as err:
            print(f'eco-run: {err}', file=sys.stderr)
            return Exit.BAD_CARD
        except RuntimeError as err:
            print(f'eco-run: {err}', file=sys.stderr)
            return Exit.ERROR
        except KeyboardInterrupt:  # the third Ctrl-C: children were stopped without order
            print(f'eco-run: abandoned the ordered stop; the bag in {run_dir} may not be '
                  'finalised (eco-eval --allow-truncated reads what is there)', file=sys.stderr)
            return Exit.INTERRUPTED
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    outcome = result.outcome
    from eco_bringup.bagcheck import check_mcap, find_bag
    bag = find_bag(run_dir)
    if bag is None:
        bag_problem = 'no run.mcap in the run directory (see logs/recorder.log)'
    else:
        info = check_mcap(bag, REQUIRED_TOPICS if outcome.passed else ())
        bag_problem = f'{bag.name}: ' + '; '.join(info.problems) if info.problems else ''
        result.notes.append(f'{bag.name}: {info.messages} messages on {len(info.topics)} topics')
    if bag_problem:
        result.notes.append(bag_problem)
        if outcome.passed:
            outcome = Outcome(Exit.NO_REPORT, f'invalid bag: {bag_problem}')
    if outcome.code == Exit.INTERRUPTED:
        print(f'eco-run: {outcome.cause}; processes stopped in order; '
              f'{"bag finalised" if not bag_problem else bag_problem}. '
              f'Evaluate later with: eco-eval {run_dir}')
    elif card.evaluation.enabled and not opts.no_eval and not bag_problem:
        failure, _ = evaluate(card, run_dir)
        if failure is not None:
            result.notes.append(failure.cause)
            if outcome.passed:
                outcome = failure
        else:
            print_report(run_dir)
    result.outcome = outcome
    result.timings['total_s'] = round(time.monotonic() - t_start, 2)
    write_summary(result, card)
    for note in result.notes:
        print(f'  note: {note}')
    verdict = 'PASS' if outcome.passed else f'FAIL ({outcome.code.name})'
    print(f'eco-run: {verdict}: {outcome.cause.splitlines()[0]}\n  run directory: {run_dir}')
    return int(outcome.code)


if __name__ == '__main__':
    sys.exit(main())
