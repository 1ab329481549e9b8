"""Every SPaT document spat_sim produces in the shipped cards, through ETSI SPATEM and back
(issue 24's round trip): encoded as the RSU emulator encodes it, decoded by the bridge's
receiver core, it is the same eco_spat/1 document within TimeMark's resolution (0.1 s: at
most 0.05 s off, the stamp within its millisecond), with the same intersection, revision,
stop line, signal groups and states, and not one datagram refused. The documents are those
of each card's lockstep run, as spat_sim's cores make them (SUMO's included); a card that
already runs the V2X chain is taken on the direct path, so its documents are spat_sim's."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from eco_bringup.launch_support import default_card
from eco_bringup.sim.lockstep import LockstepConfig, run_lockstep
from v2x_bridge.receiver import ReceiverConfig, V2xReceiver
from v2x_bridge.spatem import encode_spatem, max_time_error
from v2x_bridge.utc_time import TIME_MARK_RESOLUTION_S

pytestmark = pytest.mark.slow
CARDS = sorted(Path(default_card()).parent.glob('*.yaml'))
SUMO_CARDS = {'sumo-actuated', 'sumo-queue'}


@pytest.mark.parametrize('card', CARDS, ids=[c.stem for c in CARDS])
def test_every_document_of_the_card_survives_spatem(card, request):
    if card.stem in SUMO_CARDS:
        request.getfixturevalue('sumo')
    config = LockstepConfig.from_card(_read(card), ['scenario.v2x.transport=ros',
                                                    'run.limits.time_s=60'])
    docs = [doc for _t, doc in run_lockstep(config, evaluate=False).spat]
    assert len(docs) > 100
    first = docs[0]
    receiver = V2xReceiver(ReceiverConfig(first.intersection_id, first.stop_line,
                                          clock_mode='none'))
    worst, stamp_worst = 0.0, 0.0
    for doc in docs:
        got = receiver.on_datagram(encode_spatem(doc, 1001), '127.0.0.1:4400', doc.stamp)
        assert got.document is not None, got.text
        back = replace(got.document, source='')
        worst = max(worst, max_time_error(back, doc))
        stamp_worst = max(stamp_worst, abs(back.stamp - doc.stamp))
    assert worst <= TIME_MARK_RESOLUTION_S / 2 + 1e-6, worst
    assert stamp_worst < 1e-3, stamp_worst
    assert receiver.stats.rejected == {}


def _read(path: Path) -> dict:
    import yaml
    return yaml.safe_load(path.read_text())
