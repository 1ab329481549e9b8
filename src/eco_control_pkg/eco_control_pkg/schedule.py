"""When the tracker computes and sends a command: the one scheduling rule of the node and
the lockstep simulator.

With command_on_state, a step runs as soon as a fresh vehicle state arrives (at most every
min_command_interval_s), so each command is computed from a state that is only
transport-latency old. The control timer then only fills gaps: it steps when no step
happened for command_fallback_periods periods, or every 0.75 period once the state stream
has stopped (no state for 1.5 periods), so the ECU keeps getting commands (timeout 100 ms)
whatever the state does. Without command_on_state the timer steps every period.
Times are seconds on any monotonic clock (the node's time.monotonic, the lockstep's
simulated time).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

_EPS = 1e-9  # simulated times on a 10 ms grid are not exact binary fractions


@dataclass(frozen=True)
class ScheduleConfig:
    period_s: float = 0.02
    command_on_state: bool = True
    min_command_interval_s: float = 0.016
    command_fallback_periods: float = 2.0

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ScheduleConfig:
        return cls(1.0 / float(values['control_rate_hz']), bool(values['command_on_state']),
                   float(values['min_command_interval_s']),
                   float(values['command_fallback_periods']))


class CommandSchedule:
    def __init__(self, config: ScheduleConfig):
        self.config = config
        self.last_step = -math.inf
        self.last_state = -math.inf

    def on_state(self, now: float) -> bool:
        """A fresh vehicle state arrived: step now?"""
        self.last_state = now
        cfg = self.config
        return cfg.command_on_state and now - self.last_step >= cfg.min_command_interval_s - _EPS

    def on_timer(self, now: float) -> bool:
        """The control timer fired: step now?"""
        cfg = self.config
        since = now - self.last_step
        if not cfg.command_on_state:
            return True
        if now - self.last_state > 1.5 * cfg.period_s:
            return since >= 0.75 * cfg.period_s - _EPS  # no state stream to ride on
        return since >= cfg.command_fallback_periods * cfg.period_s - _EPS

    def stepped(self, now: float) -> None:
        self.last_step = now
