"""The tracker's outgoing CAN frames: codec encoding with one rolling counter per frame ID.

Every frame of an ID carries the previous counter + 1 (the ECU rejects repeats and
skips), so a frame is only counted once it has actually been handed to the bus: a send
that fails must not consume a counter value.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import can
from dbw_can_bridge.codec import DbwCodec, RollingCounter
from dbw_can_bridge.protocol import Request

PEDAL_MAX_PCT = 100.0
ECHO_MEMORY = 8
DECEL_MAX = 8.0


@dataclass(frozen=True)
class PedalFrames:
    throttle: can.Message
    brake: can.Message


class CommandFrames:
    """Builds THROTTLE_CMD, BRAKE_CMD and SYSTEM_CMD; `commit_*` after a successful send."""

    def __init__(self, codec: DbwCodec):
        self.codec = codec
        self.counters = {name: RollingCounter() for name in
                         ('THROTTLE_CMD', 'BRAKE_CMD', 'SYSTEM_CMD')}
        # Transports such as UDP multicast loop our frames back, late under load: a frame is
        # ours when its bytes (counter and CRC included) equal one of the last 8 we sent on
        # that ID; fewer than the 16 counter values, so a later sender is never mistaken.
        self._recent = {self.codec.frame_id(name): deque(maxlen=ECHO_MEMORY)
                        for name in self.counters}

    def pedals(self, throttle_pct: float, brake_decel: float, enable: bool,
               clear: bool = False) -> PedalFrames:
        # The shaper never exceeds these, but a frame must never fail to encode mid-drive.
        throttle_pct = min(max(throttle_pct, 0.0), PEDAL_MAX_PCT)
        brake_decel = min(max(brake_decel, 0.0), DECEL_MAX)
        throttle = self.codec.encode(
            'THROTTLE_CMD', {'PEDAL_CMD': throttle_pct, 'ENABLE': int(enable),
                             'CLEAR': int(clear)}, self.counters['THROTTLE_CMD'].value)
        brake = self.codec.encode(
            'BRAKE_CMD', {'DECEL_CMD': brake_decel, 'ENABLE': int(enable),
                          'CLEAR': int(clear)}, self.counters['BRAKE_CMD'].value)
        return PedalFrames(throttle, brake)

    def system(self, request: Request, clear: bool = False) -> can.Message:
        return self.codec.encode('SYSTEM_CMD', {'REQUEST': int(request), 'CLEAR': int(clear)},
                                 self.counters['SYSTEM_CMD'].value)

    def commit(self, msg: can.Message) -> None:
        """The frame went out: the next one of its ID carries the next counter."""
        name = self.codec.frame_name(msg.arbitration_id)
        self.counters[name].next()
        self._recent[msg.arbitration_id].append(bytes(msg.data))

    def is_own_echo(self, msg: can.Message) -> bool:
        recent = self._recent.get(msg.arbitration_id)
        return recent is not None and bytes(msg.data) in recent

    def observe_foreign(self, name: str, counter: int) -> None:
        """Another sender used one of our IDs (the bridge's enable service shares
        SYSTEM_CMD): continue its sequence so the ECU sees one unbroken counter. The caller
        filters our own echoes out first (`is_own_echo`)."""
        if name in self.counters:
            self.counters[name].continue_after(counter)

