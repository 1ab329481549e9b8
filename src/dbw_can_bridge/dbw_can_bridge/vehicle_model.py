"""Longitudinal vehicle model: point mass with drag, rolling resistance, grade and actuators.

    m_eff dv/dt = F_drive(throttle, v) - F_drag(v) - F_roll - F_grade(s) - m_eff * brake

The powertrain and the brake are each a dead time followed by a first-order lag. Brake is
commanded as a deceleration (m/s^2) on top of the driving resistances, so a controller's
inverse map is `throttle_for_force(m_eff * a + resistance_force(v, s), v)` for a >= the
coasting deceleration and `brake = -(a + resistance/m_eff)` below it.

At standstill, brake and rolling resistance hold the car up to their capacity; it rolls
backwards only when the grade force exceeds them (brakes released on a steep hill).
"""
from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, fields
from pathlib import Path

import yaml
from eco_common.dataclass_mapping import dataclass_from_mapping

from dbw_can_bridge.resources import package_file

STANDSTILL_SPEED = 1e-3  # m/s; below this the vehicle counts as stopped
_MIN_POWER_SPEED = 0.5  # m/s; keeps P/v finite at launch (force limit applies there anyway)


@dataclass(frozen=True)
class VehicleParams:
    name: str
    mass_kg: float
    rotating_mass_factor: float
    drag_area_m2: float
    air_density_kg_m3: float
    rolling_resistance_coeff: float
    gravity_m_s2: float
    max_drive_force_n: float
    max_drive_power_w: float
    throttle_map_pct: tuple[float, ...]
    throttle_map_force_fraction: tuple[float, ...]
    max_brake_decel: float
    throttle_tau_s: float
    throttle_dead_time_s: float
    brake_tau_s: float
    brake_dead_time_s: float
    grade_pct: float = 0.0
    grade_profile: tuple[tuple[float, float], ...] = ()

    def __post_init__(self):
        positive = ('mass_kg', 'rotating_mass_factor', 'air_density_kg_m3', 'gravity_m_s2',
                    'max_drive_force_n', 'max_drive_power_w', 'max_brake_decel')
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f'vehicle {self.name}: {name} must be > 0')
        for name in ('drag_area_m2', 'rolling_resistance_coeff', 'throttle_tau_s',
                     'throttle_dead_time_s', 'brake_tau_s', 'brake_dead_time_s'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'vehicle {self.name}: {name} must be >= 0')
        pct, frac = self.throttle_map_pct, self.throttle_map_force_fraction
        if len(pct) != len(frac) or len(pct) < 2:
            raise ValueError(f'vehicle {self.name}: throttle map needs >= 2 matching points')
        if pct[0] != 0 or pct[-1] != 100 or frac[0] != 0 or frac[-1] != 1:
            raise ValueError(f'vehicle {self.name}: throttle map must run from (0 %, 0) '
                             'to (100 %, 1)')
        if any(b <= a for a, b in zip(pct, pct[1:], strict=False)) or \
                any(b <= a for a, b in zip(frac, frac[1:], strict=False)):
            raise ValueError(f'vehicle {self.name}: throttle map must be strictly increasing '
                             '(its inverse is used for pedal mapping)')
        stations = [p[0] for p in self.grade_profile]
        if any(b <= a for a, b in zip(stations, stations[1:], strict=False)):
            raise ValueError(f'vehicle {self.name}: grade_profile positions must increase')

    @property
    def effective_mass(self) -> float:
        return self.mass_kg * self.rotating_mass_factor

    @property
    def drag_coefficient(self) -> float:
        """k in F_drag = k v^2 (N s^2/m^2)."""
        return 0.5 * self.air_density_kg_m3 * self.drag_area_m2

    def grade_pct_at(self, s: float) -> float:
        profile = self.grade_profile
        if not profile:
            return self.grade_pct
        stations = [p[0] for p in profile]
        if s <= stations[0]:
            return profile[0][1]
        if s >= stations[-1]:
            return profile[-1][1]
        i = bisect.bisect_right(stations, s)
        (s0, g0), (s1, g1) = profile[i - 1], profile[i]
        return g0 + (g1 - g0) * (s - s0) / (s1 - s0)

    def grade_force(self, s: float) -> float:
        """Gravity along the road, positive when it opposes forward motion (uphill)."""
        theta = math.atan(self.grade_pct_at(s) / 100.0)
        return self.mass_kg * self.gravity_m_s2 * math.sin(theta)

    def rolling_force(self, s: float) -> float:
        """Magnitude of the rolling resistance (it opposes the motion)."""
        theta = math.atan(self.grade_pct_at(s) / 100.0)
        return self.rolling_resistance_coeff * self.mass_kg * self.gravity_m_s2 * math.cos(theta)

    def drag_force(self, v: float) -> float:
        return self.drag_coefficient * v * abs(v)

    def resistance_force(self, v: float, s: float) -> float:
        """Drag + rolling + grade at speed v >= 0 and position s (N, positive = retarding)."""
        return self.drag_force(v) + self.rolling_force(s) + self.grade_force(s)

    def available_drive_force(self, v: float) -> float:
        """Full-throttle drive force: force-limited at low speed, power-limited above."""
        return min(self.max_drive_force_n,
                   self.max_drive_power_w / max(abs(v), _MIN_POWER_SPEED))

    def throttle_fraction(self, pct: float) -> float:
        pct = min(max(pct, 0.0), 100.0)
        return _interp(pct, self.throttle_map_pct, self.throttle_map_force_fraction)

    def throttle_force(self, pct: float, v: float) -> float:
        """Drive force (N) at pedal `pct` (0..100) and speed v."""
        return self.throttle_fraction(pct) * self.available_drive_force(v)

    def throttle_for_force(self, force: float, v: float) -> float:
        """Pedal % that gives drive force `force` at speed v, clamped to 0..100."""
        fraction = min(max(force / self.available_drive_force(v), 0.0), 1.0)
        return _interp(fraction, self.throttle_map_force_fraction, self.throttle_map_pct)


def _interp(x: float, xs: tuple[float, ...], ys: tuple[float, ...]) -> float:
    i = min(max(bisect.bisect_right(xs, x), 1), len(xs) - 1)
    x0, x1, y0, y1 = xs[i - 1], xs[i], ys[i - 1], ys[i]
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


def vehicle_config_path(path_or_name: str | Path = 'default') -> Path:
    candidate = Path(path_or_name)
    if candidate.suffix in ('.yaml', '.yml') or candidate.is_file():
        if not candidate.is_file():
            raise FileNotFoundError(f'vehicle file {candidate} does not exist')
        return candidate
    return package_file('config', f'vehicle_{path_or_name}.yaml')


def vehicle_params_from_mapping(data: Mapping, source: str = '<mapping>') -> VehicleParams:
    """Build VehicleParams from a mapping; unknown and missing keys are errors."""
    known = {f.name: f for f in fields(VehicleParams)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f'{source}: unknown vehicle keys {unknown}; known: {sorted(known)}')
    missing = sorted(n for n, f in known.items() if n not in data and n != 'name'
                     and f.default is MISSING and f.default_factory is MISSING)
    if missing:
        raise ValueError(f'{source}: missing vehicle keys {missing}')
    values = dict(data)
    try:
        for key in ('throttle_map_pct', 'throttle_map_force_fraction'):
            values[key] = tuple(float(x) for x in values[key])
        values['grade_profile'] = tuple((float(s), float(g))
                                        for s, g in values.get('grade_profile') or ())
        for key, f in known.items():
            if f.type == 'float' and key in values:
                values[key] = float(values[key])
    except (TypeError, ValueError) as err:
        raise ValueError(f'{source}: bad vehicle value: {err}') from err
    values.setdefault('name', Path(source).stem)
    return VehicleParams(**values)


def load_vehicle_params(path_or_name: str | Path = 'default') -> VehicleParams:
    """Vehicle parameters from config/vehicle_<name>.yaml or a YAML file path."""
    path = vehicle_config_path(path_or_name)
    with open(path, encoding='utf-8') as handle:
        data = yaml.safe_load(handle) or {}
    if not isinstance(data, Mapping):
        raise ValueError(f'{path}: expected a mapping of vehicle parameters')
    return vehicle_params_from_mapping(data, str(path))


@dataclass(frozen=True)
class Disturbances:
    """Internal-disturbance knobs for robustness tests; every random draw uses `seed`."""
    extra_delay_s: float = 0.0  # added to both actuators' dead times
    throttle_tau_s: float | None = None  # overrides the powertrain lag
    brake_tau_s: float | None = None  # overrides the brake lag
    gain_error: float = 0.0  # actuators deliver (1 + gain_error) x the request
    speed_noise_std: float = 0.0
    speed_bias: float = 0.0
    accel_noise_std: float = 0.0
    accel_bias: float = 0.0
    report_drop_prob: float = 0.0
    report_jitter_s: float = 0.0  # each report is delayed by U(0, jitter)
    seed: int = 0

    def __post_init__(self):
        for name in ('extra_delay_s', 'speed_noise_std', 'accel_noise_std', 'report_jitter_s'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f'disturbance {name} must be finite and >= 0, got {value}')
        for name in ('throttle_tau_s', 'brake_tau_s'):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ValueError(f'disturbance {name} must be >= 0 or null, got {value}')
        if not 0.0 <= self.report_drop_prob <= 1.0:
            raise ValueError(f'report_drop_prob must be in [0, 1], got {self.report_drop_prob}')
        if not (math.isfinite(self.gain_error) and self.gain_error > -1.0):
            raise ValueError(f'gain_error must be > -1, got {self.gain_error}')
        for name in ('speed_bias', 'accel_bias'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'disturbance {name} must be finite')

    @classmethod
    def from_mapping(cls, data: Mapping | None) -> Disturbances:
        return dataclass_from_mapping(cls, data, 'disturbance')


@dataclass(frozen=True)
class VehicleState:
    t: float
    s: float
    v: float
    a: float


class DeadTimeLag:
    """A pure dead time followed by a first-order lag, exact for piecewise-constant input."""

    def __init__(self, dead_time_s: float, tau_s: float, initial: float = 0.0):
        self.dead_time_s = dead_time_s
        self.tau_s = tau_s
        self.output = initial
        self._history: deque[tuple[float, float]] = deque([(-math.inf, initial)])

    def settle(self, value: float) -> None:
        self.output = value
        self._history = deque([(-math.inf, value)])

    def cut(self) -> None:
        """The command is cut: what is still in the dead time may only fall, never exceed
        the present output, so the output never rises after the cut."""
        ceiling = self.output
        history = deque()
        for t, v in self._history:
            ceiling = min(v, ceiling)
            history.append((t, ceiling))
        self._history = history

    def step(self, t: float, dt: float, command: float) -> float:
        """Feed `command` issued at t; return the output at t + dt."""
        self._history.append((t, command))
        cutoff = t - self.dead_time_s + 1e-9
        while len(self._history) > 1 and self._history[1][0] <= cutoff:
            self._history.popleft()
        delayed = self._history[0][1]
        if self.tau_s <= 0:
            self.output = delayed
        else:
            self.output += (delayed - self.output) * (1.0 - math.exp(-dt / self.tau_s))
        return self.output


class LongitudinalVehicle:
    """The plant: integrate with `step(dt, throttle_pct, brake_decel)`.

    It starts cruising: the actuators are settled at the throttle that holds v0 at s0.
    """

    def __init__(self, params: VehicleParams, disturbances: Disturbances | None = None,
                 s0: float = -10.0, v0: float = 5.0, t0: float = 0.0):
        self.params = params
        self.disturbances = disturbances or Disturbances()
        d = self.disturbances
        throttle_tau = params.throttle_tau_s if d.throttle_tau_s is None else d.throttle_tau_s
        brake_tau = params.brake_tau_s if d.brake_tau_s is None else d.brake_tau_s
        self.powertrain = DeadTimeLag(params.throttle_dead_time_s + d.extra_delay_s, throttle_tau)
        self.brake = DeadTimeLag(params.brake_dead_time_s + d.extra_delay_s, brake_tau)
        self.state = VehicleState(t0, s0, v0, 0.0)
        self.settle_at_cruise()

    def cruise_throttle(self) -> float:
        """Pedal % that holds the current speed at the current position."""
        st = self.state
        force = self.params.resistance_force(max(st.v, 0.0), st.s)
        return self.params.throttle_for_force(force / (1.0 + self.disturbances.gain_error), st.v)

    def settle_at_cruise(self) -> None:
        moving = self.state.v > STANDSTILL_SPEED
        self.settle_actuators(self.cruise_throttle() if moving else 0.0, 0.0)

    def settle_actuators(self, throttle_pct: float, brake_decel: float) -> None:
        """Put both actuators in steady state at these requests (no history in flight)."""
        self.powertrain.settle(_clamp(throttle_pct, 0.0, 100.0))
        self.brake.settle(_clamp(brake_decel, 0.0, self.params.max_brake_decel))

    def reset(self, s: float, v: float, t: float | None = None) -> None:
        """Place the vehicle (used while the ECU holds it at its start point)."""
        self.state = VehicleState(self.state.t if t is None else t, s, v, 0.0)

    @property
    def throttle_output_pct(self) -> float:
        return self.powertrain.output

    @property
    def brake_output_decel(self) -> float:
        return self.brake.output

    def step(self, dt: float, throttle_pct: float, brake_decel: float) -> VehicleState:
        if not dt > 0:
            raise ValueError(f'dt must be > 0, got {dt}')
        p = self.params
        gain = 1.0 + self.disturbances.gain_error
        st = self.state
        throttle = self.powertrain.step(st.t, dt, _clamp(throttle_pct, 0.0, 100.0))
        brake = self.brake.step(st.t, dt, _clamp(brake_decel, 0.0, p.max_brake_decel))
        brake = min(brake * gain, p.max_brake_decel)
        m = p.effective_mass
        # Forces that act regardless of direction, and those that only resist motion.
        active = gain * p.throttle_force(throttle, st.v) - p.grade_force(st.s) - p.drag_force(st.v)
        holding = p.rolling_force(st.s) + m * brake
        v = st.v
        if v > STANDSTILL_SPEED:
            v_new = max(v + (active - holding) / m * dt, 0.0)
        elif v < -STANDSTILL_SPEED:
            v_new = min(v + (active + holding) / m * dt, 0.0)
        elif abs(active) <= holding:
            v_new = 0.0  # static: brake and rolling resistance hold the car
        else:
            v_new = v + (active - math.copysign(holding, active)) / m * dt
        s_new = st.s + 0.5 * (v + v_new) * dt
        self.state = VehicleState(st.t + dt, s_new, v_new, (v_new - v) / dt)
        return self.state


def _clamp(x: float, lo: float, hi: float) -> float:
    if x != x:  # NaN: treat as no request
        return lo
    return min(max(x, lo), hi)
