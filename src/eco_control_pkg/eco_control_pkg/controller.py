"""The longitudinal tracker: feed-forward plus PID, delay compensation, smooth and safe stop.

Control law in TRACKING (τ = delay_compensation_s, ref = plan sampled at now + τ):

    ŝ, v̂     = the measured state predicted τ ahead with the commands still in the pipe
    e_s, e_v = s_ref − ŝ,  v_ref − v̂
    a_cmd    = kff·a_ref + kp_s·e_s + kp_v·e_v + ki_s·∫e_s dt      (clamped to [a_min, a_max])

then the safety envelope (eco_control_pkg.envelope: the speed governor and the stop-line
guard) lowers a_cmd where it must, and a_cmd becomes pedals through the inverse vehicle
model or calibrated maps, then the PedalShaper (mutual exclusion, hysteresis, rate
limits). Comparing the reference τ ahead with the state predicted τ ahead keeps the
feedback consistent: comparing it with the current state would read the distance travelled
during τ as a position error.

This module is ROS-free; the node, the closed-loop harness and the lockstep simulator
drive the same `LongitudinalController.step`.
"""
from __future__ import annotations

import enum
import math
from collections import Counter, deque
from dataclasses import dataclass, field, replace
from typing import Protocol

from eco_common.lead import LeadPrediction
from eco_common.trajectory import EgoState, Trajectory

from eco_control_pkg.envelope import (
    EnvelopeConfig,
    Intervention,
    StopLineGuard,
    apply_envelope,
    envelope_counts,
)
from eco_control_pkg.gap import GapConfig, gap_cap
from eco_control_pkg.pedal_map import PedalLimits, PedalRequest, PedalShaper
from eco_control_pkg.safety import (
    RedPhase,
    SafetyLimits,
    is_stale,
    stop_line_overshoot,
    tracking_error_reason,
)


class Mode(enum.StrEnum):
    WAIT_ECU = 'WAIT_ECU'                 # node: no READY/ACTIVE ECU yet
    ENGAGING = 'ENGAGING'                 # node: enable handshake in progress
    HOLD_ENTRY_SPEED = 'HOLD_ENTRY_SPEED'  # before s reaches engage_s: speed-only control
    TRACKING = 'TRACKING'
    STOPPED_HOLD = 'STOPPED_HOLD'         # the plan says stopped: brake held at standstill
    EMERGENCY_STOP = 'EMERGENCY_STOP'     # stale plan or state: brake to a stop
    FAULT = 'FAULT'                       # node: the ECU reported a fault / disengaged


@dataclass(frozen=True)
class TrackerGains:
    kff: float = 1.0            # feed-forward gain on the planned acceleration
    kp_s: float = 0.8           # (m/s²)/m
    kp_v: float = 1.5           # (m/s²)/(m/s)
    ki_s: float = 0.05          # (m/s²)/(m·s)
    integral_limit: float = 0.5  # |ki_s·∫e_s| clamp (m/s²)
    integral_min_speed: float = 0.5  # no integration below this speed (reference and actual)
    hold_kp_v: float = 1.0      # entry-speed hold, speed-only P gain


@dataclass(frozen=True)
class StopConfig:
    standstill_speed: float = 0.1    # below this the vehicle counts as stopped
    stop_ref_speed: float = 0.1      # the reference counts as stopped below this
    go_ref_speed: float = 0.2        # leave STOPPED_HOLD when the reference exceeds it...
    go_ref_accel: float = 0.1        # ...or plans this acceleration
    hold_brake_decel: float = 1.5    # brake held at standstill (m/s²)
    smooth_stop_speed: float = 0.5   # below this, on a planned stop, no throttle...
    smooth_stop_decel: float = 0.4   # ...and at least this decel, so the stop is firm


@dataclass(frozen=True)
class ControllerConfig:
    gains: TrackerGains = field(default_factory=TrackerGains)
    pedals: PedalLimits = field(default_factory=PedalLimits)
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    stop: StopConfig = field(default_factory=StopConfig)
    envelope: EnvelopeConfig = field(default_factory=EnvelopeConfig)
    gap: GapConfig = field(default_factory=GapConfig)
    control_period_s: float = 0.02
    delay_compensation_s: float = 0.2
    a_min: float = -4.0
    a_max: float = 2.0
    entry_speed: float = 5.0
    engage_s: float = 0.0
    emergency_decel: float = 3.0


@dataclass(frozen=True)
class ControlOutput:
    mode: Mode
    a_cmd: float
    throttle_pct: float
    brake_decel: float
    s_ref: float = float('nan')   # reference at `now` (what the evaluator compares with)
    v_ref: float = float('nan')
    a_ref: float = float('nan')
    s: float = float('nan')
    v: float = float('nan')
    e_s: float = float('nan')     # s_ref − s at now
    e_v: float = float('nan')
    plan_age_s: float = float('nan')
    state_age_s: float = float('nan')
    error: str = ''               # non-empty: the ERROR status reason
    envelope: str = ''            # the envelope's intervention this step (Intervention)
    gap: float = float('nan')     # the gap to the lead τ ahead (m; nan: no lead)

    @property
    def is_error(self) -> bool:
        return bool(self.error)


class PedalMap(Protocol):  # ModelPedalMap or CalibratedPedalMap
    def request(self, a_cmd: float, v: float, s: float) -> PedalRequest: ...


class LongitudinalController:
    """One instance per drive. `step` is called at the control rate."""

    def __init__(self, config: ControllerConfig, pedal_map: PedalMap):
        self.config = config
        self.pedal_map = pedal_map
        self.shaper = PedalShaper(config.pedals)
        self.guard = StopLineGuard(config.envelope)
        n_pipe = max(0, round(config.delay_compensation_s / config.control_period_s))
        self._pipe: deque[float] = deque([0.0] * n_pipe, maxlen=n_pipe) if n_pipe else deque()
        self.reset()

    def reset(self):
        """Forget the drive: integrator, pedals, latched engagement and emergency."""
        self.shaper.reset()
        self.guard.reset()
        self._integral = 0.0
        self._engaged = False
        self._engaged_at = -math.inf
        self._emergency_reason = ''
        self._stopped_hold = False
        self._last_now: float | None = None
        # control steps per envelope intervention, and how often a dilemma zone was entered
        self.interventions: Counter[str] = Counter()
        self.dilemma_entries = 0
        self._in_dilemma = False
        self._gap = math.nan
        for i in range(len(self._pipe)):
            self._pipe[i] = 0.0

    def reconfigure(self, config: ControllerConfig) -> None:
        """Apply changed gains and limits mid-drive, keeping the controller's state.

        The delay compensation and the control period size the command pipe, so they
        only change through a new controller.
        """
        if (config.delay_compensation_s, config.control_period_s) != \
                (self.config.delay_compensation_s, self.config.control_period_s):
            raise ValueError('delay_compensation_s and the control period are fixed at start-up')
        self.config = config
        self.shaper.limits = config.pedals
        self.guard.cfg = config.envelope

    @property
    def envelope_counts(self) -> dict[str, int]:
        """The envelope's interventions so far in this drive (envelope.COUNT_KEYS)."""
        return envelope_counts(self.interventions, self.dilemma_entries)

    @property
    def engaged(self) -> bool:
        """True once the vehicle reached engage_s: from then the plans are followed."""
        return self._engaged

    def step(self, now: float, state: EgoState | None, plan: Trajectory | None,
             red: RedPhase | None = None, lead: LeadPrediction | None = None) -> ControlOutput:
        cfg = self.config
        dt = cfg.control_period_s if self._last_now is None else now - self._last_now
        dt = min(max(dt, 1e-3), 5 * cfg.control_period_s)
        self._last_now = now
        state_age = now - state.stamp if state is not None else float('nan')
        plan_age = now - plan.stamp if plan is not None else float('nan')

        stale_state = is_stale(now, state.stamp if state else None, cfg.safety.state_timeout_s)
        if state is not None and not stale_state and state.s >= cfg.engage_s \
                and not self._engaged:
            self._engaged = True
            self._engaged_at = now
        # A plan is needed from the engagement on: "no plan yet" ages from that moment, so
        # a planner whose first plan is a cycle late costs an entry-speed hold, not a stop.
        awaiting_first_plan = plan is None and self._engaged
        plan_stamp = self._engaged_at if awaiting_first_plan else (plan.stamp if plan else None)
        stale_plan = self._engaged and is_stale(now, plan_stamp, cfg.safety.plan_timeout_s)
        if stale_state:
            cause = 'vehicle state lost' if state is None else \
                f'vehicle state stale ({state_age * 1e3:.0f} ms)'
            self._emergency_reason = cause
        elif stale_plan:
            cause = 'no plan' if plan is None else f'plan stale ({plan_age * 1e3:.0f} ms)'
            self._emergency_reason = cause
        elif self._emergency_reason and state.v < cfg.stop.standstill_speed:
            self._emergency_reason = ''  # cause gone and stopped: resume
        if self._emergency_reason:
            return self._emergency(state, plan, now, dt, plan_age, state_age)

        if not self._engaged or awaiting_first_plan:
            return self._hold_entry_speed(now, state, red, lead, dt, plan_age, state_age)
        return self._track(now, state, plan, red, lead, dt, plan_age, state_age)

    # -- modes ---------------------------------------------------------------------------

    def _emergency(self, state, plan, now, dt, plan_age, state_age) -> ControlOutput:
        cfg = self.config
        self._integral = 0.0
        self._stopped_hold = False
        # Brake decel is requested directly: the inverse model would credit the resistance
        # and the driver-visible decel is what the emergency rule specifies.
        req = PedalRequest(-cfg.emergency_decel, 0.0, cfg.emergency_decel)
        pedals = self.shaper.shape(req, dt)
        self._commit(-cfg.emergency_decel)
        ref = plan.sample(now) if plan is not None else None
        return self._output(Mode.EMERGENCY_STOP, -cfg.emergency_decel, pedals, state, ref,
                            plan_age, state_age, 'emergency stop: ' + self._emergency_reason)

    def _hold_entry_speed(self, now, state, red, lead, dt, plan_age, state_age) -> ControlOutput:
        cfg = self.config
        e_v = cfg.entry_speed - state.v
        a_cmd = _clamp(cfg.gains.hold_kp_v * e_v, cfg.a_min, cfg.a_max)
        s_hat, v_hat = self._predict(state)
        a_cmd, why = self._envelope(a_cmd, now, s_hat, v_hat, state.a, red, lead)
        pedals = self.shaper.shape(self.pedal_map.request(a_cmd, state.v, state.s), dt)
        self._commit(a_cmd)
        out = self._output(Mode.HOLD_ENTRY_SPEED, a_cmd, pedals, state, None, plan_age,
                           state_age, '')
        return replace(out, v_ref=cfg.entry_speed, a_ref=0.0, e_v=e_v, envelope=why,
                       gap=self._gap)

    def _track(self, now, state, plan, red, lead, dt, plan_age, state_age) -> ControlOutput:
        cfg, g, st = self.config, self.config.gains, self.config.stop
        ref_now = plan.sample(now)
        ref = plan.sample(now + cfg.delay_compensation_s)
        s_hat, v_hat = self._predict(state)

        going = ref.v > st.go_ref_speed or ref.a > st.go_ref_accel
        ref_stopped = ref.v < st.stop_ref_speed and ref_now.v < st.stop_ref_speed
        if self._stopped_hold:
            if going:
                self._stopped_hold = False
                self._integral = 0.0
        elif ref_stopped and not going and state.v < st.standstill_speed:
            # (not `going`: a start planned within τ must not re-enter the hold it left)
            self._stopped_hold = True
            self._integral = 0.0

        error = stop_line_overshoot(now, state.s, state.v, red, cfg.safety)
        if self._stopped_hold:
            req = PedalRequest(-st.hold_brake_decel, 0.0, st.hold_brake_decel)
            pedals = self.shaper.shape(req, dt)
            self._commit(0.0)
            return self._output(Mode.STOPPED_HOLD, -st.hold_brake_decel, pedals, state,
                                ref_now, plan_age, state_age, error)

        e_s = ref.s - s_hat
        e_v = ref.v - v_hat
        a_pd = g.kff * ref.a + g.kp_s * e_s + g.kp_v * e_v
        a_unsat = a_pd + g.ki_s * self._integral
        a_cmd = _clamp(a_unsat, cfg.a_min, cfg.a_max)
        smooth_stop = (state.v < st.smooth_stop_speed and ref.v < st.smooth_stop_speed
                       and ref.a <= 0.0)
        if smooth_stop:
            # Near a planned stop the last decimetres are not worth a throttle pulse: keep
            # decelerating firmly so the vehicle comes to rest instead of creeping.
            a_cmd = min(a_cmd, -st.smooth_stop_decel)
        a_cmd, why = self._envelope(a_cmd, now, s_hat, v_hat, state.a, red, lead)
        # anti-windup: the integrator sees the command the envelope let through, so it
        # never winds up against a cap (conditional integration, as at a_min / a_max)
        self._integrate(e_s, a_unsat, a_cmd, state.v, ref.v, dt, smooth_stop)

        pedals = self.shaper.shape(self.pedal_map.request(a_cmd, v_hat, s_hat), dt)
        self._commit(a_cmd)
        out = self._output(Mode.TRACKING, a_cmd, pedals, state, ref_now, plan_age,
                           state_age, error)
        return replace(out, error=error or tracking_error_reason(out.e_s, cfg.safety),
                       envelope=why, gap=self._gap)

    # -- helpers -------------------------------------------------------------------------

    def _envelope(self, a_cmd: float, now: float, s_hat: float, v_hat: float, a_now: float,
                  red: RedPhase | None, lead: LeadPrediction | None) -> tuple[float, str]:
        """The command inside the safety envelope, counted per intervention."""
        cfg = self.config
        res = apply_envelope(a_cmd, now, s_hat, v_hat, None if red is None else red.until,
                             cfg.envelope, self.guard, a_now)
        dilemma = res.intervention is Intervention.DILEMMA
        if dilemma and not self._in_dilemma:
            self.dilemma_entries += 1
        self._in_dilemma = dilemma
        out, why = res.a_cmd, res.intervention
        self._gap = math.nan
        if lead is not None:
            # the car ahead bounds every command, a dilemma zone's included
            cap, self._gap, collision = gap_cap(
                now, s_hat, v_hat, a_now, lead, cfg.gap, cfg.delay_compensation_s,
                cfg.envelope.guard_delay_s, cfg.envelope.governor_time_s)
            if cap < out:
                out, why = cap, Intervention.GAP_BRAKE if collision else Intervention.GAP
        if why:
            self.interventions[why.value] += 1
        return _clamp(out, cfg.a_min, cfg.a_max), why.value

    def _predict(self, state: EgoState) -> tuple[float, float]:
        """State τ ahead, integrating the commands issued in the last τ (still in the pipe)."""
        s, v = state.s, max(state.v, 0.0)
        step = self.config.control_period_s
        for a in self._pipe:
            v_next = max(v + a * step, 0.0)
            s += 0.5 * (v + v_next) * step
            v = v_next
        return s, v

    def _integrate(self, e_s, a_unsat, a_cmd, v, v_ref, dt, smooth_stop):
        g = self.config.gains
        if g.ki_s == 0.0 or smooth_stop:
            return
        if v < g.integral_min_speed and v_ref < g.integral_min_speed:
            return  # at low speed the resistance model and static friction dominate
        saturated_high = a_unsat > a_cmd and e_s > 0
        saturated_low = a_unsat < a_cmd and e_s < 0
        if saturated_high or saturated_low:
            return  # conditional integration: never wind further into a saturation
        limit = g.integral_limit / g.ki_s
        self._integral = _clamp(self._integral + e_s * dt, -limit, limit)

    def _commit(self, a_cmd: float):
        if self._pipe.maxlen:
            self._pipe.append(a_cmd)

    @staticmethod
    def _output(mode, a_cmd, pedals, state, ref, plan_age, state_age, error) -> ControlOutput:
        kw = {}
        if state is not None:
            kw.update(s=state.s, v=state.v)
        if ref is not None:
            kw.update(s_ref=ref.s, v_ref=ref.v, a_ref=ref.a)
            if state is not None:
                kw.update(e_s=ref.s - state.s, e_v=ref.v - state.v)
        return ControlOutput(mode=mode, a_cmd=a_cmd, throttle_pct=pedals.throttle_pct,
                             brake_decel=pedals.brake_decel, plan_age_s=plan_age,
                             state_age_s=state_age, error=error, **kw)


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x
