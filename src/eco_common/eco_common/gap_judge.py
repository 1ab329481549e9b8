"""The collision and gap judge, beside the red-light judge: ROS-free, at control rate.

Fed the ego's odometry (front bumper s, v) and every lead report (point 0 of
/perception/lead, eco_common.lead), it judges the run against the vehicle ahead:
- any overlap (gap <= 0 to the lead's rear) is a collision: the run FAILs;
- the minimum gap (m) and the minimum time gap (gap / v, at v >= TIME_GAP_MIN_SPEED) go into
  the report;
- the time gap may be below the floor (FLOOR_TIME_GAP_S, the tracker's gap layer holds it)
  only after a cut-in: a vehicle that appears (or replaces the lead) inside the gap the
  planners keep (FOLLOW_MIN_GAP_M + FOLLOW_TIME_GAP_S·v): the ego then drops back, and while
  it closes on the slower newcomer its time gap can dip below the floor. Inside RESTORE_S
  of the cut-in that is allowed (the last such step is its restore time); a cut-in whose
  time gap is still below the floor when RESTORE_S has passed is unrestored, and every step
  below the floor outside a window is a violation (`unrestored_cut_ins`,
  `floor_violations`).

The lockstep and eco-run's monitor feed the same object with the same reports, so both
judge a run identically. A lead is the report's measured state held at its speed until the
next report (LEAD_TIMEOUT_S at most: then there is no lead to judge against).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from eco_common.lead import (
    FLOOR_MIN_GAP_M,
    FLOOR_TIME_GAP_S,
    FOLLOW_MIN_GAP_M,
    FOLLOW_TIME_GAP_S,
    LEAD_TIMEOUT_S,
    TIME_GAP_MIN_SPEED,
    LeadPrediction,
)

RESTORE_S = 5.0          # a cut-in's gap is back above the floor within this (s)
CUT_IN_JUMP_M = 2.0      # a report this far from the last one's prediction is a new vehicle


@dataclass
class GapVerdict:
    collisions: int = 0
    first_collision_t: float | None = None
    min_gap_m: float = math.inf
    min_gap_t: float | None = None
    min_time_gap_s: float = math.inf
    min_time_gap_t: float | None = None
    cut_ins: int = 0
    floor_violations: int = 0      # steps below the floor outside a cut-in's restore window
    unrestored_cut_ins: int = 0
    longest_restore_s: float = 0.0
    lead_reports: int = 0
    samples: int = 0

    @property
    def collided(self) -> bool:
        return self.collisions > 0

    def as_dict(self) -> dict:
        def finite(x):
            return None if x is None or not math.isfinite(x) else round(float(x), 4)
        return {'collisions': self.collisions, 'first_collision_t': finite(self.first_collision_t),
                'min_gap_m': finite(self.min_gap_m), 'min_gap_t': finite(self.min_gap_t),
                'min_time_gap_s': finite(self.min_time_gap_s),
                'min_time_gap_t': finite(self.min_time_gap_t), 'cut_ins': self.cut_ins,
                'floor_violations': self.floor_violations,
                'unrestored_cut_ins': self.unrestored_cut_ins,
                'longest_restore_s': round(self.longest_restore_s, 3),
                'lead_reports': self.lead_reports, 'floor_time_gap_s': FLOOR_TIME_GAP_S,
                'floor_min_gap_m': FLOOR_MIN_GAP_M, 'restore_s': RESTORE_S}


@dataclass
class GapJudge:
    floor_time_gap_s: float = FLOOR_TIME_GAP_S
    restore_s: float = RESTORE_S
    verdict: GapVerdict = field(default_factory=GapVerdict)

    def __post_init__(self):
        self._lead: LeadPrediction | None = None
        self._received = -math.inf
        self._cut_in_at: float | None = None   # the open cut-in window's start
        self._last_below: float | None = None  # its last step below the floor

    def on_lead(self, lead: LeadPrediction | None, now: float, ego_s: float | None = None,
                ego_v: float = 0.0) -> None:
        """A lead report at receive time `now` (None: free road)."""
        self.verdict.lead_reports += 1
        if lead is None:
            self._lead = None
            return
        last = self._lead if now - self._received <= LEAD_TIMEOUT_S else None
        new_vehicle = last is None or abs(last.at(lead.stamp)[0] - float(lead.s[0])) > \
            CUT_IN_JUMP_M
        self._lead, self._received = lead, now
        if new_vehicle and ego_s is not None and float(lead.s[0]) - ego_s < \
                FOLLOW_MIN_GAP_M + FOLLOW_TIME_GAP_S * max(ego_v, 0.0):
            # inside the gap the ego keeps: a cut-in (its restore window starts now)
            self._close_window(now)
            self.verdict.cut_ins += 1
            self._cut_in_at = now

    def _below_floor(self, gap: float, v: float) -> bool:
        if v >= TIME_GAP_MIN_SPEED:
            return gap < self.floor_time_gap_s * v
        return gap < FLOOR_MIN_GAP_M

    def on_state(self, t: float, s: float, v: float) -> None:
        """The ego's odometry (front bumper)."""
        lead = self._lead
        if lead is None or t - self._received > LEAD_TIMEOUT_S:
            self._close_window(t)
            return
        verdict = self.verdict
        verdict.samples += 1
        gap = lead.at(t)[0] - s
        if gap < verdict.min_gap_m:
            verdict.min_gap_m, verdict.min_gap_t = gap, t
        if gap <= 0.0:
            verdict.collisions += 1
            if verdict.first_collision_t is None:
                verdict.first_collision_t = t
        if v >= TIME_GAP_MIN_SPEED and gap / v < verdict.min_time_gap_s:
            verdict.min_time_gap_s, verdict.min_time_gap_t = gap / v, t
        below = self._below_floor(gap, v)
        if self._cut_in_at is not None and t - self._cut_in_at <= self.restore_s:
            if below:   # allowed inside the window; the last such step is its restore time
                self._last_below = t
            return
        if self._cut_in_at is not None:   # the window is over: restored in time, or not
            if below:
                verdict.unrestored_cut_ins += 1
            self._close_window(t)
        if below:
            verdict.floor_violations += 1

    def finish(self, t: float) -> GapVerdict:
        """The run ended at `t`: an open cut-in window is closed (its restore time so far)."""
        self._close_window(t)
        return self.verdict

    def _close_window(self, t: float) -> None:
        """End the open cut-in window (if any): its restore time is when its time gap was
        last below the floor."""
        if self._cut_in_at is None:
            return
        if self._last_below is not None:
            self.verdict.longest_restore_s = max(self.verdict.longest_restore_s,
                                                 self._last_below - self._cut_in_at)
        self._cut_in_at = self._last_below = None
