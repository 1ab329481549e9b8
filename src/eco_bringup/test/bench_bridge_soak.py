"""Bridge soak: dbw_ecu_sim + dbw_bridge_node for a long time, counting /vehicle/odom gaps.

    tools/netns-run python src/eco_bringup/test/bench_bridge_soak.py --duration 600

Run inside the isolated namespace (tools/netns-run, or the isolated_net fixture). This
process plays the tracker on CAN (THROTTLE_CMD/BRAKE_CMD every 20 ms, /dbw/enable), so
the ECU is ACTIVE as in a test run, and watches two streams:
- /vehicle/odom, by each message's DDS source timestamp (the bridge's own write time,
  stamped by the middleware in the bridge process): a gap between two consecutive writes
  is a bridge stall, whatever this monitor process was doing at the time;
- VEHICLE_STATE on CAN, by kernel receive time: the baseline, what the bridge was fed.
An odom gap over --gap-ms with no VEHICLE_STATE gap around it is the bridge's own stall.

--trace starts the bridge through a bootstrap with probes (how the 334 ms stall was diagnosed):
garbage collections, and each late publication with the receive thread's CPU run-queue
wait, the publish time and the collection time since the previous one.
Prints one JSON document on stdout (the last line).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time

import rclpy
from dbw_can_bridge.codec import DbwCodec, Decoded, RollingCounter
from dbw_can_bridge.protocol import SYSTEM_RPT, VEHICLE_STATE
from dbw_can_bridge.transport import open_bus, resolve_transport
from eco_common.realtime import ensure_thread_rt_priority, scheduling_env
from nav_msgs.msg import Odometry
from std_srvs.srv import SetBool

from eco_common import topics

COMMAND_PERIOD_S = 0.02
HOLD_DECEL = 1.0  # m/s^2: the stand-in tracker holds the (frozen) car while ACTIVE

TRACE_BOOTSTRAP = r'''
# The bridge with probes (the stall diagnosis): garbage collections, and every VEHICLE_STATE
# published late. For each late one: how long the receive thread waited on the CPU run
# queue (/proc schedstat) since the previous frame, how long the publish itself took, and
# whether a collection ran meanwhile. Waiting on the run queue means the host did not
# schedule the thread; late without it means it was blocked inside the process.
import gc, sys, threading, time
from dbw_can_bridge import bridge_node
_gc = {'t': 0.0, 'ms': 0.0}
def _cb(phase, info):
    if phase == 'start':
        _gc['t'] = time.perf_counter()
        return
    ms = (time.perf_counter() - _gc['t']) * 1e3
    _gc['ms'] += ms
    if info['generation'] == 2 or ms > 5.0:
        print(f'[gc] t={time.time():.3f} gen={info["generation"]} ms={ms:.1f} '
              f'collected={info["collected"]}', file=sys.stderr, flush=True)
gc.callbacks.append(_cb)
def _wait_ns():
    with open(f'/proc/self/task/{threading.get_native_id()}/schedstat') as f:
        return int(f.read().split()[1])
_state = {}
_publish = bridge_node.DbwBridgeNode._publish_odom
def _traced(self, sample):
    wait, gc_ms = _wait_ns(), _gc['ms']
    t0 = time.time()
    _publish(self, sample)
    t1 = time.time()
    prev = _state.get('prev')
    _state['prev'] = (t1, wait, gc_ms)
    late = t0 - sample.t
    if prev is not None and (t1 - prev[0] > 0.03 or late > 0.03):
        print(f'[late] t={t0:.3f} since_prev_ms={(t1 - prev[0]) * 1e3:.1f} '
              f'late_ms={late * 1e3:.1f} publish_ms={(t1 - t0) * 1e3:.1f} '
              f'runqueue_ms={(wait - prev[1]) * 1e-6:.1f} gc_ms={gc_ms - prev[2]:.1f}',
              file=sys.stderr, flush=True)
bridge_node.DbwBridgeNode._publish_odom = _traced
sys.exit(bridge_node.main(sys.argv[1:] or None))
'''


def gaps(times: list[float], threshold_s: float) -> list[tuple[float, float]]:
    """(start, length) of every interval between consecutive times longer than threshold."""
    ordered = sorted(times)
    return [(a, b - a) for a, b in zip(ordered, ordered[1:], strict=False) if b - a > threshold_s]


def covered(gap: tuple[float, float], baseline: list[tuple[float, float]],
            slack_s: float = 0.02) -> bool:
    """True when a baseline gap overlaps this gap (the input stopped, not the bridge)."""
    start, length = gap
    return any(b0 < start + length + slack_s and b0 + bl > start - slack_s
               for b0, bl in baseline)


class Monitor:
    def __init__(self):
        self.codec = DbwCodec()
        self.bus = open_bus(resolve_transport())
        self.node = rclpy.create_node('bridge_soak_monitor')
        self.odom_src: list[float] = []
        self.vs_rx: list[float] = []
        self.ecu_states: list[tuple[float, int]] = []
        self.enable_bits = False
        self.running = True
        self.node.create_subscription(Odometry, topics.ODOM, self.on_odom,
                                      topics.qos_for(topics.ODOM))
        self.client = self.node.create_client(SetBool, topics.DBW_ENABLE_SERVICE)
        self._threads = [threading.Thread(target=self.rx_loop, daemon=True),
                         threading.Thread(target=self.tx_loop, daemon=True)]
        for th in self._threads:
            th.start()

    def on_odom(self, msg, info):
        self.odom_src.append(info['source_timestamp'] * 1e-9)

    def rx_loop(self):
        while self.running:
            msg = self.bus.recv(0.1)
            if msg is None:
                continue
            if msg.arbitration_id == VEHICLE_STATE:
                self.vs_rx.append(msg.timestamp or time.time())
            elif msg.arbitration_id == SYSTEM_RPT:
                got = self.codec.decode(msg)
                if isinstance(got, Decoded):
                    state = got.signals['STATE']
                    if not self.ecu_states or self.ecu_states[-1][1] != state:
                        self.ecu_states.append((time.time(), state))

    def tx_loop(self):
        throttle, brake = RollingCounter(), RollingCounter()
        next_t = time.monotonic()
        while self.running:
            self.bus.send(self.codec.encode('THROTTLE_CMD', {
                'PEDAL_CMD': 0.0, 'ENABLE': self.enable_bits}, throttle.next()))
            self.bus.send(self.codec.encode('BRAKE_CMD', {
                'DECEL_CMD': HOLD_DECEL if self.enable_bits else 0.0,
                'ENABLE': self.enable_bits}, brake.next()))
            next_t += COMMAND_PERIOD_S
            time.sleep(max(0.0, next_t - time.monotonic()))

    def spin_for(self, seconds: float, until=None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
            if until is not None and until():
                return True
        return until is None

    def enable(self) -> tuple[bool, str]:
        self.spin_for(20.0, self.client.service_is_ready)
        self.spin_for(1.0)  # READY needs the command stream for a few periods
        future = self.client.call_async(SetBool.Request(data=True))
        self.spin_for(10.0, future.done)
        result = future.result() if future.done() else None
        if result is not None and result.success:
            self.enable_bits = True
        return (result.success, result.message) if result else (False, 'no response')

    def close(self):
        self.running = False
        for th in self._threads:
            th.join(timeout=1.0)
        self.bus.shutdown()
        self.node.destroy_node()


def summarise(mon: Monitor, t_active: float, gap_s: float) -> dict:
    odom = [t for t in mon.odom_src if t >= t_active]
    vs = [t for t in mon.vs_rx if t >= t_active]
    odom_gaps, vs_gaps = gaps(odom, gap_s), gaps(vs, gap_s)
    own = [g for g in odom_gaps if not covered(g, vs_gaps)]
    intervals = sorted(b - a for a, b in zip(odom, odom[1:], strict=False))

    def pct(q):
        return round(intervals[min(len(intervals) - 1, int(q * len(intervals)))] * 1e3, 2) \
            if intervals else None

    return {
        'duration_s': round(odom[-1] - odom[0], 1) if len(odom) > 1 else 0.0,
        'odom': len(odom), 'vehicle_state': len(vs),
        'gap_threshold_ms': gap_s * 1e3,
        'odom_gaps': len(odom_gaps), 'bridge_gaps': len(own), 'input_gaps': len(vs_gaps),
        'worst_gaps_ms': sorted((round(g[1] * 1e3, 1) for g in odom_gaps), reverse=True)[:5],
        'bridge_gap_times': [round(g[0] - t_active, 3) for g in own][:10],
        'odom_interval_p50_ms': pct(0.5), 'odom_interval_p99_ms': pct(0.99),
        'odom_interval_p9999_ms': pct(0.9999),
        'odom_interval_max_ms': round(intervals[-1] * 1e3, 2) if intervals else None,
        'ecu_state_changes': len(mon.ecu_states),
        'ecu_final_state': mon.ecu_states[-1][1] if mon.ecu_states else None,
    }


def _start(name: str, argv: list[str], log_path: str | None,
           rt_priority: int, pythonpath: str | None = None) -> subprocess.Popen:
    err = open(log_path, 'w') if log_path else subprocess.DEVNULL  # noqa: SIM115
    env = {**os.environ, **scheduling_env(rt_priority, 0)}  # as eco-run starts the control path
    if pythonpath:
        env['PYTHONPATH'] = os.pathsep.join(p for p in (pythonpath, env.get('PYTHONPATH')) if p)
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, env=env,
                            start_new_session=True)
    return proc


# A busy process at the control path's priority: the contention behind the bridge stall
# (another SCHED_RR thread of equal priority holding a CPU, e.g. a tracker converting a plan
# or collecting garbage, or another bench's control path on the same host).
HOG = r'''
import sys, time
from eco_common.realtime import apply_own_scheduling
apply_own_scheduling()
burst, period = float(sys.argv[1]), float(sys.argv[2])
while True:
    end = time.monotonic() + burst
    while time.monotonic() < end:
        pass
    time.sleep(period - burst)
'''


def _stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    return proc.returncode


def main(args=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=600.0, help='seconds ACTIVE')
    parser.add_argument('--gap-ms', type=float, default=50.0)
    parser.add_argument('--trace', action='store_true', help='run the bridge with probes '
                        '(collections, late publications, run-queue waits) on its stderr')
    parser.add_argument('--rt-priority', type=int, default=10,
                        help='SCHED_RR priority of the ECU sim and the bridge, as eco-run '
                        'gives the control path (0: normal scheduling)')
    parser.add_argument('--ecu-rt-priority', type=int, default=20,
                        help='SCHED_RR priority of the ECU sim and of this monitor (default '
                        '20: above every bench process; on a car the ECU is its own device, '
                        'so its stalls are not the bridge\'s; 0: normal scheduling)')
    parser.add_argument('--hogs', type=int, default=0,
                        help='busy processes at --rt-priority (contention; default none)')
    parser.add_argument('--hog-rt-priority', type=int, help='their SCHED_RR priority '
                        '(default --rt-priority; 0: normal scheduling, a loaded host)')
    parser.add_argument('--bridge-rt-priority', type=int, help='the bridge process\'s '
                        'SCHED_RR priority (default --rt-priority; 0: normal scheduling)')
    parser.add_argument('--hog-burst-ms', type=float, default=120.0)
    parser.add_argument('--hog-period-ms', type=float, default=1000.0)
    parser.add_argument('--bridge-param', action='append', default=[], metavar='NAME:=VALUE',
                        help='a dbw_bridge_node parameter (repeatable)')
    parser.add_argument('--ecu-path', help='run the ECU sim from this source tree (put '
                        'first on its PYTHONPATH), e.g. a released dbw_can_bridge')
    parser.add_argument('--ecu-config', help='dbw_ecu_sim --config (default: its own)')
    parser.add_argument('--log-dir', help='write the bridge and ECU stderr here')
    opts = parser.parse_args(args)
    os.environ.setdefault('ECO_CAN_INTERFACE', 'udp_multicast')
    logs = opts.log_dir
    if logs:
        os.makedirs(logs, exist_ok=True)
    bridge_argv = ([sys.executable, '-c', TRACE_BOOTSTRAP] if opts.trace
                   else [sys.executable, '-m', 'dbw_can_bridge.bridge_node'])
    ecu = _start('ecu', [sys.executable, '-m', 'dbw_can_bridge.ecu_sim',
                  *(['--config', opts.ecu_config] if opts.ecu_config else [])],
                 logs and os.path.join(logs, 'ecu.log'), opts.ecu_rt_priority, opts.ecu_path)
    if opts.bridge_param:
        bridge_argv += ['--ros-args', *[a for p in opts.bridge_param for a in ('-p', p)]]
    hog_rt = opts.rt_priority if opts.hog_rt_priority is None else opts.hog_rt_priority
    hogs = [_start(f'hog {i}', [sys.executable, '-c', HOG, str(opts.hog_burst_ms * 1e-3),
                                str(opts.hog_period_ms * 1e-3)], None, hog_rt)
            for i in range(opts.hogs)]
    bridge_rt = opts.rt_priority if opts.bridge_rt_priority is None else opts.bridge_rt_priority
    bridge = _start('bridge', bridge_argv, logs and os.path.join(logs, 'bridge.log'), bridge_rt)
    if opts.ecu_rt_priority:
        # The monitor plays the tracker on CAN: a monitor left to normal scheduling loses
        # best-effort samples whenever real-time threads hold both CPUs (its own losses are
        # not bridge gaps) and its command stream stalls (the ECU disengages). Set before
        # rclpy starts the middleware's threads, which inherit it.
        print(f'monitor: {ensure_thread_rt_priority(opts.ecu_rt_priority)}', file=sys.stderr)
    rclpy.init()
    mon = Monitor()
    out: dict = {}
    try:
        if not mon.spin_for(40.0, lambda: len(mon.odom_src) > 20):
            out['error'] = 'no /vehicle/odom from the bridge'
        else:
            out['enable'] = mon.enable()
            t_active = time.time()
            mon.spin_for(opts.duration)
            out.update(summarise(mon, t_active, opts.gap_ms * 1e-3))
    finally:
        mon.close()
        rclpy.try_shutdown()
        for hog in hogs:
            _stop(hog)
        out['bridge_exit'] = _stop(bridge)
        out['ecu_exit'] = _stop(ecu)
    print(json.dumps(out))
    return 0 if out.get('bridge_gaps') == 0 and out.get('enable', [False])[0] else 1


if __name__ == '__main__':
    sys.exit(main())
