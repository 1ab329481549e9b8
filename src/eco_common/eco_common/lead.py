"""The vehicle ahead: its typed prediction, its wire format and how every consumer judges it.

One definition for the planner cycle, the tracker's gap layer, the monitor, the recorder's
reader and the lead sources (a scripted profile, SUMO, or in the car a perception or V2X
stack publishing the same topic).

Frame: the approach, as the ego's own odometry (`s` m along it, stop line at the card's
stop_line). The ego's `s` is its front bumper; a lead's `s` is its *rear* bumper, so the
gap is `lead.s - ego.s` and an overlap (a collision) is a gap <= 0. `length` is the
lead's, so its front is `s + length`.

Wire format (topic_names.LEAD, trajectory_msgs/JointTrajectory, sensor-data QoS: it is
high-rate feedback whose loss is judged by age, never waited for):
- header.stamp: the measurement time; header.frame_id 'approach';
- joint_names ['lead_rear', 'lead_front']; point 0 (time_from_start 0) the measured state,
  positions [s, s + length], velocities [v, v], accelerations [a, a]; later points the
  source's prediction, relative to the stamp;
- no points: the source sees no vehicle ahead (free road, said positively).

Acceptance (`lead_problem`): finite numbers, times from the stamp strictly increasing,
0 < length <= MAX_LENGTH_M, speeds >= 0, positions never going back, no more than
MAX_POINTS points over at most MAX_HORIZON_S, a stamp not in the future, and the lead's
rear not behind the ego's front (a message that says so is not a vehicle *ahead*: it is a
sensor or frame fault, and accepting it would hide the real lead).

Loss (`LeadInput`): a lead that is not reported again within `timeout_s`, or whose
reports turn empty, is assumed to brake at `lost_decel` from its last measured state
(a phantom stopping ahead), never to have gone: a lost track is not a free road. Only
`clear_after_s` of uninterrupted free-road reports let the phantom go.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_LENGTH_M = 30.0        # an articulated truck is ~25 m
MAX_POINTS = 1000
MAX_HORIZON_S = 60.0
FUTURE_TOLERANCE_S = 0.2   # a stamp this far ahead of the receiver's clock is accepted
BEHIND_TOLERANCE_M = 0.0
SPEED_TOLERANCE = 0.05     # m/s below zero a prediction may dip (a solver's rounding)
POSITION_TOLERANCE = 1e-3  # m a predicted sample may fall behind the previous one
DEFAULT_LENGTH_M = 4.6
PREDICTION_HORIZON_S = 10.0
PREDICTION_DT_S = 0.1
LEAD_TIMEOUT_S = 0.5       # a lead not reported again within this is lost (10 Hz sources)
LEAD_LOST_DECEL = 8.0      # m/s²: a passenger car's full braking on a dry road
LEAD_CLEAR_AFTER_S = 1.0   # free-road reports needed before a lost lead is let go
JOINTS = ('lead_rear', 'lead_front')
# The car-following rule of the bench's planners: s_ego(t) <= s_lead(t) - (d0 + h·v(t)).
FOLLOW_MIN_GAP_M = 2.0     # d0: the gap standing in a queue
FOLLOW_TIME_GAP_S = 1.5    # h: the time gap planned when following
# The floor the tracker's gap layer holds and the monitor judges (below the planned one,
# so a plan that keeps its own rule never makes the layer act): gap >= d + h_min·v.
FLOOR_MIN_GAP_M = 2.0
FLOOR_TIME_GAP_S = 1.0
TIME_GAP_MIN_SPEED = 1.0   # m/s: below this the time gap is not defined (the gap is judged)


class LeadError(ValueError):
    """A lead message that cannot be a vehicle ahead; the text is the reason."""


@dataclass(frozen=True)
class LeadPrediction:
    """A vehicle ahead on the ego's lane: t (absolute s), s (its rear, m), v, a; t[0] is the
    measurement (`stamp`), later samples the prediction."""
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    length: float = DEFAULT_LENGTH_M
    source: str = ''

    @property
    def stamp(self) -> float:
        return float(self.t[0])

    @property
    def end_time(self) -> float:
        return float(self.t[-1])

    def at(self, when: float) -> tuple[float, float]:
        """(s, v) at `when`: interpolated inside the prediction, the first sample before it,
        and beyond its end the last speed held (a prediction's own continuation)."""
        t = self.t
        if when <= t[0]:
            return float(self.s[0]), float(self.v[0])
        if when >= t[-1]:
            v = float(self.v[-1])
            return float(self.s[-1]) + v * (when - float(t[-1])), v
        return float(np.interp(when, t, self.s)), float(np.interp(when, t, self.v))

    def positions(self, times) -> np.ndarray:
        """The lead's rear at each of `times` (the planners' constraint)."""
        times = np.asarray(times, dtype=float)
        s = np.interp(times, self.t, self.s)
        beyond = times > self.t[-1]
        s[beyond] = self.s[-1] + self.v[-1] * (times[beyond] - self.t[-1])
        return s

    def braking(self, decel: float, horizon_s: float = PREDICTION_HORIZON_S) -> LeadPrediction:
        """The last measured state braking at `decel` from its stamp: what a lost lead is
        assumed to do."""
        return predict(float(self.s[0]), float(self.v[0]), -abs(decel), self.length,
                       self.stamp, horizon_s, source=f'{self.source}:lost')


def predict(s: float, v: float, a: float, length: float, stamp: float,
            horizon_s: float = PREDICTION_HORIZON_S, dt: float = PREDICTION_DT_S,
            source: str = '') -> LeadPrediction:
    """Constant acceleration from a measured state, never reversing: a source's default
    prediction when it has no better one."""
    n = max(int(round(horizon_s / dt)), 1)
    tau = np.arange(n + 1) * dt
    v0 = max(float(v), 0.0)
    if a < 0 and v0 > 0:
        t_stop = v0 / -a
        moving = np.minimum(tau, t_stop)
        sp = s + v0 * moving + 0.5 * a * moving * moving
        vp = np.maximum(v0 + a * tau, 0.0)
        ap = np.where(tau < t_stop, a, 0.0)
    elif a < 0:
        sp, vp, ap = np.full(n + 1, float(s)), np.zeros(n + 1), np.zeros(n + 1)
    else:
        sp, vp, ap = s + v0 * tau + 0.5 * a * tau * tau, v0 + a * tau, np.full(n + 1, float(a))
    return LeadPrediction(stamp + tau, sp, vp, ap, float(length), source)


def lead_problem(lead: LeadPrediction, ego_s: float | None = None,
                 now: float | None = None) -> str:
    """'' for a lead the bench accepts, else the reason (one line)."""
    t, s, v, a = (np.asarray(x, dtype=float) for x in (lead.t, lead.s, lead.v, lead.a))
    if not (len(t) == len(s) == len(v) == len(a)) or len(t) == 0:
        return 'lead arrays of unequal length or empty'
    if len(t) > MAX_POINTS:
        return f'lead prediction of {len(t)} points (at most {MAX_POINTS})'
    for name, values in (('t', t), ('s', s), ('v', v), ('a', a)):
        if not np.all(np.isfinite(values)):
            return f'lead {name} is not finite'
    if not (isinstance(lead.length, (int, float)) and math.isfinite(lead.length)
            and 0.0 < lead.length <= MAX_LENGTH_M):
        return f'lead length {lead.length!r} m outside (0, {MAX_LENGTH_M:g}]'
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        return 'lead prediction times not increasing'
    if t[-1] - t[0] > MAX_HORIZON_S:
        return f'lead prediction of {t[-1] - t[0]:.0f} s (at most {MAX_HORIZON_S:g} s)'
    if float(v.min()) < -SPEED_TOLERANCE:
        return f'lead speed {float(v.min()):.2f} m/s < 0'
    if len(s) > 1 and float(np.diff(s).min()) < -POSITION_TOLERANCE:
        return 'lead prediction goes backwards'
    if now is not None and t[0] > now + FUTURE_TOLERANCE_S:
        return f'lead stamp {t[0] - now:.2f} s in the future'
    if ego_s is not None and s[0] < ego_s - BEHIND_TOLERANCE_M:
        return f'lead rear {s[0]:.2f} m is behind the ego front {ego_s:.2f} m'
    return ''


@dataclass(frozen=True)
class LeadSample:
    """The lead as it drove or was reported: its rear s, v, a and length at t (and which
    vehicle it was, where the source knows)."""
    t: float
    s: float
    v: float
    a: float
    length: float
    vehicle_id: str = ''


class LeadTrack:
    """A run's lead over time, from its samples (the source's truth, or the point 0 of
    every accepted report): the judge's gap and the benchmark drive's lead. Between two
    samples the earlier one is held at its speed; a sample older than `hold_s` is no lead
    (free road, or the vehicle changed)."""

    def __init__(self, samples: list[LeadSample], hold_s: float = LEAD_TIMEOUT_S):
        ordered = sorted(samples, key=lambda x: x.t)
        self.samples = ordered
        self.t = np.array([x.t for x in ordered], dtype=float)
        self.hold_s = hold_s

    def __len__(self) -> int:
        return len(self.samples)

    def sample_at(self, when: float) -> LeadSample | None:
        i = int(np.searchsorted(self.t, when + 1e-9, side='right')) - 1
        if i < 0 or when - self.t[i] > self.hold_s:
            return None
        return self.samples[i]

    def at(self, when: float) -> tuple[float, float] | None:
        """(rear s, v) at `when`, or None (eco_planner_pkg's LeadAt)."""
        x = self.sample_at(when)
        if x is None:
            return None
        return x.s + x.v * (when - x.t), x.v


# ------------------------------------------------------------------------- wire format

def lead_to_msg(lead: LeadPrediction | None, stamp: float | None = None):
    """The /perception/lead message; None is a free-road report (at `stamp`)."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from eco_common.time_util import to_duration_msg, to_time_msg
    from eco_common.topic_names import APPROACH_FRAME

    msg = JointTrajectory()
    msg.header.frame_id = APPROACH_FRAME
    msg.joint_names = list(JOINTS)
    if lead is None:
        msg.header.stamp = to_time_msg(0.0 if stamp is None else stamp)
        return msg
    msg.header.stamp = to_time_msg(lead.stamp)
    points = []
    for t, s, v, a in zip(lead.t, lead.s, lead.v, lead.a, strict=True):
        p = JointTrajectoryPoint()
        p.positions = [float(s), float(s) + lead.length]
        p.velocities = [float(v), float(v)]
        p.accelerations = [float(a), float(a)]
        p.time_from_start = to_duration_msg(float(t) - lead.stamp)
        points.append(p)
    msg.points = points
    return msg


def msg_to_lead(msg, source: str = '') -> LeadPrediction | None:
    """The inverse of lead_to_msg: None for a free-road report; LeadError (its reason) for
    a message that is not in the format. `lead_problem` then judges the content."""
    from eco_common.time_util import to_sec
    from eco_common.topic_names import APPROACH_FRAME

    if msg.header.frame_id != APPROACH_FRAME:
        raise LeadError(f'lead frame {msg.header.frame_id!r}, expected {APPROACH_FRAME!r}')
    if list(msg.joint_names) != list(JOINTS):
        raise LeadError(f'lead joint_names {list(msg.joint_names)}, expected {list(JOINTS)}')
    if not msg.points:
        return None
    if len(msg.points) > MAX_POINTS:
        raise LeadError(f'lead prediction of {len(msg.points)} points (at most {MAX_POINTS})')
    stamp = to_sec(msg.header.stamp)
    n = len(msg.points)
    t, s, v, a, length = (np.empty(n) for _ in range(5))
    for i, p in enumerate(msg.points):
        if len(p.positions) != 2 or len(p.velocities) != 2:
            raise LeadError(f'lead point {i}: positions and velocities need 2 values each')
        t[i] = stamp + to_sec(p.time_from_start)
        s[i], front = p.positions
        length[i] = front - s[i]
        v[i] = p.velocities[0]
        a[i] = p.accelerations[0] if len(p.accelerations) else 0.0
    if not np.all(np.isfinite(length)) or np.ptp(length) > 1e-6:
        raise LeadError('lead length (front - rear) is not one finite value')
    return LeadPrediction(t, s, v, a, float(length[0]), source)


# ------------------------------------------------------------------------- the consumer

NONE, FRESH, LOST = 'none', 'fresh', 'lost'


@dataclass(frozen=True)
class AssumedLead:
    """What a consumer plans or brakes for: `lead` (None: free road) and why."""
    lead: LeadPrediction | None
    status: str   # NONE, FRESH or LOST


NO_LEAD = AssumedLead(None, NONE)  # a free road: what a consumer assumes before any report


class LeadInput:
    """One consumer's view of the vehicle ahead (the planner cycle's, the tracker's).

    Feed it every decoded message (`on_lead`, None for a free-road report) and ask
    `assumed(now)`. Rejected messages change nothing: the last accepted lead ages, and is
    lost after `timeout_s` like a silent source."""

    def __init__(self, timeout_s: float = LEAD_TIMEOUT_S, lost_decel: float = LEAD_LOST_DECEL,
                 clear_after_s: float = LEAD_CLEAR_AFTER_S):
        self.timeout_s = timeout_s
        self.lost_decel = lost_decel
        self.clear_after_s = clear_after_s
        self.reset()

    def reset(self) -> None:
        self._last: LeadPrediction | None = None   # the last accepted lead
        self._received = -math.inf                 # when it was received
        self._clear_since: float | None = None     # free-road reports since (uninterrupted)
        self.accepted = 0
        self.rejected = 0
        self.losses = 0
        self.last_rejection = ''
        self._lost = False
        self._phantom: LeadPrediction | None = None  # the lost lead's braking, made once

    def on_lead(self, lead: LeadPrediction | None, now: float, ego_s: float | None = None) -> str:
        """A decoded message at receive time `now`: '' accepted, else the reason."""
        if lead is None:
            self.accepted += 1
            if self._clear_since is None:
                self._clear_since = now
            return ''
        problem = lead_problem(lead, ego_s, now)
        if problem:
            self.rejected += 1
            self.last_rejection = problem
            return problem
        self.accepted += 1
        self._last, self._received, self._clear_since = lead, now, None
        self._lost, self._phantom = False, None
        return ''

    def assumed(self, now: float) -> AssumedLead:
        last = self._last
        if last is None:
            return NO_LEAD
        cleared = self._clear_since is not None and now - self._clear_since >= self.clear_after_s
        if cleared:
            self._last, self._lost, self._phantom = None, False, None
            return NO_LEAD
        if self._clear_since is None and now - self._received <= self.timeout_s:
            return AssumedLead(last, FRESH)
        if not self._lost:
            # the phantom depends on the last state alone: made once per loss, not at every
            # 50 Hz tick while the lead stays lost
            self._lost, self._phantom = True, last.braking(self.lost_decel)
            self.losses += 1
        return AssumedLead(self._phantom, LOST)

