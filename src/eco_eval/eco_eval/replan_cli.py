"""eco-replan RUN [--planner NAME] [--set NAME=VALUE ...] [--rate R]: re-plan a recorded drive.

Open loop: the recorded /spat, /vehicle/odom and /vehicle/accel are replayed (with /clock
in recorded time) into a fresh eco_planner_node running the chosen plugin with the
recorded parameters, --set changes and use_sim_time. An eval_recorder_node, also on
recorded time, records its plans beside the original ones (replayed as /recorded/planning/
trajectory and /recorded/planning/status) in a new run directory that names its source
(replan.json); the inputs only with --record-inputs, since they are the source's and
recording them again costs the CPU the planner's wall-clock solve deadline needs. Then
every new plan cycle is compared with the recorded one (eco_eval.replan): arrival time and speed at the stop line, planned U, solve time p50/p99, and
whether a new plan would cross on red by the recorded SPaT. Written: replan.md (the table),
replan.csv, replan.json; the summary is printed.

--redecode: the planner's SPaT is decoded again from the recorded /v2x/raw datagrams by the
V2X bridge's receiver (eco_eval.replan.redecode: the recorded v2x_bridge parameters, each
datagram at its recorded receive time) and published at those times instead of the recorded
/spat; how many re-decoded documents equal the recorded ones and the rejections by reason
are printed and kept (replan.md, replan.json 'redecode'). Red crossings are still judged by
the recorded SPaT. A recording without /v2x/raw or without the bridge's parameters: exit 2.

The replay runs in this process (eval_recorder.replay's ReplayNode, its CLI options and
exit codes); the planner (eco_planner_pkg.node) and the recorder (eval_recorder.recorder_node)
run as separate processes, started by module name.

Exit codes: 0 compared, 1 error, 2 bad arguments or planner parameters, 3 truncated bag
(repair: eco-bag recover RUN), 4 a needed topic is not in the recording, 5 unknown planner
plugin, 6 (--fail-on-red) a new plan crosses on red. 130 interrupted.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml
from eco_bag.bag_reader import RawMessage, RunData, RunLoadError, decode, load_run, read_raw
from eco_common.process_stop import escalation, stop_group
from eval_recorder.replay import (
    CliError,
    Exit,
    Progress,
    ReplayNode,
    add_replay_arguments,
    load_replay,
    run_load_failure,
    start_delay,
)

from eco_common import topics as T
from eco_eval import replan as R

INPUTS = (T.SPAT, T.ODOM, T.ACCEL)
RECORDED_PREFIX = '/recorded'
ORIGINALS = (T.TRAJECTORY, T.PLANNING_STATUS)
PLANNER_NODE = 'eco_planner'
STOP_TIMEOUT_S = 15.0
INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='eco-replan', description=__doc__.split('\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='exit codes: 0 compared, 1 error, 2 bad arguments or planner parameters, '
               "3 truncated bag ('eco-bag recover RUN'), 4 missing topic, 5 unknown planner "
               'plugin, 6 --fail-on-red and a new plan crosses on red, 130 interrupted')
    add_replay_arguments(p)
    p.add_argument('--planner', help='planner plugin (default: the recorded one)')
    p.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                   help='planner parameter, e.g. --set analytical.horizon=40 or '
                        '--set replan_period=0.2 (repeatable; value in YAML)')
    p.add_argument('--output-dir', help='parent of the new run directory (default: beside '
                                        'the source run)')
    p.add_argument('--run-dir', help='exact new run directory (must not exist)')
    p.add_argument('--tolerance', type=float, default=R.ARRIVAL_TOLERANCE_S,
                   help='arrival times closer than this count as reproduced (s, default '
                        f'{R.ARRIVAL_TOLERANCE_S})')
    p.add_argument('--fail-on-red', action='store_true',
                   help='exit 6 when any new plan would cross on red by the recorded SPaT')
    p.add_argument('--record-inputs', action='store_true',
                   help='also record the replayed /spat, /vehicle/odom, /vehicle/accel (by '
                        'default the new run holds the plans and points at its source)')
    p.add_argument('--ready-timeout', type=float, default=60.0,
                   help='seconds the planner and the recorder get to come up')
    p.add_argument('--redecode', action='store_true',
                   help='give the planner the SPaT decoded again from the recorded /v2x/raw '
                        "datagrams (the V2X bridge's receiver, its recorded parameters, the "
                        'recorded receive times) instead of the recorded /spat, and report '
                        'how many re-decoded documents equal the recorded ones')
    return p


@dataclass
class Setup:
    source: RunData
    planner: str
    params: dict
    overrides: dict
    stop_line: float
    period: float
    group_id: int | None
    out: Path
    record_inputs: bool = False
    redecoded: R.Redecoding | None = None   # --redecode


def _choose_planner(ns, recorded: dict | None) -> tuple[str, dict]:
    from eco_planner_pkg.registry import UnknownPlannerError, planner_class
    name = ns.planner or (recorded or {}).get('planner') or 'optimization'
    try:
        cls = planner_class(str(name))
    except UnknownPlannerError as err:
        raise CliError(Exit.UNKNOWN_PLUGIN, f'--planner: {err}') from None
    return str(name), {f'{name}.{p.name}': p.default for p in cls.parameters}


def prepare(ns) -> Setup:
    if not ns.rate > 0:
        raise CliError(Exit.USAGE, '--rate must be positive')
    if not ns.tolerance > 0:
        raise CliError(Exit.USAGE, '--tolerance must be positive')
    try:
        source = load_run(ns.run, ns.allow_truncated)
    except RunLoadError as err:
        raise run_load_failure(err, ns.run) from None
    missing = [t for t in INPUTS if not source.topic_counts.get(t)]
    if missing:
        raise CliError(Exit.MISSING_TOPIC,
                       f'{ns.run}: no {", ".join(missing)} messages in the recording; the '
                       'planner needs /spat, /vehicle/odom and /vehicle/accel')
    recorded = R.recorded_planner_parameters(source.metadata)
    planner, plugin_defaults = _choose_planner(ns, recorded)
    plugin_names = set(plugin_defaults)
    try:
        overrides = R.parse_set(ns.set)
    except R.ReplanError as err:
        raise CliError(Exit.USAGE, str(err)) from None
    if recorded is not None:
        known = set(recorded) | plugin_names
        unknown = sorted(n for n in overrides if n not in known)
        if unknown:
            raise CliError(Exit.USAGE, f'--set {unknown[0]}: not a parameter of the planner '
                                       f'or of plugin {planner!r}')
    overrides = R.typed_like(overrides, {**plugin_defaults, **(recorded or {})})
    spat_stop_line = source.spat[0][1].stop_line if source.spat else None
    params = R.planner_parameters(recorded, planner, overrides, spat_stop_line)
    stop_line = float(params.get('stop_line', spat_stop_line or 0.0))
    group = int(params.get('signal_group', -1))
    redecoded = _redecode(ns, source) if ns.redecode else None
    out = _output_dir(ns, planner)
    return Setup(source, planner, params, overrides, stop_line,
                 float(params.get('replan_period', 0.1)), None if group < 0 else group, out,
                 ns.record_inputs, redecoded)


def _redecode(ns, source: RunData) -> R.Redecoding:
    """--redecode: the recorded datagrams decoded again (CliError USAGE when the recording
    has none, or no v2x_bridge parameters to configure the receiver with)."""
    if not source.topic_counts.get(T.V2X_RAW):
        raise CliError(Exit.USAGE, f'--redecode: {ns.run} has no {T.V2X_RAW} datagrams '
                                   '(v2x_bridge_node records them)')
    values = R.recorded_bridge_parameters(source.metadata)
    if values is None:
        raise CliError(Exit.USAGE, f'--redecode: {ns.run} stores no v2x_bridge parameters '
                                   "(metadata 'eco_parameters') to configure the receiver")
    wanted = (T.V2X_RAW, T.SPAT, T.V2X_STATUS)
    messages: list[RawMessage] = []
    try:
        for f in source.files:
            messages.extend(read_raw(Path(f), ns.allow_truncated, wanted)[0])
        messages.sort(key=lambda m: m.log_time_ns)
        spat = [decode(m).data for m in messages if m.topic == T.SPAT]
        status = []
        for m in messages:
            if m.topic == T.V2X_STATUS:
                try:
                    status.append((m.log_time_ns, json.loads(decode(m).data)))
                except ValueError:
                    continue
        return R.redecode([m for m in messages if m.topic == T.V2X_RAW], spat, values,
                          status)
    except RunLoadError as err:
        raise run_load_failure(err, ns.run) from None
    except R.ReplanError as err:
        raise CliError(Exit.USAGE if isinstance(err, R.BridgeParameterError) else Exit.ERROR,
                       f'--redecode: {err}') from None


def _output_dir(ns, planner: str) -> Path:
    if ns.run_dir:
        out = Path(ns.run_dir)
    else:
        src = Path(ns.run).resolve()
        name = src.stem if src.is_file() else src.name
        stamp = dt.datetime.now(dt.UTC).strftime('%Y%m%dT%H%M%SZ')
        parent = Path(ns.output_dir) if ns.output_dir else src.parent
        out = parent / f'{name}-replan-{planner}-{stamp}'
    if out.exists() and any(out.iterdir()):
        raise CliError(Exit.USAGE, f'{out} exists and is not empty')
    return out


class Children:
    """The planner and the recorder, started in their own sessions, stopped in order."""

    def __init__(self, out: Path):
        self.out = out
        self.procs: dict[str, subprocess.Popen] = {}
        (out / 'logs').mkdir(parents=True, exist_ok=True)

    def start(self, name: str, argv: list[str]):
        log = open(self.out / 'logs' / f'{name}.log', 'w')  # noqa: SIM115 - lives with the child
        self.procs[name] = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                            start_new_session=True, env=dict(os.environ))

    def dead(self) -> str | None:
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                return name
        return None

    def last_line(self, name: str) -> str:
        lines = (self.out / 'logs' / f'{name}.log').read_text(errors='replace').splitlines()
        fatal = [line for line in lines if line.startswith('[fatal]')]
        return (fatal or lines or [''])[-1].strip()

    def stop(self, name: str, timeout: float = STOP_TIMEOUT_S) -> int | None:
        proc = self.procs.get(name)
        if proc is None:
            return None
        return stop_group(proc, escalation(timeout, 5.0))

    def stop_all(self):
        for name in ('planner', 'recorder'):
            self.stop(name)


def _start_children(setup: Setup, children: Children):
    out = setup.out
    (out / 'params').mkdir(parents=True, exist_ok=True)
    params_file = out / 'params' / 'planner.yaml'
    params_file.write_text(R.params_file_text(setup.params))
    recorder = [sys.executable, '-m', 'eval_recorder.recorder_node', '--ros-args',
                '-p', f'output_dir:={out}', '-p', 'use_sim_time:=true',
                '-p', 'topics:=[' + ','.join(
                    [*(INPUTS if setup.record_inputs else ()), *ORIGINALS,
                     *(RECORDED_PREFIX + t for t in ORIGINALS)]) + ']',
                '-p', f'parameters_file:={params_file}']
    if setup.source.card:
        card_file = out / 'card.yaml'
        card_file.write_text(yaml.safe_dump(setup.source.card, sort_keys=False))
        recorder += ['-p', f'card_file:={card_file}']
    children.start('recorder', recorder)
    children.start('planner', [sys.executable, '-m', 'eco_planner_pkg.node', '--ros-args',
                               '-r', f'__node:={PLANNER_NODE}', '--params-file',
                               str(params_file)])


def _subscribers_to_match(plan, record_inputs: bool) -> dict[str, int]:
    """Published topic -> subscriptions the replay's publisher must have matched: the
    planner (and the recorder) on each input, the recorder on each recorded original."""
    readers = 2 if record_inputs else 1
    return {name: readers if topic in INPUTS else 1 for topic, name in plan.names.items()}


def _ready(children: Children):
    def check(node) -> bool:
        if children.dead():
            return True  # stop waiting; the caller reports the dead child
        return node.count_subscribers(T.TRAJECTORY) >= 1  # the recorder hears the planner
    return check


def replay_into_planner(setup: Setup, ns, children: Children, interrupted) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    wanted = [t for t in (*INPUTS, *ORIGINALS) if setup.source.topic_counts.get(t)]
    plan = load_replay(ns.run, wanted, ns.allow_truncated,
                       remap={t: RECORDED_PREFIX + t for t in ORIGINALS})
    if setup.redecoded is not None:
        plan = with_redecoded_spat(plan, setup.redecoded)
    for note in plan.notes:
        print(f'eco-replan: note: {note}', file=sys.stderr)
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        progress = Progress('eco-replan', plan.duration_s, len(plan.messages), ns.rate)
        node = ReplayNode(plan, ns.rate, True, start_delay(ns), progress=progress,
                          ready=_ready(children), ready_timeout=ns.ready_timeout,
                          wait_for=_subscribers_to_match(plan, setup.record_inputs))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not node.done.is_set():
            executor.spin_once(timeout_sec=0.1)
            if interrupted():
                raise KeyboardInterrupt
            dead = children.dead()
            if dead:
                code = children.procs[dead].returncode
                raise CliError(Exit.USAGE if dead == 'planner' and code == 2 else Exit.ERROR,
                               f'the {dead} exited ({code}) during the replay: '
                               f'{children.last_line(dead)} (log: {children.out}/logs/{dead}.log)')
        if node.ready_failed:
            raise CliError(Exit.ERROR, f'the planner and the recorder did not come up: '
                                       f'{node.ready_failure} (logs: {children.out}/logs)')
        # the last cycles: the planner works through what it has been sent
        time.sleep(max(1.0, 3 * setup.period / ns.rate))
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()


def with_redecoded_spat(plan, redecoded: R.Redecoding):
    """The replay with the re-decoded documents on /spat, each at its datagram's receive
    time, in place of the recorded ones (same QoS: the recorded /spat offer)."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    spat = [RawMessage(T.SPAT, 'std_msgs/msg/String', ns, ns,
                       serialize_message(String(data=text))) for ns, text in redecoded.documents]
    messages = sorted([m for m in plan.messages if m.topic != T.SPAT] + spat,
                      key=lambda m: m.log_time_ns)
    return dataclasses.replace(plan, messages=messages)


def replay_window(source: RunData) -> tuple[float, float]:
    """The first and last time the replay covers: plans outside it are not compared (they
    were made before the inputs arrived or after they stopped, though recorded)."""
    stamps = [t for t, _ in source.spat]
    if source.executed is not None and len(source.executed):
        stamps += [float(source.executed.t[0]), float(source.executed.t[-1])]
    return min(stamps), max(stamps)


def compare_runs(setup: Setup, new: RunData, tolerance: float) -> R.Comparison:
    from eco_eval.evaluate import EvalOptions, resolve_config
    cfg, _notes = resolve_config(setup.source, EvalOptions())
    window = replay_window(setup.source)
    return R.compare(new.plans, new.planning_status, setup.source.plans,
                     setup.source.planning_status, setup.source.spat, setup.stop_line, cfg,
                     setup.period, window[0], tolerance, setup.group_id, window,
                     _t0(setup.source, cfg))


def _t0(source: RunData, cfg) -> float | None:
    """The recording's t0, as eco-eval finds it; None when the run never reaches it."""
    from eco_eval import metrics as M
    if source.executed is None or len(source.executed) < 2:
        return None
    try:
        return M.trajectory_metrics(source.executed.as_trajectory(), cfg).t_start
    except M.EvaluationError:
        return None


def run(ns, interrupted=lambda: False) -> int:
    setup = prepare(ns)
    setup.out.mkdir(parents=True, exist_ok=True)
    info = {'source': str(Path(ns.run).resolve()), 'source_files': setup.source.files,
            'planner': setup.planner, 'set': setup.overrides, 'rate': ns.rate,
            'started_utc': dt.datetime.now(dt.UTC).isoformat(timespec='seconds'),
            'command': ['eco-replan', *sys.argv[1:]] if ns.argv is None else ns.argv}
    (setup.out / 'replan.json').write_text(json.dumps(info, indent=2))
    print(f'eco-replan: {setup.planner} on {ns.run} at {ns.rate:g}x -> {setup.out}',
          file=sys.stderr)
    if setup.redecoded is not None:
        info['redecode'] = setup.redecoded.summary()
        (setup.out / 'replan.json').write_text(json.dumps(info, indent=2))
        for line in setup.redecoded.summary_lines():
            print(f'eco-replan: {line}', file=sys.stderr)
    children = Children(setup.out)
    try:
        _start_children(setup, children)
        replay_into_planner(setup, ns, children, interrupted)
        planner_code = children.stop('planner')
        recorder_code = children.stop('recorder', 30.0)
    finally:
        children.stop_all()
    if recorder_code != 0:
        raise CliError(Exit.ERROR, f'the recorder exited with {recorder_code}: '
                                   f'{children.last_line("recorder")}')
    try:
        new = load_run(setup.out)
    except RunLoadError as err:
        raise CliError(Exit.ERROR, f'the new recording: {err}') from None
    comparison = compare_runs(setup, new, ns.tolerance)
    title = f'Re-plan of {Path(ns.run).resolve().name} with {setup.planner}'
    markdown = comparison.markdown(title)
    if setup.redecoded is not None:
        markdown += ('\n## SPaT re-decoded from /v2x/raw (--redecode)\n\n'
                     + ''.join(f'- {line}\n' for line in setup.redecoded.summary_lines())
                     + '- the planner got the re-decoded documents; red crossings are judged '
                       'by the recorded SPaT\n')
    (setup.out / 'replan.md').write_text(markdown)
    (setup.out / 'replan.csv').write_text(comparison.csv())
    info.update(planner_exit_code=planner_code, summary=comparison.summary(),
                notes=comparison.notes, outputs=['replan.md', 'replan.csv', 'run.mcap'])
    (setup.out / 'replan.json').write_text(json.dumps(info, indent=2))
    (setup.out / 'replan_cycles.json').write_text(json.dumps(comparison.as_dict()))
    print('\n'.join(comparison.summary_lines()))
    if setup.redecoded is not None:
        print('\n'.join(setup.redecoded.summary_lines()))
    print(f'table: {setup.out / "replan.md"}')
    if ns.fail_on_red and comparison.on_red:
        print(f'eco-replan: {len(comparison.on_red)} new plans cross on red by the recorded '
              'SPaT', file=sys.stderr)
        return Exit.REGRESSION
    return Exit.OK


def main(args=None) -> int:
    from rclpy.utilities import remove_ros_args

    argv = remove_ros_args(sys.argv if args is None else ['eco-replan', *args])[1:]
    ns = build_parser().parse_args(argv)
    ns.argv = None if args is None else ['eco-replan', *args]
    flag = {'count': 0}

    def on_signal(signum, frame):
        flag['count'] += 1
        if flag['count'] >= 3:
            raise KeyboardInterrupt

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return int(run(ns, lambda: flag['count'] > 0))
    except CliError as err:
        print(f'eco-replan: {err}', file=sys.stderr)
        return int(err.code)
    except KeyboardInterrupt:
        print('eco-replan: interrupted; the planner and the recorder were stopped',
              file=sys.stderr)
        return INTERRUPTED
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


if __name__ == '__main__':
    raise SystemExit(main())
