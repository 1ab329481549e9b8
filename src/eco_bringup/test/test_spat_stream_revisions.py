"""spat_sim's own stream against the revision rule, over an hour of every shipped card.

Issue 21: in 2 of 5 full-graph runs the trust rejected one genuine spat_sim document as
`spat_schedule_without_revision` (a green appended after a trailing red whose end was
uncertain, same revision). This drives spat_sim's cores (SpatGenerator + V2xChannel, as
spat_sim_node runs them, built from the card's spat_sim parameters) and the consumers'
SpatTrust in-process, in simulated time, for every card in config/cards and every run of
every campaign in config/campaigns, each also with the V2X channel degraded, with a time
trigger and with a repeating extension. Each hour is made of approaches that differ in how
long the vehicle stands before the zone and how fast it then drives (a slow one reaches
the trigger point after the first red is over, which is what the full graph met).
Two properties hold for every document:
- the trust never faults on the real source (0 false rejections);
- the producer bumps its revision exactly when eco_common.spat_revision says so.
"""
from __future__ import annotations

import random
from collections import Counter
from pathlib import Path

import pytest
from eco_bringup.campaign import load_definition, plan_runs
from eco_bringup.card import apply_overrides, parse_card, read_yaml
from eco_bringup.node_params import SPAT, node_params
from eco_common.spat_codec import decode, encode
from eco_common.spat_revision import revision_change
from eco_common.spat_trust import SpatTrust
from eco_common.trajectory import OdomSample
from spat_sim.factory import make_spat_core

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SIMULATED_S = 3600.0
ODOM_DT = 0.02         # 50 Hz odometry, as the ECU sim reports it
APPROACH_S = 250.0     # after the vehicle starts: past the stop line and two cycles on

VARIANTS = {
    'as shipped': {},
    'v2x degraded': {'scenario.v2x.loss': 0.2, 'scenario.v2x.latency_s': 0.1,
                     'scenario.v2x.latency_jitter_s': 0.3, 'scenario.v2x.noise_s': 0.5},
    'time trigger': {'scenario.red_extension.trigger': 'time',
                     'scenario.red_extension.seconds': 2.0},
    'repeating extension': {'scenario.red_extension.seconds': 2.0,
                            'scenario.spat_params': {'extension_repeat': True}},
}


def shipped_cards() -> dict[str, dict]:
    """Every shipped card document: config/cards/*.yaml and each campaign run's card."""
    cards = {p.stem: read_yaml(p) for p in sorted((CONFIG / 'cards').glob('*.yaml'))}
    for path in sorted((CONFIG / 'campaigns').glob('*.yaml')):
        for run in plan_runs(load_definition(path)):
            cards[f'{path.stem}/{run.id}'] = run.card
    return cards


def spat_streams() -> list[tuple[str, dict, set[str]]]:
    """(name, spat_sim parameters, the cards it stands for), one per distinct stream of
    every card and variant (campaign runs that differ only in the planner share one)."""
    streams: dict[tuple, tuple[str, dict, set[str]]] = {}
    for card_name, data in shipped_cards().items():
        sumo = (data.get('scenario') or {}).get('signal', {}).get('source') == 'sumo'
        for variant, overrides in VARIANTS.items():
            # SUMO's controller is the extension (the card may set none); its stream is
            # held over an hour at each demand level by spat_sim's test_sumo.py too
            if sumo and 'scenario.red_extension.seconds' in overrides:
                continue
            # a variant is an external change: the card is then a resilience run
            doc = apply_overrides(data, {**overrides, 'run.kind': 'resilience'}
                                  if overrides else {})
            values = node_params(parse_card(doc, card_name))[SPAT]
            key = tuple(sorted((k, repr(v)) for k, v in values.items()))
            streams.setdefault(key, (f'{card_name} ({variant})', values, set()))[2].add(
                card_name)
    return list(streams.values())


STREAMS = spat_streams()


def approach(values: dict, t_start: float, rng: random.Random, tally: Counter) -> float:
    """One approach: stand for a while, drive through at a steady speed. Returns its length."""
    core = make_spat_core(values, t_start)
    trust = SpatTrust()
    stand_s, speed = rng.uniform(0.0, 30.0), rng.uniform(1.0, 12.0)
    s, previous = -10.0, None
    next_document, k = t_start, 0
    length = stand_s + APPROACH_S
    while k * ODOM_DT < length:
        k += 1
        t = round(t_start + k * ODOM_DT, 6)
        moving = t > t_start + stand_s
        s += speed * ODOM_DT if moving else 0.0
        core.generator.on_odom(OdomSample(t, s, speed if moving else 0.0))
        while next_document <= t:
            doc = core.generator.document(next_document)
            if previous is not None:
                needed = bool(revision_change(previous, doc))
                bumped = doc.revision != previous.revision
                tally['producer disagrees with the rule'] += needed != bumped
            previous = doc
            core.channel.send(doc, next_document)
            next_document = round(next_document + core.publish_period_s, 9)
        for delivered in core.channel.due(t):
            verdict = trust.on_document(decode(encode(delivered)), t)
            tally['documents'] += 1
            if verdict.fault:
                tally['false rejections'] += 1
                tally.setdefault(verdict.reason, 0)
    return length


@pytest.mark.slow
@pytest.mark.parametrize('values', [v for _n, v, _c in STREAMS],
                         ids=[n for n, _v, _c in STREAMS])
def test_an_hour_of_the_stream_is_never_rejected_and_revisions_follow_the_rule(values,
                                                                                request):
    if values['source'] == 'sumo':
        request.getfixturevalue('sumo')  # the optional group: required under make test
    rng = random.Random(21)
    tally: Counter = Counter()
    simulated, t_start = 0.0, 1000.0
    while simulated < SIMULATED_S:
        length = approach(values, t_start, rng, tally)
        simulated += length
        t_start = round(t_start + length + 10.0, 6)
    assert tally['documents'] > 0.5 * SIMULATED_S / values['publish_period_s']
    examples = [k for k in tally if k.startswith('spat_')]
    assert tally['false rejections'] == 0, examples[:3]
    assert tally['producer disagrees with the rule'] == 0


def test_every_shipped_card_and_campaign_run_is_covered():
    cards = shipped_cards()
    assert {'default', 'soak'} <= set(cards)
    assert any(n.startswith('paper-resilience/') for n in cards)
    assert any(n.startswith('paper-robustness/') for n in cards)
    assert set().union(*(c for _n, _v, c in STREAMS)) == set(cards)
