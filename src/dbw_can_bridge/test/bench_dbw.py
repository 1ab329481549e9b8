"""Benchmarks of dbw_can_bridge, each beside its baseline from the same run.

    tools/netns-run python src/dbw_can_bridge/test/bench_dbw.py

1. codec encode/decode (counter + CRC + strict ranges) vs bare cantools encode/decode;
2. EcuCore simulated-time speed vs the real-time budget of a 10 ms tick;
3. dbw_ecu_sim report period (absolute deadlines) vs a relative-sleep loop doing the same work;
4. bridge latency, VEHICLE_STATE on CAN -> /vehicle/odom at a subscriber (two processes,
   isolated namespace, udp_multicast) vs the bare udp_multicast frame latency.
"""
from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
import timeit
from pathlib import Path

import can
from dbw_can_bridge.codec import DbwCodec
from dbw_can_bridge.ecu_sim import EcuSimProcess, load_settings, parse_args
from dbw_can_bridge.sim_harness import SimHarness
from dbw_can_bridge.transport import CanTransport, open_bus

ROOT = Path(__file__).resolve().parents[3]


def pct(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def bench_codec():
    codec = DbwCodec()
    message = codec.db.get_message_by_name('THROTTLE_CMD')
    signals = {'PEDAL_CMD': 12.5, 'ENABLE': 1}
    # every signal of the frame, as cantools needs them (the codec fills the owned ones)
    full = {sig.name: 0 for sig in message.signals} | {'PEDAL_CMD': 12.5, 'ENABLE': 1,
                                                        'COUNTER': 3}
    frame = codec.encode('THROTTLE_CMD', signals, 3)
    data = bytes(frame.data)
    n = 20000
    ours_enc = timeit.timeit(lambda: codec.encode('THROTTLE_CMD', signals, 3), number=n) / n
    base_enc = timeit.timeit(lambda: message.encode(full), number=n) / n
    loose_enc = timeit.timeit(lambda: message.encode(full, strict=False), number=n) / n
    ours_dec = timeit.timeit(lambda: codec.decode(frame), number=n) / n
    base_dec = timeit.timeit(lambda: message.decode(data), number=n) / n
    print(f'codec encode   {ours_enc * 1e6:6.1f} us/frame incl. range checks, counter, CRC   '
          f'(bare cantools encode {base_enc * 1e6:5.1f} us, strict=False {loose_enc * 1e6:5.1f} us)')
    print(f'codec decode   {ours_dec * 1e6:6.1f} us/frame incl. CRC, ranges   '
          f'(bare cantools decode {base_dec * 1e6:5.1f} us)')


def bench_core():
    h = SimHarness()
    h.engage()
    start = time.perf_counter()
    h.advance(20.0, pedal=30.0)
    wall = time.perf_counter() - start
    print(f'EcuCore        {wall / 2000 * 1e6:6.1f} us per 10 ms tick incl. reports and commands '
          f'= {20.0 / wall:5.0f}x real time   (budget: 10000 us)')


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


def bench_period():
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

    for name, loop in (('absolute deadlines (dbw_ecu_sim)', deadline_loop),
                       ('relative sleep (baseline)', relative_sleep_loop)):
        mean, intervals = _periods(loop)
        print(f'report period  {name:34s} mean {mean * 1000:6.3f} ms  '
              f'p99 {pct(intervals, 0.99) * 1000:6.2f} ms  max {max(intervals) * 1000:6.2f} ms  '
              f'(nominal 10.000 ms)')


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


def bench_bridge_latency():
    sys.path.insert(0, str(ROOT / 'tools'))
    from eco_isolation import IsolatedNetwork
    net = IsolatedNetwork()
    env = {'ECO_CAN_INTERFACE': 'udp_multicast', 'ECO_CAN_CHANNEL': '239.74.163.2'}
    try:
        net.popen(net.python('-m', 'dbw_can_bridge.ecu_sim'), env=env,
                  stdout=subprocess.DEVNULL)
        net.popen(net.python('-m', 'dbw_can_bridge.bridge_node'), env=env,
                  stderr=subprocess.DEVNULL)
        probe = net.run(net.python(str(Path(__file__).with_name('bridge_probe.py'))), env=env,
                        timeout=120)
        result = json.loads(probe.stdout.strip().splitlines()[-1])
        baseline = net.run(net.python(__file__, '--transport-baseline'), timeout=60)
        base = json.loads(baseline.stdout.strip().splitlines()[-1])
    finally:
        net.close()
    print(f'bridge latency VEHICLE_STATE rx -> /vehicle/odom rx  p50 {result["latency_p50_ms"]:5.2f} ms  '
          f'p99 {result["latency_p99_ms"]:5.2f} ms  ({result["matched"]} samples; '
          f'bare udp_multicast p50 {base["p50_ms"]:5.3f} ms p99 {base["p99_ms"]:5.3f} ms)')
    print(f'bridge odom position vs ECU frames: max error {result["max_pos_err"] * 1000:.1f} mm')


if __name__ == '__main__':
    if '--transport-baseline' in sys.argv:
        lat = bench_transport_baseline()
        print(json.dumps({'p50_ms': pct(lat, 0.5) * 1000, 'p99_ms': pct(lat, 0.99) * 1000}))
        sys.exit(0)
    bench_codec()
    bench_core()
    bench_period()
    bench_bridge_latency()
