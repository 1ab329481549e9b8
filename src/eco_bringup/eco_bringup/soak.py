"""eco-soak: a long full-graph run with the recorder on, and its timing figures.

    eco-soak [--duration 600] [--card CARD] [--analyse RUN_DIR]

Figures (all from the run's own recordings, so they include everything that ran):
- state age at command: from the VEHICLE_STATE frame a command was computed from to that
  command's THROTTLE_CMD frame, both as the recorder's CAN log saw them (one clock);
  the state is the one the tracker names in /control/status (odom_stamp). Baseline from
  the same run: the age of the freshest VEHICLE_STATE on the bus at each command, i.e.
  what a tracker that never lags could achieve;
- transport share: VEHICLE_STATE frame to the tracker's step on that state, for the steps
  the /vehicle/odom callback triggered (trigger 'state');
- tracker period jitter: |step interval - control period| from /control/status stamps;
- planner deadline misses: cycles whose solve took longer than the replan period δ
  (/planning/status solve_ms), with the solve-time p99 and the fallback count;
- ECU command timeouts: growth of the ECU's own counter in /dbw/status (target 0);
- CPU per node: CPU seconds of each process group over the run, in % of one core.
"""
from __future__ import annotations

import argparse
import bisect
import json
import subprocess
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from dbw_can_bridge.protocol import THROTTLE_CMD, VEHICLE_STATE

from eco_bringup.outcome import read_run_summary

MATCH_TOLERANCE_S = 0.004  # a state stamp and its frame in the CAN log are < 1 frame apart

CONTROLLING = ('HOLD_ENTRY_SPEED', 'TRACKING', 'STOPPED_HOLD')
TARGETS = {'state_age_p99_ms': 15.0, 'transport_p99_ms': 2.0, 'jitter_p99_ms': 5.0,
           'ecu_timeouts': 0}


@dataclass
class SoakFigures:
    duration_s: float = 0.0
    commands: int = 0
    state_age_p50_ms: float = float('nan')
    state_age_p99_ms: float = float('nan')
    freshest_state_age_p50_ms: float = float('nan')   # baseline
    freshest_state_age_p99_ms: float = float('nan')
    tracker_state_age_p99_ms: float = float('nan')    # the tracker's own state_age_ms
    transport_p50_ms: float = float('nan')
    transport_p99_ms: float = float('nan')
    jitter_p99_ms: float = float('nan')
    control_period_ms: float = float('nan')
    planner_cycles: int = 0
    planner_deadline_misses: int = -1   # solve_ms > replan period δ
    planner_fallbacks: int = -1
    planner_solve_p99_ms: float = float('nan')
    ecu_timeouts: int = -1
    bridge_report_timeouts: int = -1
    cpu_percent: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def verdicts(self) -> dict[str, bool]:
        return {
            'ecu_timeouts': self.ecu_timeouts == TARGETS['ecu_timeouts'],
            'state_age_p99_ms': self.state_age_p99_ms <= TARGETS['state_age_p99_ms'],
            'transport_p99_ms': self.transport_p99_ms <= TARGETS['transport_p99_ms'],
            'jitter_p99_ms': self.jitter_p99_ms <= TARGETS['jitter_p99_ms'],
        }


def can_frames(can_log: Path) -> dict[int, np.ndarray]:
    import can
    times: dict[int, list[float]] = {}
    for msg in can.CanutilsLogReader(str(can_log)):
        times.setdefault(msg.arbitration_id, []).append(msg.timestamp)
    return {k: np.sort(np.asarray(v)) for k, v in times.items()}


def bag_status(bag: Path) -> dict[str, list[tuple[float, dict]]]:
    from eco_bag.bag_reader import decode, read_raw
    from eco_common.time_util import to_sec

    from eco_bringup.monitor import diagnostics_to_dict
    wanted = ('/control/status', '/planning/status', '/dbw/status')
    out: dict[str, list] = {t: [] for t in wanted}
    messages, _metadata, _torn = read_raw(Path(bag), topics=wanted)
    for raw in messages:
        msg = decode(raw)
        out[raw.topic].append((to_sec(msg.header.stamp), diagnostics_to_dict(msg)))
    return out


def _pct(values, q) -> float:
    return float(np.percentile(values, q)) if len(values) else float('nan')


def _float(text, default=float('nan')) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


def analyse(run_dir: Path, control_period_s: float | None = None) -> SoakFigures:
    run_dir = Path(run_dir)
    fig = SoakFigures()
    frames = can_frames(run_dir / 'can.log')
    status = bag_status(run_dir / 'run.mcap')
    states = frames.get(VEHICLE_STATE, np.array([]))
    commands = frames.get(THROTTLE_CMD, np.array([]))
    if control_period_s is None:
        control_period_s = _control_period(run_dir)
    fig.control_period_ms = control_period_s * 1e3
    ages, transports, freshest = [], [], []
    steps = []
    for stamp, kv in status['/control/status']:
        if kv.get('mode') not in CONTROLLING:
            continue  # before the engagement or after a fault the state age means nothing
        steps.append(stamp)
        odom_stamp = _float(kv.get('odom_stamp'))
        if not np.isfinite(odom_stamp) or odom_stamp <= 0 or not len(states):
            continue
        i = int(np.argmin(np.abs(states - odom_stamp)))
        if abs(states[i] - odom_stamp) > MATCH_TOLERANCE_S:
            continue
        frame_t = states[i]
        j = bisect.bisect_left(commands, stamp - 0.0005)
        if j >= len(commands) or commands[j] - stamp > control_period_s:
            continue
        ages.append(commands[j] - frame_t)
        k = bisect.bisect_right(states, commands[j]) - 1
        if k >= 0:
            freshest.append(commands[j] - states[k])
        if kv.get('trigger') == 'state':
            transports.append(stamp - frame_t)
    tracker_age = [_float(kv.get('state_age_ms')) for _, kv in status['/control/status']
                   if kv.get('mode') in CONTROLLING]
    tracker_age = [a for a in tracker_age if np.isfinite(a)]
    fig.commands = len(ages)
    ms = lambda xs: np.asarray(xs) * 1e3  # noqa: E731
    fig.state_age_p50_ms, fig.state_age_p99_ms = _pct(ms(ages), 50), _pct(ms(ages), 99)
    fig.freshest_state_age_p50_ms = _pct(ms(freshest), 50)
    fig.freshest_state_age_p99_ms = _pct(ms(freshest), 99)
    fig.tracker_state_age_p99_ms = _pct(tracker_age, 99)
    fig.transport_p50_ms = _pct(ms(transports), 50)
    fig.transport_p99_ms = _pct(ms(transports), 99)
    if len(steps) > 2:
        intervals = np.diff(np.sort(np.asarray(steps)))
        fig.jitter_p99_ms = _pct(np.abs(intervals - control_period_s) * 1e3, 99)
        fig.duration_s = float(steps[-1] - steps[0]) if steps else 0.0
    plans = status['/planning/status']
    fig.planner_cycles = len(plans)
    fig.planner_fallbacks = sum(1 for _, kv in plans if kv.get('fallback') == 'true')
    fig.planner_solve_p99_ms = _pct([_float(kv.get('solve_ms')) for _, kv in plans
                                     if np.isfinite(_float(kv.get('solve_ms')))], 99)
    fig.planner_deadline_misses = _deadline_misses(
        plans, _param(run_dir, 'planner', 'replan_period', 0.1))
    dbw = status['/dbw/status']
    if dbw:
        first, last = dbw[0][1], dbw[-1][1]
        fig.ecu_timeouts = int(_float(last.get('timeouts'), -1)) - int(_float(first.get(
            'timeouts'), 0))
        fig.bridge_report_timeouts = int(_float(last.get('report_timeouts'), -1))
    summary = read_run_summary(run_dir)
    timings = summary.get('timings_s', {})
    # The processes live from start-up to the end of the ordered stop.
    lifetime = sum(timings.get(k, 0.0) for k in ('ready_s', 'test_s', 'stop_s')) or \
        timings.get('total_s') or fig.duration_s or 1.0
    fig.cpu_percent = {name: round(100.0 * cpu / lifetime, 1)
                       for name, cpu in summary.get('cpu_s', {}).items()}
    if not len(ages):
        fig.notes.append('no command could be matched to its state frame: is odom_stamp in '
                         '/control/status and can.log written?')
    return fig


def _deadline_misses(plans, replan_period_s: float) -> int:
    """Planning cycles whose solve took longer than the replanning period δ."""
    if not plans:
        return -1
    solve = [_float(kv.get('solve_ms')) for _, kv in plans]
    return int(sum(1 for ms in solve if np.isfinite(ms) and ms > replan_period_s * 1e3))


def _param(run_dir: Path, node: str, name: str, default: float) -> float:
    import yaml
    try:
        params = yaml.safe_load((run_dir / 'params' / f'{node}.yaml').read_text())
        return float(params['/**']['ros__parameters'][name])
    except (OSError, KeyError, TypeError, ValueError):
        return default


def _control_period(run_dir: Path) -> float:
    return 1.0 / _param(run_dir, 'tracker', 'control_rate_hz', 50.0)


def render(fig: SoakFigures) -> str:
    ok = fig.verdicts()
    mark = lambda key: 'pass' if ok[key] else 'FAIL'  # noqa: E731
    lines = [
        f'soak: {fig.duration_s:.0f} s, {fig.commands} commands matched to their state frame',
        '| figure | p50 | p99 | target | baseline (same run) | verdict |',
        '|---|---:|---:|---:|---|---|',
        f'| state age at command (VEHICLE_STATE frame -> THROTTLE_CMD) | '
        f'{fig.state_age_p50_ms:.2f} ms | {fig.state_age_p99_ms:.2f} ms | ≤ 15 ms | freshest '
        f'state on the bus: p50 {fig.freshest_state_age_p50_ms:.2f} / p99 '
        f'{fig.freshest_state_age_p99_ms:.2f} ms | {mark("state_age_p99_ms")} |',
        f'| transport share (VEHICLE_STATE frame -> tracker odom step) | '
        f'{fig.transport_p50_ms:.2f} ms | {fig.transport_p99_ms:.2f} ms | ≤ 2 ms | tracker '
        f'state_age_ms p99 {fig.tracker_state_age_p99_ms:.2f} ms | {mark("transport_p99_ms")} |',
        f'| tracker period jitter (period {fig.control_period_ms:.0f} ms) | | '
        f'{fig.jitter_p99_ms:.2f} ms | ≤ 5 ms | | {mark("jitter_p99_ms")} |',
        f'| ECU command timeouts | | {fig.ecu_timeouts} | 0 | bridge report timeouts '
        f'{fig.bridge_report_timeouts} | {mark("ecu_timeouts")} |',
        f'| planner deadline misses (solve > δ) | | {fig.planner_deadline_misses} | | '
        f'{fig.planner_cycles} cycles, solve p99 {fig.planner_solve_p99_ms:.1f} ms, '
        f'{fig.planner_fallbacks} fallbacks | |',
        '',
        '| node | CPU (% of one core) |', '|---|---:|',
        *[f'| {k} | {v:.1f} |' for k, v in sorted(fig.cpu_percent.items())],
    ]
    lines += [f'note: {n}' for n in fig.notes]
    return '\n'.join(lines)


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='eco-soak', description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=600.0, help='seconds (default 600)')
    parser.add_argument('--card', help='card (default config/cards/soak.yaml)')
    parser.add_argument('--output-dir', help='runs root (default $ECO_RUNS_DIR or ./runs)')
    parser.add_argument('--analyse', metavar='RUN_DIR', help='only analyse an existing run')
    parser.add_argument('--allow-network', action='store_true')
    opts = parser.parse_args(sys.argv[1:] if args is None else args)
    if opts.analyse:
        run_dir = Path(opts.analyse)
    else:
        card = opts.card or str(Path(__file__).resolve().parent.parent / 'config' / 'cards'
                                / 'soak.yaml')
        from eco_bringup.card import default_runs_dir, utc_stamp
        root = Path(opts.output_dir) if opts.output_dir else default_runs_dir()
        run_dir = (root / f'{utc_stamp()}-soak').resolve()
        argv = [sys.executable, '-m', 'eco_bringup.run_cli', card, '--run-dir', str(run_dir),
                '--set', f'run.limits.time_s={opts.duration}', '--no-eval']
        if opts.allow_network:
            argv.append('--allow-network')
        code = subprocess.call(argv)
        if code != 0:
            print(f'eco-soak: the soak run failed (eco-run exit {code}); figures from what '
                  'was recorded follow', file=sys.stderr)
    fig = analyse(run_dir)
    text = render(fig)
    (run_dir / 'soak.md').write_text(text + '\n')
    (run_dir / 'soak.json').write_text(json.dumps(asdict(fig), indent=2))
    print(text)
    print(f'eco-soak: figures in {run_dir / "soak.md"}')
    return 0 if all(fig.verdicts().values()) else 1


if __name__ == '__main__':
    sys.exit(main())
