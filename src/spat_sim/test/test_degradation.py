"""V2X channel model: each knob does what it says, reproducibly from the seed."""
from __future__ import annotations

import math

import numpy as np
import pytest
from eco_common.spat_codec import decode, encode
from spat_sim.degradation import ChannelConfig, ChannelError, V2xChannel
from spat_sim.signal_plan import ANY_RED, ExtensionOutlook, SignalPlan, Timeline, schedule

TIMELINE = Timeline(SignalPlan(), 0.0)
BOUNDED = ExtensionOutlook(ANY_RED, 6.0)
PERIOD = 0.1


def doc_at(t):
    return schedule(TIMELINE, t, 0, BOUNDED)


def run(config, n, period=PERIOD):
    """Offer n documents at the period; return (channel, per-message delivered flags)."""
    ch = V2xChannel(config, 0.0)
    flags = []
    for k in range(n):
        flags.append(ch.send(doc_at(k * period), k * period) is not None)
    return ch, flags


@pytest.mark.parametrize('p', [0.05, 0.2, 0.5])
def test_measured_loss_rate_matches_the_setting(p):
    n = 5000
    ch, flags = run(ChannelConfig(loss_probability=p, seed=7), n)
    rate = 1.0 - sum(flags) / n
    sigma = math.sqrt(p * (1 - p) / n)
    assert abs(rate - p) < 4 * sigma, (rate, p)
    assert ch.stats.lost == n - sum(flags) and ch.stats.offered == n


def test_no_loss_and_total_loss():
    assert all(run(ChannelConfig(loss_probability=0.0), 500)[1])
    assert not any(run(ChannelConfig(loss_probability=1.0), 500)[1])


def test_same_seed_same_run_other_seed_other_run():
    a = run(ChannelConfig(loss_probability=0.3, seed=1), 400)[1]
    b = run(ChannelConfig(loss_probability=0.3, seed=1), 400)[1]
    c = run(ChannelConfig(loss_probability=0.3, seed=2), 400)[1]
    assert a == b and a != c


def test_loss_pattern_does_not_depend_on_the_other_knobs():
    plain = run(ChannelConfig(loss_probability=0.3, seed=3), 300)[1]
    noisy = run(ChannelConfig(loss_probability=0.3, seed=3, latency_s=0.2,
                              latency_jitter_s=0.05, likely_end_noise_s=1.0), 300)[1]
    assert plain == noisy


def test_latency_delays_delivery_and_stamp_keeps_generation_time():
    ch = V2xChannel(ChannelConfig(latency_s=0.25), 0.0)
    due = ch.send(doc_at(1.0), 1.0)
    assert due == pytest.approx(1.25)
    assert ch.due(1.2499) == []
    out = ch.due(1.25)
    assert len(out) == 1 and out[0].stamp == 1.0
    assert ch.next_delivery() is None


def test_jitter_stays_within_its_bound_and_varies():
    ch = V2xChannel(ChannelConfig(latency_s=0.1, latency_jitter_s=0.05, seed=5), 0.0)
    delays = np.array([ch.send(doc_at(k * 0.1), k * 0.1) - k * 0.1 for k in range(2000)])
    assert delays.min() >= 0.1 - 1e-12 and delays.max() <= 0.15 + 1e-12
    assert delays.std() == pytest.approx(0.05 / math.sqrt(12), rel=0.1)  # uniform [0, 0.05]
    # Delivered in delivery order, every one of them.
    out = ch.due(1e9)
    assert len(out) == 2000


def test_noise_moves_likely_end_inside_its_bounds_only_for_future_uncertain_events():
    sigma = 1.5
    ch = V2xChannel(ChannelConfig(likely_end_noise_s=sigma, seed=11), 0.0)
    shifts = []
    for k in range(1000):
        now = 10.0 + (k % 20) * 0.1
        clean = doc_at(now)
        ch.send(clean, now)
        noisy = ch.due(now)[0]
        assert decode(encode(noisy)) == noisy
        for c, n in zip(clean.group().events, noisy.group().events, strict=True):
            assert (c.state, c.start, c.min_end, c.max_end) == (n.state, n.start, n.min_end,
                                                                n.max_end)
            assert c.min_end <= n.likely_end <= c.max_end
            if c.min_end == c.max_end:
                assert n.likely_end == c.likely_end  # certain: nothing to perturb
            elif c.state == 'red' and c.start <= now:
                shifts.append(n.likely_end - c.likely_end)
    shifts = np.array(shifts)
    # likely_end sits at min_end, so the clipped noise is the positive half of N(0, sigma).
    assert (shifts == 0.0).mean() == pytest.approx(0.5, abs=0.06)
    positive = shifts[shifts > 0]
    assert positive.mean() == pytest.approx(sigma * math.sqrt(2 / math.pi), rel=0.15)


def test_stale_after_stops_publishing():
    ch = V2xChannel(ChannelConfig(stale_after_s=2.0), 100.0)
    sent = [ch.send(doc_at(100.0 + k * 0.1), 100.0 + k * 0.1) is not None for k in range(40)]
    assert sum(sent) == 20 and all(sent[:20]) and not any(sent[20:])
    assert ch.stats.suppressed_stale == 20


def test_runtime_stale_toggle_and_reconfigure():
    ch = V2xChannel(ChannelConfig(seed=4), 0.0)
    assert ch.send(doc_at(0.0), 0.0) is not None
    ch.stale = True
    assert ch.send(doc_at(0.1), 0.1) is None
    ch.stale = False
    ch.reconfigure(ChannelConfig(loss_probability=1.0, seed=99))
    assert ch.config.seed == 4  # the seed belongs to the run
    assert ch.send(doc_at(0.2), 0.2) is None


@pytest.mark.parametrize('kwargs, field', [
    ({'loss_probability': 1.5}, 'loss_probability'), ({'loss_probability': math.nan},
                                                      'loss_probability'),
    ({'latency_s': -0.1}, 'latency_s'), ({'likely_end_noise_s': math.inf}, 'likely_end_noise_s'),
    ({'seed': -1}, 'seed'), ({'stale_after_s': -1.0}, 'stale_after_s'),
])
def test_invalid_channel_settings(kwargs, field):
    with pytest.raises(ChannelError) as info:
        ChannelConfig(**kwargs)
    assert info.value.field == field
