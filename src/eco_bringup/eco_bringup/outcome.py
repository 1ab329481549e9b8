"""Exit codes of eco-run, one per cause, so scripts and campaigns can tell them apart, and
the run summary (eco-run.json) that eco-campaign and eco-soak read back."""
from __future__ import annotations

import json
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

RUN_SUMMARY = 'eco-run.json'


class Exit(IntEnum):
    PASS = 0
    ERROR = 1              # eco-run itself failed (a bug, or the environment)
    BAD_CARD = 2           # the card or the command line is invalid
    NODE_CRASH = 3         # a process ended during the run
    ECU_FAULT = 4          # ECU FAULT, an unexpected disengage, or command timeouts
    TIMEOUT = 5            # nodes not ready, ECU never ACTIVE, or the time limit expired
    RED_LIGHT = 6          # the vehicle crossed the stop line on red or yellow
    NO_REPORT = 7          # MCAP missing or not finalised, eco-eval failed, report missing
    NETWORK_REFUSED = 8    # would send UDP multicast / DDS off an un-isolated host
    TRACKER_EMERGENCY = 9  # the tracker braked to a stop: stale plan/state, tracking error
    DISK_FULL = 10         # ENOSPC: too little free space before the start, or the disk
                           # filled up during the run (the recorder's file failed)
    COLLISION = 11         # the vehicle reached the rear of the vehicle ahead
    INTERRUPTED = 130      # Ctrl-C / SIGTERM; processes stopped in order, bag finalised


@dataclass
class Outcome:
    code: Exit
    cause: str

    @property
    def passed(self) -> bool:
        return self.code == Exit.PASS


def read_run_summary(run_dir: Path) -> dict:
    """A run's eco-run.json; {} when it is missing or unreadable (a run that died early)."""
    try:
        return json.loads((Path(run_dir) / RUN_SUMMARY).read_text())
    except (OSError, ValueError):
        return {}


# ---- the checks of a running test (eco-monitor applies them on every pass) -------------
# The ECU's own count of command timeouts (SYSTEM_RPT), as the bridge relays it. The
# bridge's report_timeouts (VEHICLE_STATE gaps seen by the bridge) are reported, not judged.
ECU_TIMEOUT_KEYS = ('timeouts',)
TRACKER_STOP_MODES = ('EMERGENCY_STOP', 'FAULT')


def ecu_timeouts(dbw: dict) -> dict[str, int]:
    out = {}
    for key in ECU_TIMEOUT_KEYS:
        try:
            out[key] = int(dbw[key])
        except (KeyError, ValueError):
            continue
    return out


def tracker_note(seen) -> str:
    mode = seen.control.get('mode')
    if not mode:
        return ''
    error = seen.control.get('error')
    return f' (tracker mode {mode}' + (f': {error}' if error else '') + ')'


def dbw_reason(dbw: dict) -> str:
    reason = dbw.get('reason') or dbw.get('message') or 'no reason given'
    text = f'state {dbw.get("state", "?")}, reason {reason}'
    if dbw.get('timeouts', '0') != '0':
        text += f', ECU command timeouts {dbw["timeouts"]}'
    return text


def judge_checks(card, lifecycle, seen, baseline_timeouts: dict, elapsed: float
                ) -> Outcome | None:
    """The first failing check by cause priority, else the end of the test, else None.

    Priority, not arrival order: a red-light crossing is a fact of the odometry; an ECU
    FAULT is latched by the ECU itself (the tracker reacts to it); a tracker emergency
    stop disengages the ECU on purpose, so with the tracker in EMERGENCY_STOP/FAULT an ECU
    that is merely disengaged is the tracker's doing (9), not the ECU's (4).
    """
    if lifecycle.violation is not None:
        return Outcome(Exit.RED_LIGHT, lifecycle.violation.describe(lifecycle.t0))
    gaps = getattr(seen, 'gaps', None)
    if gaps is not None and gaps.collided:
        return Outcome(Exit.COLLISION, f'collision with the vehicle ahead at t0 + '
                       f'{gaps.first_collision_t - (lifecycle.t0 or 0.0):.2f} s (gap '
                       f'{gaps.min_gap_m:.2f} m)')
    if seen.dbw_state == 'FAULT':
        return Outcome(Exit.ECU_FAULT, 'ECU FAULT: ' + dbw_reason(seen.dbw))
    if seen.control.get('mode') in TRACKER_STOP_MODES:
        reason = seen.control.get('error') or seen.control.get('message') or 'no reason given'
        return Outcome(Exit.TRACKER_EMERGENCY, f'tracker {seen.control["mode"]}: {reason}')
    if seen.dbw_state and seen.dbw_state != 'ACTIVE':
        return Outcome(Exit.ECU_FAULT, 'ECU disengaged during the test: '
                       + dbw_reason(seen.dbw) + tracker_note(seen))
    now_timeouts = ecu_timeouts(seen.dbw)
    grown = {k: v - baseline_timeouts.get(k, 0) for k, v in now_timeouts.items()
             if v > baseline_timeouts.get(k, 0)}
    if grown:
        return Outcome(Exit.ECU_FAULT, 'ECU command timeouts during the test: '
                       + ', '.join(f'{k} +{v}' for k, v in grown.items()))
    limits = card.run.limits
    if lifecycle.ended:
        margin = lifecycle.crossing_margin_s
        when = f' {margin:.2f} s after its onset' if margin is not None else ''
        return Outcome(Exit.PASS, f'passed the exit point s = {lifecycle.exit_point:.0f} m '
                       f'after {elapsed:.1f} s; stop line crossed on '
                       f'{lifecycle.crossing_state}{when}')
    if elapsed > limits.time_s:
        if not limits.end_on_exit:
            return Outcome(Exit.PASS, f'time limit {limits.time_s:.0f} s reached '
                           '(end_on_exit is false)')
        where = f's = {lifecycle.last_s:.1f} m' if lifecycle.last_s is not None else \
            'no odometry'
        return Outcome(Exit.TIMEOUT, f'time limit {limits.time_s:.0f} s expired at '
                       f'{where} (exit point {lifecycle.exit_point:.0f} m)')
    return None
