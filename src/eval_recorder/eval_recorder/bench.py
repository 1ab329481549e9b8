"""Benchmarks of the recorder and the evaluator, each beside a baseline from the same run.

    tools/netns-run python -m eval_recorder.bench recorder [--rate 5000] [--seconds 10]
    python -m eval_recorder.bench eval [--seconds 60]
    tools/netns-run python -m eval_recorder.bench all

recorder: a publisher process sends Odometry (~700 bytes, sensor-data QoS, like
/vehicle/odom) at --rate to (a) eval_recorder_node and (b) a naive recorder that lets
rclpy deserialize every message and mcap-ros2-support re-encode it in the callback.
Printed per recorder: messages sent / recorded / dropped, achieved rate, and the
recorder's CPU % (of one core) over the publishing window, from /proc/<pid>/stat.
eval: eco-eval on a synthetic 60 s run (50 Hz odometry and accel, 10 Hz plans of 200
points, 10 Hz SPaT), in a fresh process, with and without plots; the baseline is the
same evaluation decoding every message with rclpy's deserialize_message.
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
    from mcap_ros2.writer import Writer
    from nav_msgs.msg import Odometry
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from eval_recorder.msg_definitions import message_definition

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
    from mcap.reader import make_reader
    total = 0
    queue_drops = gaps = '-'
    for f in ([path] if path.is_file() else sorted(path.glob('*.mcap'))):
        with open(f, 'rb') as handle:
            reader = make_reader(handle)
            summary = reader.get_summary()
            for meta in reader.iter_metadata():
                if meta.name == 'eco_recorder':
                    queue_drops = meta.metadata.get('dropped', '-')
                    gaps = meta.metadata.get('transport_gaps', '-')
        channels = {c.id: c.topic for c in summary.channels.values()}
        total += sum(n for cid, n in summary.statistics.channel_message_counts.items()
                     if channels.get(cid) == TOPIC)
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
        pub = subprocess.Popen([sys.executable, '-m', 'eval_recorder.bench', 'publish',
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


def bench_recorder(rate: float, seconds: float) -> list[dict]:
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'eval_recorder'
        results.append(_run_one('eval_recorder_node (raw, writer thread)', [
            sys.executable, '-m', 'eval_recorder.recorder_node', '--ros-args',
            '-p', f'output_dir:={bag}', '-p', f'topics:=[{TOPIC}]'], bag, rate, seconds))
        bag_d = Path(tmp) / 'eval_recorder_dds_default'
        results.append(_run_one('eval_recorder_node, Fast DDS default queues', [
            sys.executable, '-m', 'eval_recorder.recorder_node', '--ros-args',
            '-p', f'output_dir:={bag_d}', '-p', f'topics:=[{TOPIC}]'], bag_d, rate, seconds,
            {'ECO_RECORDER_DDS_PROFILE': 'off'}))
        bag_z = Path(tmp) / 'eval_recorder_zstd'
        results.append(_run_one('eval_recorder_node, zstd', [
            sys.executable, '-m', 'eval_recorder.recorder_node', '--ros-args',
            '-p', f'output_dir:={bag_z}', '-p', f'topics:=[{TOPIC}]',
            '-p', 'compression:=zstd'], bag_z, rate, seconds))
        naive = Path(tmp) / 'naive.mcap'
        results.append(_run_one('baseline: deserialize + mcap_ros2 re-encode', [
            sys.executable, '-m', 'eval_recorder.bench', 'naive-recorder', '--out',
            str(naive)], naive, rate, seconds))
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


def bench_eval(seconds: float) -> list[tuple[str, float, float]]:
    from eval_recorder.synthetic import SignalTiming, stop_and_go, write_synthetic_run

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        run = write_synthetic_run(Path(tmp) / 'run', duration=seconds, reference=stop_and_go(),
                                  executed=stop_and_go(wait=21.0),
                                  timing=SignalTiming(extension_s=2.0, extension_at=20.0))
        py = sys.executable
        rows.append(('eco-eval --no-plots', *_timed([py, '-m', 'eval_recorder.evaluate_cli',
                                                     str(run), '--no-plots'])))
        rows.append(('eco-eval (report + 3 PNG plots)',
                     *_timed([py, '-m', 'eval_recorder.evaluate_cli', str(run)])))
        rows.append(('baseline: rclpy deserialize_message decoding',
                     *_timed([py, '-m', 'eval_recorder.bench', 'eval-rclpy', str(run)])))
    print(f'\neco-eval on a synthetic {seconds:.0f} s run (fresh process, imports included)')
    print(f'{"variant":48} {"wall s":>7} {"CPU s":>6}')
    for name, wall, cpu in rows:
        print(f'{name:48} {wall:7.2f} {cpu:6.2f}')
    return rows


def eval_with_rclpy_decoding(run: str) -> int:
    """Baseline: the same evaluation, every message decoded by deserialize_message."""
    from eco_common.plan_msg import msg_to_trajectory
    from rclpy.serialization import deserialize_message

    from eval_recorder import bag_reader, fast_cdr
    from eval_recorder.evaluate import evaluate_run
    from eval_recorder.msg_definitions import message_class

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


def main(args=None) -> int:
    p = argparse.ArgumentParser(prog='python -m eval_recorder.bench')
    sub = p.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('recorder')
    r.add_argument('--rate', type=float, default=5000.0)
    r.add_argument('--seconds', type=float, default=10.0)
    e = sub.add_parser('eval')
    e.add_argument('--seconds', type=float, default=60.0)
    a = sub.add_parser('all')
    a.add_argument('--rate', type=float, default=5000.0)
    a.add_argument('--seconds', type=float, default=10.0)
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
        bench_recorder(ns.rate, ns.seconds)
    if ns.cmd in ('eval', 'all'):
        bench_eval(60.0 if ns.cmd == 'all' else ns.seconds)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
