"""Benchmarks of dbw_can_bridge, each beside its baseline from the same run.

    tools/netns-run eco-bench dbw [--calls 20000] [--repeats 3] [--no-bridge]
    tools/netns-run python -m dbw_can_bridge.bench [the same options]

1. codec encode/decode (counter + CRC + strict ranges) vs bare cantools encode/decode;
2. EcuCore simulated-time speed vs the real-time budget of a 10 ms tick;
3. dbw_ecu_sim report period (absolute deadlines) vs a relative-sleep loop doing the same work;
4. bridge latency, VEHICLE_STATE on CAN -> /vehicle/odom at a subscriber (two processes,
   isolated namespace, udp_multicast) vs the bare udp_multicast frame latency. It needs
   an isolated network: inside `tools/netns-run` (ECO_NETNS=1) it runs, elsewhere it is
   skipped with a line saying so.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
import timeit

import can
from eco_common.bench_figures import Headline, Stat, isolated_network
from eco_common.process_stop import KILL_WAIT_S, stop_group

from dbw_can_bridge.codec import DbwCodec
from dbw_can_bridge.ecu_sim import EcuSimProcess, load_settings, parse_args
from dbw_can_bridge.sim_harness import SimHarness
from dbw_can_bridge.transport import CanTransport, open_bus


def pct(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def bench_codec(n: int = 20000) -> dict[str, float]:
    """Seconds per call: ours and bare cantools, encode and decode (one timeit of n calls each)."""
    codec = DbwCodec()
    message = codec.db.get_message_by_name('THROTTLE_CMD')
    signals = {'PEDAL_CMD': 12.5, 'ENABLE': 1}
    # every signal of the frame, as cantools needs them (the codec fills the owned ones)
    full = {sig.name: 0 for sig in message.signals} | {'PEDAL_CMD': 12.5, 'ENABLE': 1,
                                                        'COUNTER': 3}
    frame = codec.encode('THROTTLE_CMD', signals, 3)
    data = bytes(frame.data)
    ours_enc = timeit.timeit(lambda: codec.encode('THROTTLE_CMD', signals, 3), number=n) / n
    base_enc = timeit.timeit(lambda: message.encode(full), number=n) / n
    loose_enc = timeit.timeit(lambda: message.encode(full, strict=False), number=n) / n
    ours_dec = timeit.timeit(lambda: codec.decode(frame), number=n) / n
    base_dec = timeit.timeit(lambda: message.decode(data), number=n) / n
    print(f'codec encode   {ours_enc * 1e6:6.1f} us/frame incl. range checks, counter, CRC   '
          f'(bare cantools encode {base_enc * 1e6:5.1f} us, strict=False {loose_enc * 1e6:5.1f} us)')
    print(f'codec decode   {ours_dec * 1e6:6.1f} us/frame incl. CRC, ranges   '
          f'(bare cantools decode {base_dec * 1e6:5.1f} us)')
    return {'encode': ours_enc, 'cantools_encode': base_enc, 'cantools_encode_loose': loose_enc,
            'decode': ours_dec, 'cantools_decode': base_dec}


def bench_core() -> float:
    """Wall seconds per simulated 10 ms tick."""
    h = SimHarness()
    h.engage()
    start = time.perf_counter()
    h.advance(20.0, pedal=30.0)
    wall = time.perf_counter() - start
    print(f'EcuCore        {wall / 2000 * 1e6:6.1f} us per 10 ms tick incl. reports and commands '
          f'= {20.0 / wall:5.0f}x real time   (budget: 10000 us)')
    return wall / 2000


def _periods(loop, seconds=3.0):
    channel = f'bench_{time.monotonic_ns()}'
    sim_bus, rx = open_bus(CanTransport('virtual', channel)), open_bus(CanTransport('virtual', channel))
    stop = threading.Event()
    thread = threading.Thread(target=loop, args=(sim_bus, stop), daemon=True)
    thread.start()
    times = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = rx.recv(0.05)
        if msg is not None and msg.arbitration_id == 0x1B2:
            times.append(msg.timestamp)
    stop.set()
    thread.join(2)
    sim_bus.shutdown()
    rx.shutdown()
    intervals = [b - a for a, b in zip(times, times[1:], strict=False)]
    return (times[-1] - times[0]) / (len(times) - 1), intervals


def bench_period(seconds: float = 3.0) -> dict[str, list[float]]:
    """Report intervals (s) of the deadline loop and of the relative-sleep baseline."""
    settings = load_settings(parse_args([]))

    def deadline_loop(bus, stop):
        sim = EcuSimProcess(settings, bus)
        threading.Thread(target=lambda: (stop.wait(), setattr(sim, 'running', False)),
                         daemon=True).start()
        sim.run()

    def relative_sleep_loop(bus, stop):
        h = SimHarness()
        t = 0.0
        while not stop.is_set():
            t += 0.01
            for msg in h.ecu.step(t):
                bus.send(msg)
            time.sleep(0.01)  # the naive loop: the period is 10 ms + the work + wake-up lag

    out = {}
    for key, name, loop in (('deadline', 'absolute deadlines (dbw_ecu_sim)', deadline_loop),
                            ('relative', 'relative sleep (baseline)', relative_sleep_loop)):
        mean, intervals = _periods(loop, seconds)
        out[key] = intervals
        print(f'report period  {name:34s} mean {mean * 1000:6.3f} ms  '
              f'p99 {pct(intervals, 0.99) * 1000:6.2f} ms  max {max(intervals) * 1000:6.2f} ms  '
              f'(nominal 10.000 ms)')
    return out


def bench_transport_baseline():
    group = CanTransport('udp_multicast', '239.74.163.9')
    tx, rx = open_bus(group), open_bus(group)
    lat = []
    for i in range(500):
        sent = time.time()
        tx.send(can.Message(arbitration_id=0x1B2, data=bytes([i % 256]) * 8, is_extended_id=False))
        msg = rx.recv(0.5)
        if msg is not None:
            lat.append(time.time() - sent)
        time.sleep(0.002)
    tx.shutdown()
    rx.shutdown()
    return lat


def bench_bridge_latency() -> tuple[dict, dict]:
    """dbw_ecu_sim, dbw_bridge_node and the probe as processes of this (isolated) network
    namespace; then the bare udp_multicast latency in a fresh process."""
    env = dict(os.environ, ECO_CAN_INTERFACE='udp_multicast', ECO_CAN_CHANNEL='239.74.163.2')
    procs = []
    try:
        for module, quiet in (('dbw_can_bridge.ecu_sim', {'stdout': subprocess.DEVNULL}),
                              ('dbw_can_bridge.bridge_node', {'stderr': subprocess.DEVNULL})):
            procs.append(subprocess.Popen([sys.executable, '-m', module], env=env,
                                          start_new_session=True, **quiet))
        probe = subprocess.run([sys.executable, '-m', 'dbw_can_bridge.bridge_probe'], env=env,
                               capture_output=True, text=True, timeout=120)
        result = json.loads(probe.stdout.strip().splitlines()[-1])
    finally:
        for proc in reversed(procs):
            stop_group(proc, ((signal.SIGTERM, 5.0), (signal.SIGKILL, KILL_WAIT_S)))
    baseline = subprocess.run([sys.executable, '-m', 'dbw_can_bridge.bench',
                               '--transport-baseline'], capture_output=True, text=True,
                              timeout=60)
    base = json.loads(baseline.stdout.strip().splitlines()[-1])
    print(f'bridge latency VEHICLE_STATE rx -> /vehicle/odom rx  p50 {result["latency_p50_ms"]:5.2f} ms  '
          f'p99 {result["latency_p99_ms"]:5.2f} ms  ({result["matched"]} samples; '
          f'bare udp_multicast p50 {base["p50_ms"]:5.3f} ms p99 {base["p99_ms"]:5.3f} ms)')
    print(f'bridge odom position vs ECU frames: max error {result["max_pos_err"] * 1000:.1f} mm')
    return result, base


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument('--calls', type=int, default=20000, help='codec calls per timeit')
    p.add_argument('--repeats', type=int, default=3, help='codec timeit repeats')
    p.add_argument('--period-seconds', type=float, default=3.0,
                   help='report-period measurement per loop')
    p.add_argument('--no-bridge', action='store_true',
                   help='skip the two-process bridge latency (the part that needs DDS)')
    p.add_argument('--transport-baseline', action='store_true', help=argparse.SUPPRESS)
    return p


def run_bench(ns) -> list[Headline]:
    """Prints every figure; returns codec encode/decode (mean ± std over the repeats), the
    ECU tick, the report period and the bridge latency, each beside its baseline."""
    runs = []
    for i in range(ns.repeats):
        if ns.repeats > 1:
            print(f'codec, repeat {i + 1} of {ns.repeats} ({ns.calls} calls each)')
        runs.append(bench_codec(ns.calls))

    def us(key: str, label: str = '') -> Stat:
        return Stat.mean_std([r[key] * 1e6 for r in runs], 'µs', label=label,
                             n_of=f'repeats of {ns.calls} calls')

    out = [Headline('dbw', 'codec encode THROTTLE_CMD (ranges, counter, CRC)', us('encode'),
                    us('cantools_encode', 'bare cantools strict')),
           Headline('dbw', 'codec decode THROTTLE_CMD (DLC, CRC, ranges)', us('decode'),
                    us('cantools_decode', 'bare cantools'))]
    tick = bench_core()
    out.append(Headline('dbw', 'EcuCore, one 10 ms tick',
                        Stat.value(tick * 1e6, 'µs', n=2000, n_of='ticks (mean)', digits=0),
                        Stat.value(10000, 'µs', label='real-time budget', n=2000,
                                   n_of='ticks (mean)', digits=0),
                        note=f'{0.01 / tick:.0f}× real time'))
    periods = bench_period(ns.period_seconds)
    out.append(Headline('dbw', 'dbw_ecu_sim report period (nominal 10 ms)',
                        Stat.median_p99([x * 1e3 for x in periods['deadline']], 'ms',
                                        n_of='periods', digits=3),
                        Stat.median_p99([x * 1e3 for x in periods['relative']], 'ms',
                                        label='relative sleep', n_of='periods', digits=3),
                        note=f'mean {statistics.fmean(periods["deadline"]) * 1e3:.3f} ms, '
                             f'relative sleep {statistics.fmean(periods["relative"]) * 1e3:.3f} ms'))
    if ns.no_bridge:
        return out
    if not isolated_network():
        print('bridge latency: skipped (it starts DDS processes: run inside tools/netns-run)')
        return out
    result, base = bench_bridge_latency()
    # the probe reports its percentiles only; N is its matched samples
    out.append(Headline('dbw', 'bridge latency VEHICLE_STATE → /vehicle/odom',
                        Stat('median_p99', 'ms', int(result['matched']),
                             result['latency_p50_ms'], result['latency_p99_ms'],
                             n_of='samples'),
                        Stat('median_p99', 'ms', base['n'], base['p50_ms'], base['p99_ms'],
                             label='bare udp_multicast', n_of='frames', digits=3)))
    return out


def main(args=None) -> int:
    ns = add_arguments(argparse.ArgumentParser(prog='python -m dbw_can_bridge.bench')).parse_args(args)
    if ns.transport_baseline:
        lat = bench_transport_baseline()
        print(json.dumps({'p50_ms': pct(lat, 0.5) * 1000, 'p99_ms': pct(lat, 0.99) * 1000,
                          'n': len(lat)}))
        return 0
    run_bench(ns)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
