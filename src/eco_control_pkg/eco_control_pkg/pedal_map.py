"""Acceleration command -> throttle % and brake decel, and the pedal shaping around it.

Two maps turn a net acceleration command into a throttle or a brake request:
- `ModelPedalMap` inverts the configured vehicle model (dbw_can_bridge VehicleParams):
  the wheel force needed is m·a + resistance(v) + grade force, a positive force is
  throttle through the model's inverse throttle curve, a negative one is brake decel.
- `CalibratedPedalMap` inverts measured tables (CSV): net acceleration on the flat per
  (speed, throttle %), and achieved decel per brake command.

`PedalShaper` then applies what a real actuator interface needs whatever the map:
throttle and brake are never both non-zero (the one in use is ramped to zero before the
other applies), hysteresis near zero so the controller does not chatter between the two
pedals when coasting, and rate limits on both.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

GRAVITY = 9.81  # as the vehicle model files


class VehicleModelParams(Protocol):
    """The part of dbw_can_bridge.vehicle_model.VehicleParams the inverse model uses."""
    max_brake_decel: float
    mass_kg: float

    @property
    def effective_mass(self) -> float: ...

    def drag_force(self, v: float) -> float: ...

    def rolling_force(self, s: float) -> float: ...

    def throttle_for_force(self, force: float, v: float) -> float: ...


@dataclass(frozen=True)
class GradeProfile:
    """Road grade in percent (rise/run x 100, + uphill) against s, linear in between and
    constant beyond the ends: the convention of dbw_can_bridge's vehicle files."""
    s: tuple[float, ...] = ()
    grade_pct: tuple[float, ...] = ()

    def __post_init__(self):
        if len(self.s) != len(self.grade_pct):
            raise ValueError('grade profile: s and grade_pct must have the same length')
        if len(self.s) > 1 and np.any(np.diff(self.s) <= 0):
            raise ValueError('grade profile: s must be strictly increasing')

    def at(self, s: float) -> float:
        if not self.s:
            return 0.0
        return float(np.interp(s, self.s, self.grade_pct))

    def accel(self, s: float) -> float:
        """Deceleration the slope causes at s (m/s², positive uphill)."""
        return GRAVITY * math.sin(math.atan(self.at(s) / 100.0))


@dataclass(frozen=True)
class PedalRequest:
    """What a map asks for, before shaping. `drive` > 0 wants throttle, < 0 wants brake.

    `drive` is the net acceleration the pedals must add to coasting (m/s²); the shaper's
    hysteresis works on it because it has the same meaning for both maps.
    """
    drive: float
    throttle_pct: float
    brake_decel: float


class ModelPedalMap:
    """Inverse of the configured longitudinal vehicle model."""

    def __init__(self, params: VehicleModelParams, grade: GradeProfile | None = None,
                 throttle_max_pct: float = 100.0, brake_max_decel: float | None = None):
        self.params = params
        self.grade = grade or GradeProfile()
        self.throttle_max_pct = throttle_max_pct
        self.brake_max_decel = min(brake_max_decel or params.max_brake_decel,
                                   params.max_brake_decel)

    def request(self, a_cmd: float, v: float, s: float) -> PedalRequest:
        p = self.params
        m = p.effective_mass
        v = max(v, 0.0)
        # Flat-road resistance of the model plus the grade the tracker was configured with:
        # the tracker cannot know the simulator's (or the road's) grade otherwise.
        # Gravity pulls on the real mass; the rotating parts only add inertia (m_eff).
        force = (m * a_cmd + p.mass_kg * self.grade.accel(s)
                 + p.drag_force(v) + p.rolling_force(s))
        drive = force / m
        if force >= 0.0:
            pct = p.throttle_for_force(force, v)
            return PedalRequest(drive, min(max(pct, 0.0), self.throttle_max_pct), 0.0)
        # The ECU's brake decel acts on top of the driving resistances.
        return PedalRequest(drive, 0.0, min(-drive, self.brake_max_decel))


@dataclass(frozen=True)
class ThrottleTable:
    """Net flat-road acceleration (m/s²) on a grid of speed (m/s) x throttle (%)."""
    speeds: np.ndarray   # (n,)
    pedals: np.ndarray   # (m,)
    accel: np.ndarray    # (n, m), increasing along pedals

    def accel_at(self, v: float) -> np.ndarray:
        """The acceleration-vs-pedal curve at speed v (interpolated between speed rows)."""
        v = min(max(v, self.speeds[0]), self.speeds[-1])
        i = int(np.clip(np.searchsorted(self.speeds, v) - 1, 0, len(self.speeds) - 2))
        w = (v - self.speeds[i]) / (self.speeds[i + 1] - self.speeds[i])
        return (1.0 - w) * self.accel[i] + w * self.accel[i + 1]


@dataclass(frozen=True)
class BrakeTable:
    """Achieved brake deceleration (m/s², beyond coasting) per brake command (m/s²)."""
    command: np.ndarray
    decel: np.ndarray   # increasing


class CalibrationError(ValueError):
    """A calibration CSV is malformed; the message names the file and the problem."""


def load_throttle_csv(path: str | Path) -> ThrottleTable:
    """Read `speed_mps,throttle_pct,accel_mps2` rows forming a full grid."""
    rows = _read_rows(path, ('speed_mps', 'throttle_pct', 'accel_mps2'))
    speeds = np.array(sorted({r[0] for r in rows}))
    pedals = np.array(sorted({r[1] for r in rows}))
    if len(speeds) < 2 or len(pedals) < 2 or len(rows) != len(speeds) * len(pedals):
        raise CalibrationError(f'{path}: rows must form a full speed x throttle grid '
                               f'(>= 2 x 2), got {len(rows)} rows')
    grid = np.full((len(speeds), len(pedals)), np.nan)
    for v, p, a in rows:
        grid[np.searchsorted(speeds, v), np.searchsorted(pedals, p)] = a
    if np.any(np.isnan(grid)):
        raise CalibrationError(f'{path}: duplicate or missing grid points')
    if np.any(np.diff(grid, axis=1) <= 0):
        raise CalibrationError(f'{path}: acceleration must increase with throttle at every speed')
    return ThrottleTable(speeds, pedals, grid)


def load_brake_csv(path: str | Path) -> BrakeTable:
    """Read `brake_cmd_mps2,decel_mps2` rows."""
    rows = sorted(_read_rows(path, ('brake_cmd_mps2', 'decel_mps2')))
    cmd = np.array([r[0] for r in rows])
    dec = np.array([r[1] for r in rows])
    if len(cmd) < 2 or np.any(np.diff(cmd) <= 0) or np.any(np.diff(dec) <= 0):
        raise CalibrationError(f'{path}: need >= 2 rows with command and decel increasing')
    return BrakeTable(cmd, dec)


def _read_rows(path: str | Path, columns: tuple[str, ...]) -> list[tuple[float, ...]]:
    try:
        with open(path, newline='') as f:
            reader = csv.DictReader(row for row in f if not row.lstrip().startswith('#'))
            missing = [c for c in columns if c not in (reader.fieldnames or [])]
            if missing:
                raise CalibrationError(f'{path}: missing columns {missing}')
            rows = [tuple(float(r[c]) for c in columns) for r in reader]
    except OSError as err:
        raise CalibrationError(f'cannot read calibration {path}: {err}') from err
    except (TypeError, ValueError) as err:
        raise CalibrationError(f'{path}: non-numeric value ({err})') from err
    if not all(math.isfinite(x) for r in rows for x in r):
        raise CalibrationError(f'{path}: NaN or inf value')
    return rows


class CalibratedPedalMap:
    """Inverse of measured throttle and brake tables."""

    def __init__(self, throttle: ThrottleTable, brake: BrakeTable,
                 grade: GradeProfile | None = None, throttle_max_pct: float = 100.0,
                 brake_max_decel: float = 8.0):
        self.throttle = throttle
        self.brake = brake
        self.grade = grade or GradeProfile()
        self.throttle_max_pct = min(throttle_max_pct, float(throttle.pedals[-1]))
        self.brake_max_decel = min(brake_max_decel, float(brake.command[-1]))

    @classmethod
    def from_files(cls, throttle_csv: str | Path, brake_csv: str | Path,
                   **kwargs) -> CalibratedPedalMap:
        return cls(load_throttle_csv(throttle_csv), load_brake_csv(brake_csv), **kwargs)

    def request(self, a_cmd: float, v: float, s: float) -> PedalRequest:
        curve = self.throttle.accel_at(max(v, 0.0))
        coast = float(np.interp(0.0, self.throttle.pedals, curve))
        wanted = a_cmd + self.grade.accel(s)  # the table was measured on the flat
        drive = wanted - coast
        if drive >= 0.0:
            pct = float(np.interp(wanted, curve, self.throttle.pedals))
            return PedalRequest(drive, min(pct, self.throttle_max_pct), 0.0)
        cmd = float(np.interp(-drive, self.brake.decel, self.brake.command))
        return PedalRequest(drive, 0.0, min(cmd, self.brake_max_decel))


@dataclass(frozen=True)
class PedalLimits:
    """Rate limits (per second) and the hysteresis band on `drive` (m/s²)."""
    throttle_rate_up: float = 60.0      # %/s
    throttle_rate_down: float = 150.0   # %/s
    brake_rate_up: float = 12.0         # m/s² per s
    brake_rate_down: float = 15.0       # m/s² per s
    to_brake_below: float = -0.08       # switch from throttle side to brake side below this
    to_throttle_above: float = 0.08     # and back above this

    def __post_init__(self):
        if min(self.throttle_rate_up, self.throttle_rate_down,
               self.brake_rate_up, self.brake_rate_down) <= 0:
            raise ValueError('pedal rate limits must be positive')
        if not self.to_brake_below <= 0.0 <= self.to_throttle_above:
            raise ValueError('hysteresis: need to_brake_below <= 0 <= to_throttle_above')


@dataclass(frozen=True)
class Pedals:
    throttle_pct: float = 0.0
    brake_decel: float = 0.0


class PedalShaper:
    """Hysteresis, mutual exclusion and rate limits between the map and the CAN frames."""

    def __init__(self, limits: PedalLimits):
        self.limits = limits
        self.reset()

    def reset(self, pedals: Pedals = Pedals()):
        self.pedals = pedals
        self._braking = pedals.brake_decel > 0.0

    @property
    def braking_side(self) -> bool:
        return self._braking

    def shape(self, req: PedalRequest, dt: float) -> Pedals:
        lim = self.limits
        if self._braking and req.drive > lim.to_throttle_above:
            self._braking = False
        elif not self._braking and req.drive < lim.to_brake_below:
            self._braking = True
        # Inside the band the side in use stays; the pedal of that side follows the map,
        # which is zero for the "wrong" sign, so the vehicle coasts instead of chattering.
        throttle_target = 0.0 if self._braking else req.throttle_pct
        brake_target = req.brake_decel if self._braking else 0.0
        prev = self.pedals
        throttle = _ramp(prev.throttle_pct, throttle_target, dt,
                         lim.throttle_rate_up, lim.throttle_rate_down)
        brake = _ramp(prev.brake_decel, brake_target, dt, lim.brake_rate_up, lim.brake_rate_down)
        # The pedal being released must reach zero before the other one may apply, so the
        # two are never non-zero in the same frame.
        if self._braking and prev.throttle_pct > 0.0:
            brake = 0.0
        if not self._braking and prev.brake_decel > 0.0:
            throttle = 0.0
        self.pedals = Pedals(throttle, brake)
        return self.pedals


def _ramp(current: float, target: float, dt: float, up: float, down: float) -> float:
    if target > current:
        return min(target, current + up * dt)
    return max(target, current - down * dt)
