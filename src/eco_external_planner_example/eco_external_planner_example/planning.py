"""The example's planner, ROS-free: a cruise to the target speed that, where it would reach
the stop line while the announced light forbids crossing, becomes a constant-deceleration
stop just before the line.

It knows the bench only by its documented wire formats (docs/PLANNERS.md): the eco_spat/1
SPaT document and the plan samples (t, s, v, a). Deliberately plain, so that what a planner
in another language must do is plain to read.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

GO_STATES = ('green', 'flashing_yellow')  # every other state, or none announced: stop


@dataclass(frozen=True)
class Settings:
    v_target: float = 10.0     # m/s
    accel: float = 1.0         # m/s², to reach v_target
    max_decel: float = 2.0     # m/s²: a stop that needs more is not planned (the bench decides)
    stop_line: float = 160.0   # m
    stop_short: float = 0.3    # m before the line where the stop ends
    horizon: float = 15.0      # s
    dt: float = 0.1            # s, the bench's plan step


@dataclass(frozen=True)
class Phase:
    state: str
    start: float
    end: float   # the likely end


def phases(spat_json: str, group: int | None = None) -> list[Phase]:
    """The events of one signal group of an eco_spat/1 document (the first group by
    default), as (state, start, likely end)."""
    doc = json.loads(spat_json)
    if doc.get('schema') != 'eco_spat/1':
        raise ValueError(f'not an eco_spat/1 document: schema {doc.get("schema")!r}')
    groups = doc['groups']
    chosen = next((g for g in groups if group is None or g['id'] == group), None)
    if chosen is None:
        raise ValueError(f'no signal group {group} in the document')
    return [Phase(e['state'], float(e['start']), float(e['likely_end']))
            for e in chosen['events']]


def state_at(events: list[Phase], t: float) -> str:
    return next((e.state for e in events if e.start <= t < e.end), 'unknown')


def plan(now: float, s: float, v: float, events: list[Phase] | None,
         cfg: Settings = Settings()) -> tuple[list[float], list[float], list[float],
                                               list[float]]:
    """Samples t, s, v, a from `now` every cfg.dt over cfg.horizon."""
    n = int(round(cfg.horizon / cfg.dt)) + 1
    cruise = _cruise(now, s, v, n, cfg)
    crossing = next((t for t, x in zip(cruise[0], cruise[1], strict=True) if x > cfg.stop_line), None)
    allowed = crossing is not None and events is not None and \
        state_at(events, crossing) in GO_STATES
    if s >= cfg.stop_line or crossing is None or allowed:
        return cruise
    room = cfg.stop_line - cfg.stop_short - s
    if room <= 0.0:
        return _stand(now, s, n, cfg)
    decel = v * v / (2.0 * room)
    if decel > cfg.max_decel:
        return cruise  # cannot stop before the line within max_decel: the bench decides
    return _stop(now, s, v, decel, n, cfg)


def _cruise(now, s, v, n, cfg):
    ts, ss, vs, as_ = [], [], [], []
    for k in range(n):
        a = cfg.accel if v < cfg.v_target - 1e-9 else -cfg.accel if v > cfg.v_target + 1e-9 \
            else 0.0
        ts.append(now + k * cfg.dt)
        ss.append(s)
        vs.append(v)
        as_.append(a)
        v_next = v + a * cfg.dt
        v_next = min(v_next, cfg.v_target) if a > 0 else max(v_next, cfg.v_target) if a < 0 \
            else v
        s += (v + v_next) / 2 * cfg.dt
        v = v_next
    return ts, ss, vs, as_


def _stop(now, s, v, decel, n, cfg):
    ts, ss, vs, as_ = [], [], [], []
    t_stop = v / decel if decel > 0 else 0.0
    for k in range(n):
        tau = min(k * cfg.dt, t_stop)
        ts.append(now + k * cfg.dt)
        ss.append(s + v * tau - decel * tau * tau / 2)
        vs.append(max(v - decel * tau, 0.0))
        as_.append(-decel if k * cfg.dt < t_stop else 0.0)
    return ts, ss, vs, as_


def _stand(now, s, n, cfg):
    return ([now + k * cfg.dt for k in range(n)], [s] * n, [0.0] * n, [0.0] * n)
