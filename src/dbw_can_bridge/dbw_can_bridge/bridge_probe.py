"""Probe process for the two-process test and the bridge-latency benchmark: plays the
tracker on CAN and watches ROS (`python -m dbw_can_bridge.bridge_probe`).

Run inside the isolated namespace beside dbw_ecu_sim and dbw_bridge_node. It sends
THROTTLE_CMD/BRAKE_CMD every 20 ms, calls /dbw/enable, drives, disables, and compares
every /vehicle/odom message with the VEHICLE_STATE/ODOMETRY frames it saw itself.
Prints one JSON document on stdout.
"""
from __future__ import annotations

import bisect
import json
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from eco_common.time_util import to_sec
from nav_msgs.msg import Odometry
from std_srvs.srv import SetBool

from dbw_can_bridge.codec import DbwCodec, Decoded
from dbw_can_bridge.transport import open_bus, resolve_transport
from eco_common import topics

DRIVE_PEDAL = 30.0
DRIVE_S = 3.0


class Probe:
    def __init__(self):
        self.codec = DbwCodec()
        self.bus = open_bus(resolve_transport())
        self.lock = threading.Lock()
        self.vs = []  # (rx time, speed)
        self.odo = []  # (rx time, distance)
        self.ecu_state = None
        self.pedal = 0.0
        self.enable_bits = False
        self.streaming = False  # the tracker stand-in starts silent
        self.running = True
        self.rejected = 0
        self.node = rclpy.create_node('dbw_probe')
        self.odom = []  # (arrival, stamp, x, v, frame_id)
        self.status = []
        self.node.create_subscription(Odometry, topics.ODOM, self.on_odom,
                                      topics.qos_for(topics.ODOM))
        self.node.create_subscription(DiagnosticArray, topics.DBW_STATUS, self.on_status,
                                      topics.qos_for(topics.DBW_STATUS))
        self.client = self.node.create_client(SetBool, topics.DBW_ENABLE_SERVICE)
        threading.Thread(target=self.rx_loop, daemon=True).start()
        threading.Thread(target=self.tx_loop, daemon=True).start()

    def now(self):
        return time.time()

    def on_odom(self, msg):
        self.odom.append((self.now(), to_sec(msg.header.stamp), msg.pose.pose.position.x,
                          msg.twist.twist.linear.x, msg.header.frame_id))

    def on_status(self, msg):
        st = msg.status[0]
        self.status.append((st.name, int.from_bytes(st.level, 'little') if isinstance(
            st.level, bytes) else int(st.level), {kv.key: kv.value for kv in st.values}))

    def rx_loop(self):
        # no counter check: a report the ECU dropped after a stall is a counter skip, and
        # the bridge still uses the frames around it, so the probe must keep them too
        while self.running:
            msg = self.bus.recv(0.1)
            if msg is None:
                continue
            # kernel receive time: immune to this process's own scheduling delays
            t = msg.timestamp or self.now()
            got = self.codec.decode(msg)
            if not isinstance(got, Decoded):
                if msg.arbitration_id >= 0x1B0:
                    self.rejected += 1
                continue
            with self.lock:
                if got.name == 'VEHICLE_STATE':
                    self.vs.append((t, got.signals['SPEED']))
                elif got.name == 'ODOMETRY':
                    self.odo.append((t, got.signals['DISTANCE'], got.signals['HELD']))
                elif got.name == 'SYSTEM_RPT':
                    self.ecu_state = got.signals['STATE']

    def tx_loop(self):
        throttle = self.codec.new_counter('THROTTLE_CMD')
        brake = self.codec.new_counter('BRAKE_CMD')
        next_t = time.monotonic()
        while self.running:
            if not self.streaming:
                time.sleep(0.02)
                next_t = time.monotonic()
                continue
            self.bus.send(self.codec.encode('THROTTLE_CMD', {
                'PEDAL_CMD': self.pedal, 'ENABLE': self.enable_bits}, throttle.next()))
            self.bus.send(self.codec.encode('BRAKE_CMD', {
                'DECEL_CMD': 0.0, 'ENABLE': self.enable_bits}, brake.next()))
            next_t += 0.02
            time.sleep(max(0.0, next_t - time.monotonic()))

    def spin_until(self, predicate, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
            if predicate():
                return True
        return False

    def call(self, value, timeout=10.0):
        future = self.client.call_async(SetBool.Request(data=value))
        self.spin_until(future.done, timeout)
        result = future.result() if future.done() else None
        return (result.success, result.message) if result else (False, 'no response')

    def compare(self):
        """Every odom vs the frames the probe saw: speed equal, position within tolerance."""
        with self.lock:
            vs_t = [t for t, _ in self.vs]
            odo_t = [entry[0] for entry in self.odo]
            vs, odo = list(self.vs), list(self.odo)
        speed_err, pos_err, latency, unmatched, worst = [], [], [], 0, []
        for arrival, stamp, x, v, _ in self.odom:
            # the bridge stamps with the frame's kernel receive time: the same datagram's
            # time at this probe's socket is within microseconds of it
            i = bisect.bisect_left(vs_t, stamp - 0.0005)
            if i >= len(vs) or abs(vs[i][0] - stamp) > 0.0005 or vs[i][1] != v:
                unmatched += 1
                continue
            t_frame = vs[i][0]
            speed_err.append(0.0)
            latency.append(arrival - t_frame)
            k = bisect.bisect_right(odo_t, t_frame) - 1
            if k >= 0:
                moved = 0.0 if odo[k][2] else v * (t_frame - odo[k][0])
                pos_err.append(abs(x - (odo[k][1] + moved)))
                worst.append((pos_err[-1], x, odo[k][1], odo[k][2], v, t_frame - odo[k][0],
                              stamp))
        latency.sort()

        def pct(q):
            return latency[min(len(latency) - 1, int(q * len(latency)))] if latency else None

        return {'matched': len(speed_err), 'unmatched': unmatched,
                'max_pos_err': max(pos_err) if pos_err else None,
                'worst': sorted(worst, reverse=True)[:3],
                'latency_p50_ms': pct(0.5) * 1000 if latency else None,
                'latency_p99_ms': pct(0.99) * 1000 if latency else None}


def main():
    rclpy.init()
    probe = Probe()
    out = {}
    try:
        out['odom_seen'] = probe.spin_until(lambda: len(probe.odom) > 20, 40.0)
        probe.spin_until(lambda: probe.client.service_is_ready(), 20.0)
        # without a controller streaming commands the ECU must refuse, and the service say so
        out['enable_without_tracker'] = probe.call(True)
        out['state_without_tracker'] = probe.ecu_state
        probe.streaming = True
        out['ready'] = probe.spin_until(lambda: probe.ecu_state == 1, 5.0)
        held = [o for o in probe.odom]
        out['held_x'] = sorted({round(o[2], 3) for o in held})
        out['held_v'] = sorted({round(o[3], 3) for o in held})
        out['frame_ids'] = sorted({o[4] for o in held})
        out['enable'] = probe.call(True)
        first_status = len(probe.status)
        probe.enable_bits = True
        probe.pedal = DRIVE_PEDAL
        start_x = probe.odom[-1][2]
        probe.spin_until(lambda: False, DRIVE_S)
        probe.pedal = 0.0
        probe.spin_until(lambda: False, 0.2)
        out['moved_m'] = probe.odom[-1][2] - start_x
        out['speed_after_drive'] = probe.odom[-1][3]
        out['status_active'] = sorted({s[2].get('state') for s in probe.status[first_status:]})
        out['disable'] = probe.call(False)
        probe.spin_until(lambda: False, 0.5)
        out['final_state'] = probe.ecu_state
        out['status_final'] = probe.status[-1][2] if probe.status else {}
        out['status_levels'] = sorted({s[1] for s in probe.status})
        out['odom_count'] = len(probe.odom)
        out['vs_count'] = len(probe.vs)
        out['probe_rejected'] = probe.rejected
        out.update(probe.compare())
    finally:
        probe.running = False
        time.sleep(0.15)
        probe.bus.shutdown()
        probe.node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
