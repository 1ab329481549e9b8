"""The tracker's outgoing CAN frames: the DBW profile's commander behind one small API.

The profile (dbw_can_bridge.profiles) decides the frames: eco_dbw sends THROTTLE_CMD,
BRAKE_CMD and SYSTEM_CMD with rolling freshness counters (a frame is only counted once it
has been handed to the bus: a send that fails must not consume a counter value); pacmod3
sends ACCEL_CMD and BRAKE_CMD (pedal fractions, ENABLE as the enable request) and
GLOBAL_CMD to clear faults.
"""
from __future__ import annotations

from dataclasses import dataclass

import can
from dbw_can_bridge.codec import DbwCodec, Decoded
from dbw_can_bridge.profile_api import CommandIntent, DbwProfile
from dbw_can_bridge.profiles import load_profile
from dbw_can_bridge.protocol import Request


@dataclass(frozen=True)
class PedalFrames:
    throttle: can.Message
    brake: can.Message


class CommandFrames:
    """Builds the profile's command frames; `commit` after a successful send."""

    def __init__(self, codec: DbwCodec | None = None, profile: DbwProfile | None = None):
        self.profile = profile if profile is not None else load_profile()
        self.codec = codec if codec is not None else self.profile.codec()
        self.commander = self.profile.commander(self.codec)

    def frames(self, intent: CommandIntent) -> list[can.Message]:
        return self.commander.frames(intent)

    # eco_dbw's per-frame builders (tests and tools that speak the bench profile)
    def pedals(self, throttle_pct: float, brake_decel: float, enable: bool,
               clear: bool = False) -> PedalFrames:
        return PedalFrames(*self.commander.pedals(throttle_pct, brake_decel, enable, clear))

    def system(self, request: Request, clear: bool = False) -> can.Message:
        return self.commander.system(request, clear)

    @property
    def counters(self):
        return self.commander.counters

    def commit(self, msg: can.Message) -> None:
        """The frame went out: the next one of its ID carries the next counter."""
        self.commander.commit(msg)

    def is_own_echo(self, msg: can.Message) -> bool:
        return self.commander.is_own_echo(msg)

    def observe_foreign(self, frame: Decoded | str, counter: int | None = None) -> None:
        """Another sender used one of our IDs (the bridge's enable service shares
        SYSTEM_CMD): continue its sequence so the ECU sees one unbroken counter. The caller
        filters our own echoes out first (`is_own_echo`)."""
        if isinstance(frame, str):  # (name, counter), the earlier signature
            frame = Decoded(frame, self.codec.frame_id(frame), {}, counter)
        self.commander.observe_foreign(frame)
