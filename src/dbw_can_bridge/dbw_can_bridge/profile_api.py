"""The DBW profile contract (versioned): everything vehicle-specific on the CAN side.

A profile names its DBC and frame integrity (counters, checksums), its command frames and
rates, its timeouts, how throttle and brake are expressed, and which reports carry speed,
acceleration, pedal feedback, enable, override and fault state. Three parts act on it:

- the tracker's command path: `commander(codec)` turns the bench's command intent
  (throttle %, brake deceleration, enable / disable / clear) into the profile's frames;
- the bridge and the tracker's report path: `interpreter(start_s)` turns decoded report
  frames into the bench's terms (`EcuStatus`, eco_common's `OdomSample` with t = receipt time of the speed frame
  and s before the bridge's distance offset, `ActuatorReport`);
- the ECU simulator: `ecu_port()` turns received frames into `EcuCore` inputs and the
  core's state into the profile's report frames. The vehicle model, the safe stop, the
  driver model and the disturbance knobs are the core's, shared by every profile.

A profile is a subclass of `DbwProfile` with `api_version = DBW_PROFILE_API_VERSION`,
registered under the entry-point group `eco_bench.dbw_profiles` (see
`dbw_can_bridge.profiles`). Nothing here imports ROS.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import can
from eco_common.trajectory import OdomSample

from dbw_can_bridge.codec import INTEGRITY_CRC8_COUNTER, DbwCodec, Decoded, Rejected
from dbw_can_bridge.protocol import EcuState, Reason, Request
from dbw_can_bridge.resources import package_file

if TYPE_CHECKING:
    from dbw_can_bridge.ecu import EcuCore

DBW_PROFILE_API_VERSION = 1

# /dbw/status count keys every profile reports (0 where its reports have no such count)
STATUS_COUNT_KEYS = ('rx_bad_crc', 'rx_bad_counter', 'rx_invalid', 'timeouts',
                     'rejects_in_a_row', 'conflicts')


@dataclass(frozen=True)
class EcuStatus:
    """The ECU's state in the bench's terms, from the profile's status report(s)."""
    state: EcuState
    reason: Reason
    override: bool = False
    safe_stop: bool = False
    conflict: bool = False
    counts: dict = field(default_factory=dict)  # STATUS_COUNT_KEYS -> int


@dataclass(frozen=True)
class ActuatorReport:
    """Pedal feedback in bench units: throttle %, brake deceleration m/s²."""
    pedal_cmd: float = 0.0
    pedal_output: float = 0.0
    decel_cmd: float = 0.0
    decel_output: float = 0.0


@dataclass(frozen=True)
class CommandIntent:
    """What the tracker wants on the bus this step, in bench units."""
    throttle_pct: float
    brake_decel: float
    enable: bool  # the handshake is ACTIVE: commands are to be applied
    engaging: bool = False  # the handshake wants the ECU to engage now
    request: Request | None = None  # a system request due now (rate-limited upstream)
    clear: bool = False


class Commander(ABC):
    """The tracker's command frames; `commit` after each successful send."""

    def __init__(self, codec: DbwCodec):
        self.codec = codec

    @abstractmethod
    def frames(self, intent: CommandIntent) -> list[can.Message]:
        """Every frame due now, in send order."""

    def commit(self, msg: can.Message) -> None:
        """The frame went out (counters advance only then)."""
        return None

    def is_own_echo(self, msg: can.Message) -> bool:
        """A frame the transport looped back to us."""
        return False

    def observe_foreign(self, frame: Decoded) -> None:
        """Another sender used one of our IDs (e.g. the bridge's /dbw/enable)."""
        return None


class ReportInterpreter(ABC):
    """Report frames -> the bench's terms. Stateful (position, derived counts)."""

    status_frames: ClassVar[tuple[str, ...]] = ()  # frames that carry the ECU state
    motion_frames: ClassVar[tuple[str, ...]] = ()  # frames that carry speed/position

    def __init__(self, start_s: float = -10.0):
        self.start_s = start_s

    @abstractmethod
    def on_frame(self, frame: Decoded, now: float, received: float) -> OdomSample | None:
        """Take one decoded report; a new odometry sample when it carries the speed."""

    @abstractmethod
    def status(self) -> EcuStatus | None:
        """The ECU state as last reported (None before the first status frame)."""

    @abstractmethod
    def actuators(self) -> ActuatorReport:
        """The last pedal feedback."""

    def speed_invalid(self, frame: Decoded) -> bool:
        """The frame is the speed report and says the speed is invalid."""
        return False


class EcuPort(ABC):
    """The ECU simulator's CAN side: frames in, `EcuCore` actions; state out, frames."""

    input_ids: ClassVar[tuple[int, ...]] = ()
    report_periods_s: ClassVar[dict[str, float]] = {}  # in send order within a tick

    def __init__(self, codec: DbwCodec):
        self.codec = codec

    @abstractmethod
    def on_frame(self, ecu: EcuCore, msg: can.Message, now: float) -> Decoded | Rejected:
        """Handle one frame on an input ID."""

    @abstractmethod
    def report_signals(self, ecu: EcuCore, name: str) -> dict:
        """The signals of report frame `name` now."""

    def counter_resync_s(self, ecu: EcuCore) -> dict[int, float]:
        return {}


class DbwProfile:
    """One vehicle's DBW interface. Subclass, set the class attributes, register it."""

    api_version: ClassVar[int] = DBW_PROFILE_API_VERSION
    name: ClassVar[str] = ''
    description: ClassVar[str] = ''
    dbc_file: ClassVar[str] = ''  # a name in dbw_can_bridge/dbc, or an absolute path
    integrity: ClassVar[str] = INTEGRITY_CRC8_COUNTER
    command_period_s: ClassVar[float] = 0.02  # the tracker sends commands at most this often
    command_timeout_s: ClassVar[float] = 0.1  # the ECU disengages after this silence
    motion_period_s: ClassVar[float] = 0.01  # the speed report's period
    status_period_s: ClassVar[float] = 0.1  # the status report's period
    supports_auth: ClassVar[bool] = False  # frames carry a MAC (authenticated commands)
    frame_separation_s: ClassVar[float] = 0.0  # least gap between two frames sent
    report_frames: ClassVar[tuple[str, ...]] = ()  # the ECU's report frames

    def dbc_path(self) -> Path:
        path = Path(self.dbc_file)
        if path.is_absolute():
            return path
        return package_file('dbc', self.dbc_file)

    def codec(self, auth_key: bytes | None = None) -> DbwCodec:
        if auth_key is not None and not self.supports_auth:
            raise ValueError(f'DBW profile {self.name!r} has no authenticated commands')
        return DbwCodec(self.dbc_path(), self.integrity, auth_key)

    # the three parts: set the classes, or override the factories
    commander_class: ClassVar[type[Commander]]
    interpreter_class: ClassVar[type[ReportInterpreter]]
    port_class: ClassVar[type[EcuPort]]

    def commander(self, codec: DbwCodec) -> Commander:
        return self.commander_class(codec)

    def interpreter(self, start_s: float = -10.0) -> ReportInterpreter:
        return self.interpreter_class(start_s)

    def ecu_port(self, codec: DbwCodec) -> EcuPort:
        return self.port_class(codec)

    def motion_timeout_s(self) -> float:
        """A speed report older than this is a report timeout (5 periods)."""
        return 5.0 * self.motion_period_s

    def status_timeout_s(self) -> float:
        return 5.0 * self.status_period_s


def clamp(value: float, lo: float, hi: float) -> float:
    if not math.isfinite(value):
        return lo
    return min(max(value, lo), hi)
