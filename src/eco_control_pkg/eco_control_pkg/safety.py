"""Safety monitors of the tracker, evaluated every control step.

- staleness of the plan and of the vehicle state (an emergency stop when either is old);
- the tracking error monitor (ERROR status above a threshold);
- the stop-line overshoot prediction on red (ERROR status when, braking at the comfort
  limit from now on, the vehicle would stop past the stop line while the red lasts).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SafetyLimits:
    plan_timeout_s: float = 0.5
    state_timeout_s: float = 0.2
    tracking_error_limit_m: float = 3.0
    stop_line: float = 160.0
    comfort_brake_decel: float = 3.0     # a_brake_max_comfort in the overshoot prediction
    overshoot_tolerance_m: float = 0.5


def is_stale(now: float, stamp: float | None, timeout: float) -> bool:
    """True when there is no stamp or it is older than `timeout` (or implausibly new)."""
    if stamp is None:
        return True
    age = now - stamp
    # A stamp far in the future is a clock error, not fresh data.
    return age > timeout or age < -timeout


def predicted_stop_position(s: float, v: float, decel: float) -> float:
    """Where the vehicle stops when it brakes at `decel` from now on."""
    v = max(v, 0.0)
    return s + v * v / (2.0 * decel)


@dataclass(frozen=True)
class RedPhase:
    """The red in force now for the approach: it ends (goes green) at `until`."""
    until: float


def stop_line_overshoot(now: float, s: float, v: float, red: RedPhase | None,
                        limits: SafetyLimits) -> str:
    """Reason text when a red-light stop-line overshoot is predicted, else ''.

    Only before the stop line and only while red. A vehicle that at its current speed
    reaches the line after the red ends is not overshooting: an eco approach that arrives
    at the start of green is exactly what the planner aims for, and it cannot stop in
    time in the last metres by design.
    """
    if red is None or s > limits.stop_line:
        return ''
    stop_at = predicted_stop_position(s, v, limits.comfort_brake_decel)
    if stop_at <= limits.stop_line + limits.overshoot_tolerance_m:
        return ''
    gap = limits.stop_line - s
    arrival = now + (gap / v if v > 1e-3 else float('inf'))
    if arrival >= red.until:
        return ''
    return (f'predicted stop-line overshoot on red: stop at {stop_at:.1f} m > '
            f'{limits.stop_line:.1f} m, arrival {arrival - now:.1f} s before green in '
            f'{red.until - now:.1f} s')


def tracking_error_reason(e_s: float, limits: SafetyLimits) -> str:
    if abs(e_s) > limits.tracking_error_limit_m:
        return f'tracking error {e_s:+.2f} m exceeds {limits.tracking_error_limit_m:.1f} m'
    return ''
