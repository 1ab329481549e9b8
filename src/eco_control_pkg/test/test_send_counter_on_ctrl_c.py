"""The tracker's frame send and its counter commit are one step under Ctrl-C.

Found in CI (2026-12-18): the ECU latched COUNTER_CONFLICT as the tracker was stopped. The
node's control step runs in the main thread, where SIGINT's KeyboardInterrupt is raised; it
landed after `bus.send` and before `frames.commit`, so the shutdown frames repeated that
frame's counter. Here a real python-can bus (the virtual interface) raises SIGINT inside
`send`, i.e. exactly there, and the node's own `_send` runs on real CommandFrames."""
from __future__ import annotations

import os
import signal
import types

import can
import pytest
from dbw_can_bridge.codec import DbwCodec
from eco_common.shutdown import ShutdownGuard
from eco_control_pkg.frames import CommandFrames
from eco_control_pkg.node import EcoTrackerNode


class SignalOnSend(can.BusABC):
    """A virtual CAN bus that sends SIGINT to this process as each frame goes out."""

    def __init__(self, channel):
        self.inner = can.Bus(interface='virtual', channel=channel)
        self.sent: list[can.Message] = []
        super().__init__(channel=channel)

    def send(self, msg, timeout=None):
        self.inner.send(msg, timeout)
        self.sent.append(msg)
        os.kill(os.getpid(), signal.SIGINT)  # the handler runs at the next bytecode

    def _recv_internal(self, timeout):
        return None, False

    def shutdown(self):
        self.inner.shutdown()
        super().shutdown()


def test_ctrl_c_right_after_a_send_does_not_make_the_next_frame_repeat_its_counter():
    ShutdownGuard('eco_tracker_node', deadline_s=0).install()  # as run_node does
    frames = CommandFrames()
    codec = DbwCodec()
    bus = SignalOnSend('ctrl-c-test')
    node = types.SimpleNamespace(profile=frames.profile, bus=bus, send_errors=0,
                                 core=types.SimpleNamespace(frames=frames))
    try:
        with pytest.raises(KeyboardInterrupt):
            first = frames.pedals(0.0, 0.5, True)
            EcoTrackerNode._send(node, [first.throttle, first.brake])
        assert len(bus.sent) == 1          # interrupted after the first frame, as intended
        sent = codec.decode(bus.sent[0])
        # the shutdown frames the node sends next (run_node's close())
        after = frames.pedals(0.0, 0.0, False)
        follow = codec.decode(after.throttle if sent.name == 'THROTTLE_CMD' else after.brake)
        assert follow.name == sent.name
        assert follow.counter == (sent.counter + 1) % frames.codec.counter_modulus(sent.name)
    finally:
        bus.shutdown()
