"""Benchmarks of the recorder and the evaluator, each beside a baseline from the same run.

    tools/netns-run eco-bench recorder [--rate 5000] [--seconds 10] [--variants ...]
    eco-bench eval [--seconds 60] [--repeats 3]
    (the same: python -m eco_bringup.benchmarks.recorder_evaluator recorder|eval|all ...)

recorder: a publisher process sends Odometry (~700 bytes, sensor-data QoS, like
/vehicle/odom) at --rate to (a) eval_recorder_node and (b) a naive recorder that lets
rclpy deserialize every message and mcap-ros2-support re-encode it in the callback.
Printed per recorder: messages sent / recorded / dropped, achieved rate, and the
recorder's CPU % (of one core) over the publishing window, from /proc/<pid>/stat.
eval: eco-eval on a synthetic 60 s run (50 Hz odometry and accel, 10 Hz plans of 200
points, 10 Hz SPaT), in a fresh process, with and without plots; the baseline is the
same evaluation decoding every message with rclpy's deserialize_message.

It lives in eco_bringup because it measures the recorder node and the evaluator side by
side (eco_bringup may import every package; the recorder's package does not depend on
the evaluation).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

from eco_common.bench_figures import Headline, Stat
from eval_recorder.recorder_node import use_recorder_dds_profile

TOPIC = '/bench/odom'
CLK_TCK = os.sysconf('SC_CLK_TCK')


def _cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime


# -- processes ------------------------------------------------------------------------
def publish(rate: float, count: int) -> int:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data

    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    pub = node.create_publisher(Odometry, TOPIC, qos_profile_sensor_data)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            print('error: no subscriber', flush=True)
            return 3
        time.sleep(0.05)
    time.sleep(1.0)
    msg = Odometry()
    msg.header.frame_id = 'approach'
    msg.child_frame_id = 'base_link'
    print('start', flush=True)
    start = time.monotonic()
    for i in range(count):
        msg.pose.pose.position.x = float(i)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
        pub.publish(msg)
        wait = start + (i + 1) / rate - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    elapsed = time.monotonic() - start
    print(f'done {count} {count / elapsed:.1f}', flush=True)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def naive_recorder(out: str) -> int:
    """Baseline: typed subscription (rclpy deserializes) + mcap-ros2-support re-encoding."""
    import rclpy
    from eco_bag.msg_definitions import message_definition
    from mcap_ros2.writer import Writer
    from nav_msgs.msg import Odometry
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node('naive_recorder')
    handle = open(out, 'wb')
    writer = Writer(handle)
    definition = message_definition('nav_msgs/msg/Odometry')
    schema = writer.register_msgdef(definition.type_name, definition.text)

    def plain(value):
        # mcap-ros2-support encodes lists, not the numpy arrays rclpy uses for float64[N]
        if hasattr(value, 'get_fields_and_field_types'):
            return types.SimpleNamespace(**{name: plain(getattr(value, name))
                                            for name in value.get_fields_and_field_types()})
        if hasattr(value, 'tolist'):
            return value.tolist()
        return value

    def on_message(msg):
        writer.write_message(TOPIC, schema, plain(msg), time.time_ns())

    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Odometry, TOPIC, on_message, qos)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    writer.finish()
    handle.close()
    rclpy.try_shutdown()
    return 0


def _count(path: Path) -> tuple[int, str, str]:
    """Messages on TOPIC, the recorder's queue drops and transport gaps ('-': unknown)."""
    from eco_bag.bag_reader import read_summary
    total = 0
    queue_drops = gaps = '-'
    for f in ([path] if path.is_file() else sorted(path.glob('*.mcap'))):
        summary = read_summary(f)
        recorder = summary.metadata.get('eco_recorder', {})
        queue_drops = recorder.get('dropped', queue_drops)
        gaps = recorder.get('transport_gaps', gaps)
        total += summary.topic_counts.get(TOPIC, 0)
    return total, queue_drops, gaps


def _run_one(name: str, recorder_argv: list[str], output: Path, rate: float,
             seconds: float, recorder_env: dict | None = None) -> dict:
    count = int(rate * seconds)
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    rec = subprocess.Popen(recorder_argv, env={**env, **(recorder_env or {})}, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        time.sleep(1.5)
        # The 5 kHz publisher gets the recorder's deep-queue Fast DDS profile too: under
        # load a best-effort writer with the default 512 kB SHM segment loses samples on
        # its own side, which would be charged to whichever recorder is measured.
        pub_env = dict(env)
        use_recorder_dds_profile(pub_env)
        pub = subprocess.Popen([sys.executable, '-m', 'eco_bringup.benchmarks.recorder_evaluator', 'publish',
                                '--rate', str(rate), '--count', str(count)], env=pub_env,
                               stdout=subprocess.PIPE, text=True)
        line = pub.stdout.readline().strip()
        if line != 'start':
            raise RuntimeError(f'{name}: publisher did not start: {line}')
        cpu0, wall0 = _cpu_seconds(rec.pid), time.monotonic()
        done = pub.stdout.readline().split()
        cpu1, wall1 = _cpu_seconds(rec.pid), time.monotonic()
        pub.wait(30)
        time.sleep(1.0)
    finally:
        os.killpg(rec.pid, signal.SIGINT)
        rec.wait(60)
    recorded, queue_drops, gaps = _count(output)
    return {'name': name, 'sent': count, 'recorded': recorded, 'dropped': count - recorded,
            'queue_drops': queue_drops, 'gaps': gaps,
            'rate': float(done[2]) if len(done) > 2 else float('nan'),
            'cpu_pct': 100.0 * (cpu1 - cpu0) / max(wall1 - wall0, 1e-9)}


VARIANTS = ('raw', 'dds-default', 'zstd', 'baseline')


def _recorder_argv(bag: Path, *params: str) -> list[str]:
    argv = [sys.executable, '-m', 'eval_recorder.recorder_node', '--ros-args',
            '-p', f'output_dir:={bag}', '-p', f'topics:=[{TOPIC}]']
    for param in params:
        argv += ['-p', param]
    return argv


def bench_recorder(rate: float, seconds: float, variants=VARIANTS) -> list[dict]:
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if 'raw' in variants:
            results.append(_run_one('eval_recorder_node (raw, writer thread)',
                                    _recorder_argv(tmp / 'raw'), tmp / 'raw', rate, seconds))
            results[-1]['variant'] = 'raw'
        if 'dds-default' in variants:
            results.append(_run_one('eval_recorder_node, Fast DDS default queues',
                                    _recorder_argv(tmp / 'dds'), tmp / 'dds', rate, seconds,
                                    {'ECO_RECORDER_DDS_PROFILE': 'off'}))
            results[-1]['variant'] = 'dds-default'
        if 'zstd' in variants:
            results.append(_run_one('eval_recorder_node, zstd',
                                    _recorder_argv(tmp / 'zstd', 'compression:=zstd'),
                                    tmp / 'zstd', rate, seconds))
            results[-1]['variant'] = 'zstd'
        if 'baseline' in variants:
            naive = tmp / 'naive.mcap'
            results.append(_run_one('baseline: deserialize + mcap_ros2 re-encode', [
                sys.executable, '-m', 'eco_bringup.benchmarks.recorder_evaluator',
                'naive-recorder', '--out', str(naive)], naive, rate, seconds))
            results[-1]['variant'] = 'baseline'
    print(f'\nrecorder: Odometry at {rate:.0f} msg/s for {seconds:.0f} s '
          f'({os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f})')
    print('(dropped = sent - recorded; the recorder\'s own counters: "queue" = dropped in its '
          'queue, "gaps" = missing publisher sequence numbers, i.e. lost in transport)')
    print(f'{"recorder":48} {"sent":>7} {"recorded":>9} {"dropped":>8} {"queue":>6} '
          f'{"gaps":>6} {"msg/s":>8} {"CPU %":>6}')
    for r in results:
        print(f'{r["name"]:48} {r["sent"]:7d} {r["recorded"]:9d} {r["dropped"]:8d} '
              f'{r["queue_drops"]:>6} {r["gaps"]:>6} {r["rate"]:8.0f} {r["cpu_pct"]:6.0f}')
    return results


def _timed(argv: list[str]) -> tuple[float, float]:
    before = os.times()
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = os.times()
    return wall, (after.children_user - before.children_user
                  + after.children_system - before.children_system)


EVAL_NO_PLOTS = 'eco-eval --no-plots'
EVAL_PLOTS = 'eco-eval (report + 3 PNG plots)'
EVAL_BASELINE = 'baseline: rclpy deserialize_message decoding'


def bench_eval(seconds: float, repeats: int = 1) -> dict[str, list[tuple[float, float]]]:
    """{variant: [(wall s, CPU s) per repeat]}; the variants alternate within a repeat."""
    from eval_recorder.synthetic import SignalTiming, stop_and_go, write_synthetic_run

    py = sys.executable
    times: dict[str, list[tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        run = write_synthetic_run(Path(tmp) / 'run', duration=seconds, reference=stop_and_go(),
                                  executed=stop_and_go(wait=21.0),
                                  timing=SignalTiming(extension_s=2.0, extension_at=20.0))
        variants = (
            (EVAL_NO_PLOTS, [py, '-m', 'eco_eval.evaluate_cli', str(run), '--no-plots']),
            (EVAL_PLOTS, [py, '-m', 'eco_eval.evaluate_cli', str(run)]),
            (EVAL_BASELINE, [py, '-m', 'eco_bringup.benchmarks.recorder_evaluator',
                             'eval-rclpy', str(run)]))
        for _ in range(repeats):
            for name, argv in variants:
                times.setdefault(name, []).append(_timed(argv))
    print(f'\neco-eval on a synthetic {seconds:.0f} s run (fresh process, imports included), '
          f'{repeats} repeat(s), load average {os.getloadavg()[0]:.1f}')
    print(f'{"variant":48} {"wall s":>7} {"CPU s":>6}')
    for name, runs in times.items():
        for wall, cpu in runs:
            print(f'{name:48} {wall:7.2f} {cpu:6.2f}')
    return times


def eval_with_rclpy_decoding(run: str) -> int:
    """Baseline: the same evaluation, every message decoded by deserialize_message."""
    from eco_bag.msg_definitions import message_class
    from eco_common.plan_msg import msg_to_trajectory
    from eco_eval.evaluate import evaluate_run
    from rclpy.serialization import deserialize_message

    from eco_bag import bag_reader, fast_cdr

    def typed(type_name):
        return lambda data: deserialize_message(data, message_class(type_name))

    def odom(data):
        m = typed('nav_msgs/msg/Odometry')(data)
        return (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.pose.pose.position.x,
                m.twist.twist.linear.x)

    def accel(data):
        m = typed('geometry_msgs/msg/AccelStamped')(data)
        return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.accel.linear.x

    fast_cdr.odometry, fast_cdr.accel_stamped = odom, accel
    bag_reader._plan_from_cdr = lambda data: msg_to_trajectory(
        typed('trajectory_msgs/msg/JointTrajectory')(data))
    evaluate_run(bag_reader.load_run(run))
    return 0


def add_recorder_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument('--rate', type=float, default=5000.0, help='Odometry messages per second')
    p.add_argument('--seconds', type=float, default=10.0, help='publishing time per variant')
    p.add_argument('--variants', nargs='+', choices=VARIANTS, default=list(VARIANTS),
                   help='recorders to measure (default: all four)')
    return p


def add_eval_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument('--seconds', type=float, default=60.0, help='length of the synthetic run')
    p.add_argument('--repeats', type=int, default=3, help='fresh processes per variant')
    return p


def run_recorder(ns) -> list[Headline]:
    """The recorder benchmark (needs an isolated network: tools/netns-run); prints its
    table and returns the recorded-of-sent and CPU figures beside the naive baseline."""
    results = {r['variant']: r for r in bench_recorder(ns.rate, ns.seconds, ns.variants)}
    base = results.get('baseline')
    rows = []
    for key, r in results.items():
        if key == 'baseline':
            continue
        sent = f'Odometry at {ns.rate:.0f} msg/s for {ns.seconds:g} s'
        rows.append(Headline(
            'recorder', f'{r["name"]}: recorded of {r["sent"]} sent ({sent})',
            Stat.value(r['recorded'], 'msgs', digits=0),
            Stat.value(base['recorded'], 'msgs', label='deserialize + re-encode', digits=0)
            if base else None,
            note=f'{r["dropped"]} dropped, CPU {r["cpu_pct"]:.0f} %'))
    if base and not rows:
        rows.append(Headline('recorder', f'baseline only: recorded of {base["sent"]} sent',
                             Stat.value(base['recorded'], 'msgs', digits=0)))
    return rows


def run_eval(ns) -> list[Headline]:
    """The evaluator benchmark; returns eco-eval's wall time with and without plots beside
    the rclpy-decoding baseline, mean ± std over the repeats."""
    times = bench_eval(ns.seconds, ns.repeats)

    def wall(name: str, label: str = '') -> Stat:
        return Stat.mean_std([w for w, _cpu in times[name]], 's', label=label)

    baseline = wall(EVAL_BASELINE, 'rclpy decoding')
    return [Headline('eval', f'eco-eval, {ns.seconds:g} s run, 3 PNG plots: wall',
                     wall(EVAL_PLOTS), baseline),
            Headline('eval', f'eco-eval, {ns.seconds:g} s run, --no-plots: wall',
                     wall(EVAL_NO_PLOTS), baseline)]


def main(args=None) -> int:
    p = argparse.ArgumentParser(prog='python -m eco_bringup.benchmarks.recorder_evaluator')
    sub = p.add_subparsers(dest='cmd', required=True)
    add_recorder_arguments(sub.add_parser('recorder', help='recorder at 5 kHz (netns-run)'))
    add_eval_arguments(sub.add_parser('eval', help='eco-eval on a synthetic run'))
    a = add_recorder_arguments(sub.add_parser('all', help='recorder, then eval'))
    a.add_argument('--repeats', type=int, default=3)
    pp = sub.add_parser('publish')
    pp.add_argument('--rate', type=float, required=True)
    pp.add_argument('--count', type=int, required=True)
    n = sub.add_parser('naive-recorder')
    n.add_argument('--out', required=True)
    er = sub.add_parser('eval-rclpy')
    er.add_argument('run')
    ns = p.parse_args(args)
    if ns.cmd == 'publish':
        return publish(ns.rate, ns.count)
    if ns.cmd == 'naive-recorder':
        return naive_recorder(ns.out)
    if ns.cmd == 'eval-rclpy':
        return eval_with_rclpy_decoding(ns.run)
    if ns.cmd in ('recorder', 'all'):
        run_recorder(ns)
    if ns.cmd == 'eval':
        run_eval(ns)
    if ns.cmd == 'all':
        run_eval(argparse.Namespace(seconds=60.0, repeats=ns.repeats))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
