"""PNG figures of one evaluated run (matplotlib, Agg backend: no display needed).

- plan_vs_actual.png: s(t) and v(t), executed vs every plan's first-δ segment and J^B;
- time_space.png: s(t) with the signal phases at the stop line (from the SPaT in force
  at each time; with an actuated source, SUMO, the signal as it ran, the forecast above) and the full horizon of each plan made from t0 on (earlier plans were made
  under provisional SPaT and would be read against phases that were not yet in force);
- tracking_error.png: e_s and e_v against the plan in force.
Times are relative to t0.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from eco_eval.evaluate import RunReport  # noqa: E402

PHASE_COLOURS = {'red': '#d62728', 'yellow': '#ffbf00', 'green': '#2ca02c', 'dark': '#444444',
                 'flashing_red': '#ff9896', 'flashing_yellow': '#ffe680'}


def _segments(r: RunReport):
    by_stamp = {p.stamp: p for p in r.plans}
    for seg in r.stitched.segments:
        plan = by_stamp.get(seg.stamp)
        if plan is not None:
            yield plan.window(seg.t_from, seg.t_to)


def _joined(parts, *names):
    """Concatenate per-plan arrays with NaN breaks: one line artist instead of hundreds."""
    out = []
    for name in names:
        chunks = []
        for part in parts:
            chunks.append(getattr(part, name))
            chunks.append([np.nan])
        out.append(np.concatenate(chunks) if chunks else np.empty(0))
    return out


def plot_plan_vs_actual(r: RunReport, path: Path):
    t0 = r.executed.t_start
    fig, (ax_s, ax_v) = plt.subplots(2, 1, sharex=True, figsize=(9, 6.5))
    ex = r.executed_traj
    seg_t, seg_s, seg_v = _joined(list(_segments(r)), 't', 's', 'v')
    ax_s.plot(seg_t - t0, seg_s, color='tab:orange', lw=1.2, label='plans J*_t (first δ)')
    ax_v.plot(seg_t - t0, seg_v, color='tab:orange', lw=1.2, label='plans J*_t (first δ)')
    if r.benchmark_traj is not None:
        b = r.benchmark_traj
        tb = b.t - r.benchmark.t_start
        ax_s.plot(tb, b.s, '--', color='grey', lw=1, label='benchmark J^B')
        ax_v.plot(tb, b.v, '--', color='grey', lw=1, label='benchmark J^B')
    ax_s.plot(ex.t - t0, ex.s, color='tab:blue', lw=1.6, label='executed J')
    ax_v.plot(ex.t - t0, ex.v, color='tab:blue', lw=1.6, label='executed J')
    for ax in (ax_s, ax_v):
        ax.axvline(0, color='k', lw=0.5)
        ax.grid(alpha=0.3)
    ax_s.axhline(r.config.s_end, color='k', lw=0.5, ls=':')
    ax_s.set_ylabel('s (m)')
    ax_v.set_ylabel('v (m/s)')
    ax_v.set_xlabel('t − t0 (s)')
    ax_s.legend(loc='upper left', fontsize=8)
    ax_s.set_title(f'{Path(r.run).name}: planned vs actual')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _phase_bars(r: RunReport, t_from: float, t_to: float):
    """(start, end, state) intervals at the stop line from the SPaT in force at each time."""
    if not r.spat:
        return []
    bars = []
    grid = np.arange(t_from, t_to, 0.1)
    idx = 0
    current = None
    for when in grid:
        while idx + 1 < len(r.spat) and r.spat[idx + 1][0] <= when:
            idx += 1
        doc = r.spat[idx][1]
        state = doc.group().state_at(when) or 'dark'
        if current and current[2] == state:
            current[1] = when + 0.1
        else:
            if current:
                bars.append(tuple(current))
            current = [when, when + 0.1, state]
    if current:
        bars.append(tuple(current))
    return bars


def _truth_bars(r: RunReport, t_from: float, t_to: float):
    """(start, end, state) of the signal as it ran (an actuated source's record)."""
    phases = list(r.signal_truth)
    bars = []
    for k, (state, start) in enumerate(phases):
        end = phases[k + 1][1] if k + 1 < len(phases) else t_to
        if end > t_from and start < t_to:
            bars.append((max(start, t_from), min(end, t_to), state))
    return bars


def plot_time_space(r: RunReport, path: Path):
    t0 = r.executed.t_start
    ex = r.executed_traj
    fig, ax = plt.subplots(figsize=(9, 5.5))
    plan_t, plan_s = _joined([p for p in r.plans if p.stamp >= t0], 't', 's')
    ax.plot(plan_t - t0, plan_s, color='tab:orange', lw=0.5, alpha=0.35,
            label='plan horizons (plans made from t0 on)')
    ax.plot(ex.t - t0, ex.s, color='tab:blue', lw=1.8, label='executed J')
    if r.lead_track is not None and len(r.lead_track):
        # the vehicle ahead as reported: its rear, broken where it was not reported or
        # another vehicle took its place (a cut-in)
        lt = np.array([x.t for x in r.lead_track.samples]) - t0
        ls = np.array([x.s for x in r.lead_track.samples])
        breaks = np.flatnonzero((np.diff(lt) > r.lead_track.hold_s)
                                | (np.abs(np.diff(ls)) > 2.0)) + 1
        for k, (seg_t, seg_s) in enumerate(zip(np.split(lt, breaks), np.split(ls, breaks),
                                               strict=True)):
            ax.plot(seg_t, seg_s, color='tab:red', lw=1.2, ls='--',
                    label="the vehicle ahead (its rear)" if k == 0 else None)
        g = r.gaps
        if g is not None and g.min_gap_t is not None:
            ax.annotate(f'min gap {g.min_gap_m:.1f} m', (g.min_gap_t - t0,
                        float(np.interp(g.min_gap_t, ex.t, ex.s))), fontsize=7,
                        xytext=(5, -12), textcoords='offset points')
    stop_line = r.spat[-1][1].stop_line if r.spat else None
    title = 'time-space diagram (signal at the stop line, from the SPaT in force)'
    if stop_line is not None:
        t_to = max(float(ex.t[-1]), r.executed.t_end) + 5.0
        # with an actuated source the bar at the line is the signal as it ran, and the
        # forecast the vehicle had (the SPaT in force) runs thin just above it
        truth = _truth_bars(r, float(ex.t[0]), t_to)
        forecast_at = stop_line + 7.0 if truth else stop_line
        for start, end, state in truth:
            ax.plot([start - t0, end - t0], [stop_line, stop_line],
                    color=PHASE_COLOURS.get(state, 'k'), lw=6, solid_capstyle='butt')
        for start, end, state in _phase_bars(r, float(ex.t[0]), t_to):
            ax.plot([start - t0, end - t0], [forecast_at, forecast_at],
                    color=PHASE_COLOURS.get(state, 'k'), lw=2 if truth else 6,
                    solid_capstyle='butt')
        ax.text(0.01, stop_line, ' stop line', va='bottom', fontsize=8,
                transform=ax.get_yaxis_transform())
        if truth:
            ax.text(0.01, forecast_at, ' SPaT in force (forecast)', va='bottom', fontsize=7,
                    transform=ax.get_yaxis_transform())
            hits = [t - t0 for t in r.detector_actuations
                    if float(ex.t[0]) <= t <= t_to]
            if hits:  # what extended the ego's red: cross traffic at the major detectors
                ax.plot(hits, [stop_line + 14.0] * len(hits), '|', color='0.3', ms=7,
                        label=f'cross traffic at the major road\'s detectors ({len(hits)})')
            title = ('time-space diagram (at the line: the signal as SUMO showed it; above: '
                     'the SPaT in force)')
    ax.set_ylim(min(float(ex.s.min()), r.config.s_start) - 5, r.config.s_end + 15)
    ax.set_xlabel('t − t0 (s)')
    ax.set_ylabel('s (m)')
    ax.grid(alpha=0.3)
    ax.legend(loc='upper left', fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_tracking_error(r: RunReport, path: Path):
    t0 = r.executed.t_start
    tr = r.tracking
    fig, (ax_s, ax_v) = plt.subplots(2, 1, sharex=True, figsize=(9, 5))
    ax_s.plot(tr.t - t0, tr.e_s, color='tab:red', lw=1)
    ax_v.plot(tr.t - t0, tr.e_v, color='tab:purple', lw=1)
    ax_s.set_ylabel('e_s = s − s* (m)')
    ax_v.set_ylabel('e_v = v − v* (m/s)')
    ax_v.set_xlabel('t − t0 (s)')
    for ax in (ax_s, ax_v):
        ax.axhline(0, color='k', lw=0.5)
        ax.grid(alpha=0.3)
    ax_s.set_title(f'tracking error (RMSE {tr.rmse_s:.3f} m, {tr.rmse_v:.3f} m/s)')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_plots(r: RunReport, out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / 'plan_vs_actual.png', out_dir / 'time_space.png',
             out_dir / 'tracking_error.png']
    plot_plan_vs_actual(r, paths[0])
    plot_time_space(r, paths[1])
    plot_tracking_error(r, paths[2])
    return paths
