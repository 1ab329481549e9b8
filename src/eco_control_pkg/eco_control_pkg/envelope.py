"""The tracker's safety envelope: a speed governor and a stop-line guard, every control step.

Both act on the acceleration command after the feed-forward and PID, before the pedal map,
in the ROS-free core: the node, the closed-loop harness and the lockstep apply the same
rule. They only ever lower the command, so a plan the envelope does not bind is tracked
exactly as before (measured: the nominal optimization and analytical runs are unchanged to
the last digit). Inputs are the tracker's own prediction of the vehicle τ ahead
(delay_compensation_s, with the commands still in its pipe) and its measured acceleration,
never the plan: a plan that is wrong, a PID wound up by a sluggish actuator or an
unmodelled grade cannot push the vehicle through the envelope. The controller integrates
the error only with the command the envelope let through (anti-windup).

Speed governor. The command is capped so that the speed predicted τ ahead approaches v_max
no faster than over `governor_time_s`:

    a_cmd ≤ (v_max − v̂) / governor_time_s

`governor_time_s` stands for the part of the actuator response the tracker's delay model
does not know (eco-run sets it to at least the vehicle's dead time + lag): the larger it
is, the earlier the approach to v_max flattens. v_max + speed_margin is the bound a run is
judged against (docs/METHOD.md).

Stop-line guard. While a red is in force (the latest accepted SPaT's end of the current
red, extended by every red an accepted document announced: the tracker's RedMemory), the
vehicle is kept inside the union of two safe sets, each of which it never leaves by
slowing down. Both look past the response time τr = `guard_delay_s` (eco-run: the vehicle's
dead time + lag), over which the vehicle keeps its measured acceleration a⁺ = max(a, 0)
(the commands already in the actuator's pipe; braking is not relied on):

    v_r = v̂ + a⁺·τr,  d_r = (line − ŝ) − v̂·τr − ½·a⁺·τr²
    braking envelope: v_r ≤ sqrt(2·guard_decel·(d_r − guard_margin_m))
        cap (v_stop − v_r)/governor_time_s: never accelerate out of it
    time envelope: the constant acceleration that covers d_r in the red's remaining time
        after τr (plus guard_green_margin_s), a_time = 2·(d_r − v_r·r)/r², is at least
        −guard_decel: any weaker command arrives after the red's end; cap a_time

The guard's cap is the looser of the two sets' caps: a glide that arrives at the start of
green is in the time envelope, a vehicle far from the line is in the braking envelope.
Outside both, it brakes onto the line with the deceleration the stop needs, up to
guard_max_decel, and it never gives up once it started braking for that red.

Dilemma zone. When the vehicle is first found outside both sets for a red and stopping
before the line would need more than guard_max_decel (it can no longer stop), the guard
does not brake: a stop in the intersection is worse than a crossing at the latest moment
of the red. The vehicle goes on under the speed governor; the entry is counted
(dilemma_entries) and reported as its own outcome. The verdict holds for that red: a
vehicle that braked into the envelope's edge keeps braking (a guard that re-judged it
every step would release the brake exactly when a delayed actuator needs it most).

The guard uses the end of the red the SPaT gives for the current event (its likely end)
and RedMemory, not the conservative max_end: in the bench's SPaT max_end is the likely end
+ 6 s in every run, and guarding it would stop every eco approach that plans the start of
green. A red extension the SPaT then announces is a new red (a later end), judged afresh.
"""
from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass


class Intervention(enum.StrEnum):
    NONE = ''
    SPEED = 'speed_governor'        # the command was lowered to hold v_max
    STOP_LINE = 'stop_line_guard'   # the command was lowered to keep a stop before the line
    DILEMMA = 'dilemma_zone'        # the vehicle could no longer stop before the line on red
    GAP = 'time_gap'                # the command was lowered to hold the time gap (gap.py)
    GAP_BRAKE = 'collision_brake'   # ... to keep a stop behind the braking lead possible


@dataclass(frozen=True)
class EnvelopeConfig:
    v_max: float = 11.0              # the speed limit the governor holds (m/s)
    speed_margin: float = 0.5        # allowance above v_max a run is judged against (m/s)
    governor_time_s: float = 1.5     # approach time constant to v_max (s)
    stop_line: float = 160.0
    guard_decel: float = 2.5         # the braking envelope's deceleration (m/s²)
    guard_max_decel: float = 4.0     # the strongest braking the guard commands (m/s²)
    guard_margin_m: float = 1.0      # the guard stops this far before the line (m)
    guard_delay_s: float = 0.3       # response time the guard allows before braking bites (s)
    guard_green_margin_s: float = 0.0  # the time envelope asks arrival this long after the red


@dataclass(frozen=True)
class EnvelopeResult:
    a_cmd: float
    intervention: Intervention = Intervention.NONE


def speed_cap(v_pred: float, cfg: EnvelopeConfig) -> float:
    """The highest command that approaches v_max over governor_time_s."""
    return (cfg.v_max - v_pred) / cfg.governor_time_s


class StopLineGuard:
    """The stop-line guard of one drive (it remembers the red it engaged for)."""

    def __init__(self, cfg: EnvelopeConfig):
        self.cfg = cfg
        self.reset()

    def reset(self) -> None:
        self._red_until: float | None = None   # the red it engaged for
        self._dilemma = False

    def allowed_speed(self, now: float, s_pred: float, v_pred: float,
                      red_until: float) -> tuple[float, float]:
        """The highest safe speed here, and the deceleration a stop before the line needs.

        Safe is the union of two sets, each of which the vehicle never leaves by slowing
        down: it can still stop before the line (the braking envelope), or at its speed it
        reaches the line only after the red has ended (the time envelope)."""
        cfg = self.cfg
        v = max(v_pred, 0.0)
        to_line = cfg.stop_line - s_pred
        room = to_line - cfg.guard_margin_m - v * cfg.guard_delay_s
        needed = v * v / (2.0 * room) if room > 0 else (math.inf if v > 1e-3 else 0.0)
        v_stop = math.sqrt(2.0 * cfg.guard_decel * max(room, 0.0))
        remaining = red_until + cfg.guard_green_margin_s - now
        v_time = to_line / remaining if remaining > 1e-6 else math.inf
        return max(v_stop, v_time), needed

    def step(self, now: float, s_pred: float, v_pred: float, red_until: float | None,
             a_now: float = 0.0) -> tuple[float, Intervention]:
        """The guard's cap on the command (inf: no cap) and what it did. a_now is the
        vehicle's measured acceleration: over the response time the commands already in
        the actuator's pipe keep it (only a positive one counts: braking is not relied on)."""
        cfg = self.cfg
        if red_until is None or now >= red_until or s_pred >= cfg.stop_line:
            self.reset()                       # no red, or past the line: nothing to guard
            return math.inf, Intervention.NONE
        v, carry, lag = max(v_pred, 0.0), max(a_now, 0.0), cfg.guard_delay_s
        to_line = cfg.stop_line - s_pred
        v_lag = v + carry * lag                # where the response time leaves it
        s_lag = v * lag + 0.5 * carry * lag * lag
        caps = []
        # braking envelope: after the response time it can still stop before the line
        room = to_line - cfg.guard_margin_m - s_lag
        needed = v_lag * v_lag / (2.0 * room) if room > 0 else (
            math.inf if v_lag > 1e-3 else 0.0)
        v_stop = math.sqrt(2.0 * cfg.guard_decel * max(room, 0.0))
        if v_lag <= v_stop:
            caps.append((v_stop - v_lag) / cfg.governor_time_s)
        # time envelope: the strongest acceleration that, held from the end of the
        # response time on, brings the vehicle to the line no sooner than the red's end
        remaining = red_until + cfg.guard_green_margin_s - now
        if remaining <= lag:                   # the red ends before a new command bites
            if v * remaining + 0.5 * carry * remaining * remaining <= to_line:
                caps.append(math.inf)
        else:
            a_time = time_envelope_accel(to_line - s_lag, v_lag, remaining - lag)
            if a_time >= -cfg.guard_decel:
                caps.append(a_time)
        if caps:
            return max(caps), Intervention.NONE
        if self._red_until is None or red_until > self._red_until + 1e-6:
            # the first time this red finds the vehicle outside both: can it still stop?
            self._red_until = red_until
            self._dilemma = needed > cfg.guard_max_decel
        if self._dilemma:
            return math.inf, Intervention.DILEMMA
        return -min(needed, cfg.guard_max_decel), Intervention.STOP_LINE


def time_envelope_accel(distance: float, v: float, duration: float) -> float:
    """The constant acceleration from speed v that covers `distance` in exactly `duration`:
    any weaker one arrives later. -inf when none keeps the vehicle moving until then (it
    is already at or past the line, or would have to stop short of it)."""
    if distance <= 0 or v > 2.0 * distance / duration:
        return -math.inf
    return 2.0 * (distance - v * duration) / (duration * duration)


def apply_envelope(a_cmd: float, now: float, s_pred: float, v_pred: float,
                   red_until: float | None, cfg: EnvelopeConfig,
                   guard: StopLineGuard, a_now: float = 0.0) -> EnvelopeResult:
    """The command inside the envelope, and the intervention that bound it (if any)."""
    out, why = a_cmd, Intervention.NONE
    cap = speed_cap(v_pred, cfg)
    if cap < out:
        out, why = cap, Intervention.SPEED
    cap, guarded = guard.step(now, s_pred, v_pred, red_until, a_now)
    if guarded is Intervention.DILEMMA:
        return EnvelopeResult(out, Intervention.DILEMMA)  # go on, under the speed governor
    if cap < out:
        out, why = cap, Intervention.STOP_LINE
    return EnvelopeResult(out, why)


# The envelope's counts as every report names them: the tracker's /control/status keys,
# the lockstep's sweep rows and campaign cells, eco-run's monitor.json.
COUNT_KEYS = ('governor_steps', 'guard_steps', 'dilemma_entries', 'gap_steps',
              'gap_brake_steps')


def envelope_counts(interventions: Mapping[str, int], dilemma_entries: int) -> dict[str, int]:
    """Control steps the speed governor, the stop-line guard and the gap layer (its
    time-gap and collision caps) bound the command, and how often the vehicle entered the
    dilemma zone."""
    return {'governor_steps': int(interventions.get(Intervention.SPEED.value, 0)),
            'guard_steps': int(interventions.get(Intervention.STOP_LINE.value, 0)),
            'dilemma_entries': int(dilemma_entries),
            'gap_steps': int(interventions.get(Intervention.GAP.value, 0)),
            'gap_brake_steps': int(interventions.get(Intervention.GAP_BRAKE.value, 0))}


def counts_from_status(values: Mapping[str, str]) -> dict[str, int]:
    """The counts back from /control/status key-values (0 for a key that is missing or not
    a number: a tracker that never published one)."""
    out = {}
    for key in COUNT_KEYS:
        try:
            out[key] = int(values.get(key) or 0)
        except ValueError:
            out[key] = 0
    return out
