"""The independent decoder check of v2x_bridge (src/v2x_bridge/test/test_independent_decoder.py)
on the SPATEMs encode_spatem makes of the lockstep's documents: asn1tools, from the ETSI
ASN.1 source, decodes each field for field as pycrate does and encodes it back to the same
bytes. It lives here because only eco_bringup may run the lockstep (docs/ARCHITECTURE.md,
package DAG); the check and the one normalising function are v2x_bridge.testing's."""
from __future__ import annotations

from pathlib import Path

import pytest
from eco_bringup.card import load_card
from eco_bringup.launch_support import default_card
from eco_bringup.sim.lockstep import LockstepConfig, run_lockstep
from v2x_bridge.spatem import encode_spatem
from v2x_bridge.testing import assert_decoders_agree

pytestmark = pytest.mark.slow

CARDS = Path(default_card()).parent
# station ids across the whole range of StationID (0..2^32-1)
STATIONS = (0, 42, 1001, 2 ** 31, 2 ** 32 - 1)


def lockstep_documents(card: str) -> list:
    config = LockstepConfig.from_card(load_card(CARDS / card))
    return [doc for _now, doc in run_lockstep(config, evaluate=False).spat]


@pytest.mark.parametrize('card', ['default.yaml', 'lead-queue.yaml'])
def test_lockstep_spatems_decode_alike_in_both_decoders(etsi_spatem, card):
    documents = lockstep_documents(card)
    assert len(documents) > 300
    for k, doc in enumerate(documents):
        assert_decoders_agree(etsi_spatem,
                                          encode_spatem(doc, STATIONS[k % len(STATIONS)]))


def test_actuated_sumo_spatems_decode_alike_in_both_decoders(etsi_spatem, sumo):
    # actuated: uncertain ends (min_end < max_end) in most events, revisions that change
    documents = lockstep_documents('sumo-actuated.yaml')
    assert any(e.min_end < e.max_end for d in documents for g in d.groups for e in g.events)
    for doc in documents:
        assert_decoders_agree(etsi_spatem, encode_spatem(doc, 7))
