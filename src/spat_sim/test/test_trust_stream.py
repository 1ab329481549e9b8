"""spat_sim's document stream passes the consumers' SPaT trust (eco_common.spat_trust).

spat_sim bumps its revision exactly when eco_common.spat_revision says a change needs one;
the trust rejects a change that needs one and has none. (The hour-long version over every
shipped card is eco_bringup's test_spat_stream_revisions.) This drives the generator and channel as spat_sim_node does, through
an anchoring entry, a red extension and a noisy channel, and checks that the planner's and
tracker's trust never rejects or faults on the real source.
"""
from __future__ import annotations

import pytest
from eco_common.params import resolve_values
from eco_common.spat_codec import decode, encode
from eco_common.spat_trust import SpatTrust
from eco_common.trajectory import OdomSample
from spat_sim.factory import make_spat_core
from spat_sim.node import PARAMS


@pytest.mark.parametrize('overrides', [
    {},
    {'red_extension_s': 4.0, 'trigger_mode': 'distance'},
    {'likely_end_noise_s': 0.5, 'red_extension_s': 3.0, 'latency_s': 0.05,
     'latency_jitter_s': 0.3, 'loss_probability': 0.1, 'seed': 3},
])
def test_the_real_stream_is_never_rejected_as_inconsistent(overrides):
    values = resolve_values(PARAMS, overrides)
    t0 = 1000.0
    core = make_spat_core(values, t0)
    trust = SpatTrust()
    s, v, t = -10.0, 8.0, t0
    accepted = revisions = 0
    seen_revisions = set()
    while t < t0 + 60.0:
        t = round(t + 0.01, 6)
        s += v * 0.01
        core.generator.on_odom(OdomSample(t=t, s=s, v=v, a=0.0))
        if round((t - t0) / core.publish_period_s, 6).is_integer():
            core.channel.send(core.generator.document(t), t)
        for doc in core.channel.due(t):
            doc = decode(encode(doc))
            verdict = trust.on_document(doc, t)
            assert verdict.accepted or not verdict.fault, verdict.reason
            accepted += verdict.accepted
            seen_revisions.add(doc.revision)
    revisions = len(seen_revisions)
    assert accepted > 300 and trust.faults == 0
    if overrides.get('red_extension_s'):
        assert revisions > 1  # the extension was a revision bump, and it was accepted
