"""t0 from odometry: provisional and fixed anchor, the crossing to the millisecond.

The crossing interpolation itself is tested in eco_common/test/test_crossing.py.
"""
from __future__ import annotations

import pytest
from eco_common.trajectory import OdomSample
from spat_sim.anchor import EntryAnchor

MS = 0.001


def drive(t_start, s_start, v, a=0.0, dt=0.02, until_s=5.0):
    """Odometry of a constant-acceleration drive, sampled every dt."""
    out, k = [], 0
    while True:
        tau = k * dt
        s = s_start + v * tau + 0.5 * a * tau * tau
        out.append(OdomSample(t_start + tau, s, v + a * tau))
        if s >= until_s:
            return out
        k += 1


def test_provisional_anchor_is_the_predicted_crossing():
    anchor = EntryAnchor()
    anchor.start(100.0)
    assert anchor.anchor == 100.0 and not anchor.fixed
    assert anchor.on_odom(OdomSample(100.0, -10.0, 5.0))
    assert anchor.anchor == pytest.approx(102.0)
    # A steady drive predicts the same crossing: the anchor (and the plan) stays put.
    assert not any(anchor.on_odom(s) for s in drive(100.02, -9.9, 5.0, until_s=-0.5))
    assert anchor.anchor == pytest.approx(102.0)


def test_stopped_vehicle_predicts_now():
    anchor = EntryAnchor()
    anchor.start(0.0)
    anchor.on_odom(OdomSample(7.0, -3.0, 0.0))
    assert anchor.anchor == 7.0


@pytest.mark.parametrize('t_entry, v, a', [(20.0, 5.0, 0.0), (20.003, 5.0, 1.0),
                                           (1_765_700_000.1234, 5.0, -0.5)])
def test_fixed_anchor_is_the_crossing_to_the_millisecond(t_entry, v, a):
    # Start the drive so that it crosses s = 0 exactly at t_entry, between two samples.
    lead = 2.0
    s0 = -(v * lead + 0.5 * a * lead * lead)
    v0 = v
    samples = drive(t_entry - lead - 0.007, s0 - v0 * 0.007, v0, a)
    anchor = EntryAnchor(provisional_tolerance_s=0.0, tolerance_s=0.0)
    anchor.start(samples[0].t)
    for s in samples:
        anchor.on_odom(s)
    assert anchor.fixed
    assert anchor.anchor == pytest.approx(anchor.crossing)
    # The true crossing of this drive: solve s0' + v tau + a tau^2 / 2 = 0 numerically.
    t_lo, t_hi = samples[0].t, samples[-1].t
    start = samples[0]
    for _ in range(100):
        mid = 0.5 * (t_lo + t_hi)
        tau = mid - start.t
        if start.s + start.v * tau + 0.5 * a * tau * tau < 0.0:
            t_lo = mid
        else:
            t_hi = mid
    assert abs(anchor.anchor - t_lo) < MS


def test_measured_crossing_within_1ms_keeps_the_provisional_anchor():
    anchor = EntryAnchor()
    anchor.start(0.0)
    anchor.on_odom(OdomSample(0.0, -1.0, 1.0))          # provisional 1.0
    moved = anchor.on_odom(OdomSample(1.0004, 0.0004, 1.0))  # crossing at 1.0000
    assert anchor.fixed and not moved and anchor.anchor == 1.0
    assert anchor.crossing == pytest.approx(1.0, abs=1e-6)


def test_measured_crossing_beyond_1ms_moves_the_anchor_once():
    anchor = EntryAnchor()
    anchor.start(0.0)
    anchor.on_odom(OdomSample(0.0, -1.0, 1.0))          # provisional 1.0
    assert not anchor.on_odom(OdomSample(0.6, -0.41, 1.0))  # predicts 1.01: within 50 ms
    anchor.on_odom(OdomSample(1.0, -0.01, 1.0))
    assert anchor.on_odom(OdomSample(1.02, 0.01, 1.0))  # crossing at 1.01
    assert anchor.anchor == pytest.approx(1.01)
    assert not anchor.on_odom(OdomSample(2.0, 1.0, 1.0))  # fixed: later samples change nothing
    assert anchor.anchor == pytest.approx(1.01)


def test_started_inside_the_zone_back_extrapolates():
    anchor = EntryAnchor()
    anchor.start(50.0)
    assert anchor.on_odom(OdomSample(50.0, 10.0, 5.0))
    assert anchor.fixed and anchor.anchor == pytest.approx(48.0)


def test_invalid_samples_are_ignored():
    anchor = EntryAnchor()
    anchor.start(0.0)
    assert not anchor.on_odom(OdomSample(1.0, float('nan'), 5.0))
    assert anchor.anchor == 0.0
