"""Protocol constants of the DBW interface: frame IDs, periods, timeouts and enums.

The DBC file is the byte-exact definition; this module names the values that code
reasons about (states, reasons, requests) so no caller compares against bare integers.
It is the bottom of the package: the ECU core and the profiles share their terms from
here (`DriveMode` too), so a profile never imports the ECU core.
"""
from __future__ import annotations

from enum import Enum, IntEnum

THROTTLE_CMD = 0x1A0
BRAKE_CMD = 0x1A1
SYSTEM_CMD = 0x1A2
THROTTLE_RPT = 0x1B0
BRAKE_RPT = 0x1B1
VEHICLE_STATE = 0x1B2
ODOMETRY = 0x1B3
SYSTEM_RPT = 0x1B4
DRIVER_OVERRIDE_TEST = 0x1C0

COMMAND_IDS = (THROTTLE_CMD, BRAKE_CMD, SYSTEM_CMD)
ECU_INPUT_IDS = (*COMMAND_IDS, DRIVER_OVERRIDE_TEST)
REPORT_IDS = (THROTTLE_RPT, BRAKE_RPT, VEHICLE_STATE, ODOMETRY, SYSTEM_RPT)

COMMAND_TIMEOUT_S = 0.100
SYSTEM_CMD_PERIOD_S = 0.100
SYSTEM_CMD_TIMEOUT_S = 0.250

REPORT_PERIODS_S = {
    'THROTTLE_RPT': 0.020,
    'BRAKE_RPT': 0.020,
    'VEHICLE_STATE': 0.010,
    'ODOMETRY': 0.020,
    'SYSTEM_RPT': 0.100,
}

COUNTER_MODULUS = 16
SPEED_INVALID_RAW = -32768
SPEED_INVALID = SPEED_INVALID_RAW * 0.01  # physical value of the invalid marker, m/s
COUNT_SATURATION = 255  # 8-bit counts in the reports saturate, never wrap
REJECTS_IN_A_ROW_SATURATION = 15


class EcuState(IntEnum):
    MANUAL = 0
    READY = 1
    ACTIVE = 2
    FAULT = 3


class Reason(IntEnum):
    """SYSTEM_RPT REASON: the last safety event (latched until the next one)."""
    NONE = 0
    TIMEOUT = 1
    BAD_CRC = 2
    BAD_COUNTER = 3
    OVERRIDE = 4
    DISABLE_CMD = 5
    CONFLICT = 6
    ENABLE_REJECTED = 7
    CLEARED = 8
    INVALID_FRAME = 9
    COUNTER_CONFLICT = 10  # a repeated or stale freshness value: a second command stream
    BAD_MAC = 11  # a command failed authentication
    CLEAR_REJECTED = 12  # a CLEAR within conflict_hold_s of a counter conflict


class Request(IntEnum):
    """SYSTEM_CMD REQUEST."""
    NONE = 0
    ENABLE = 1
    DISABLE = 2


class DriveMode(Enum):
    """Who drives the simulated vehicle: the ECU core sets it, profiles' reports read it."""
    DBW = 'dbw'  # ACTIVE: the controller's commands drive the actuators
    SAFE_STOP = 'safe_stop'  # disengaged: throttle cut, brake stops and holds the car
    DRIVER = 'driver'  # the simulated driver holds the speed it had when it took over
