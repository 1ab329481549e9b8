"""An independent decoder agrees with pycrate's: SPATEMs decoded by asn1tools from the ETSI
ASN.1 source (TS 103 301 v2.2.1, fetched at set-up by tools/fetch-etsi-asn1) are field for
field what pycrate decodes, and asn1tools encodes them back to the same bytes. Here the
messages built by hand (every state, the largest ids, absent and unknown fields, status
bits, several intersections); the lockstep's documents of the shipped cards are checked
the same way in eco_bringup/test/test_v2x_independent_decoder.py (only eco_bringup may
run the lockstep: docs/ARCHITECTURE.md, package DAG), with the same helpers
(v2x_bridge.testing).

pycrate's compiled modules and the ETSI source were written apart; a mistake in either
(a constraint, an extension marker, a field's order) shows as a difference here.
"""
from __future__ import annotations

from v2x_bridge.spatem import encode_spatem
from v2x_bridge.testing import assert_decoders_agree

from v2x_bridge import testing as samples


def test_hand_built_spatems_decode_alike_in_both_decoders(etsi_spatem):
    t0 = samples.T0
    both = [samples.raw_intersection(t0, [samples.movement(
        3, ('caution-Conflicting-Traffic', None),
        ('stop-Then-Proceed', samples.raw_timing(t0, None, t0 + 20.0, marks={
            'maxEndTime': 36000, 'likelyTime': 36001})))],
        intersection_id=9, revision=127, status_bits=('failureMode', 'off'), with_time=False)]
    messages = [
        encode_spatem(samples.every_state_document(), 2 ** 32 - 1),
        encode_spatem(samples.red_green_document(revision=300, intersection_id=65535,
                                                 group_id=255), 0),
        samples.simple_spatem(status_bits=('manualControlIsEnabled',
                                           'noValidSPATisAvailableAtThisTime')),
        samples.raw_spatem(both + [samples.raw_intersection(t0, [samples.movement(
            1, ('unavailable', samples.raw_timing(t0, marks={'minEndTime': 36001})))])],
            spat_minute=12345, protocol_version=1),
    ]
    for data in messages:
        assert_decoders_agree(etsi_spatem, data)
