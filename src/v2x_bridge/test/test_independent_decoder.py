"""An independent decoder agrees with pycrate's: SPATEMs decoded by asn1tools from the ETSI
ASN.1 source (TS 103 301 v2.2.1, fetched at set-up by tools/fetch-etsi-asn1) are field for
field what pycrate decodes, and asn1tools encodes them back to the same bytes. Here the
messages built by hand (every state, the largest ids, absent and unknown fields, status
bits, several intersections); the lockstep's documents of the shipped cards are checked
the same way in eco_bringup/test/test_v2x_independent_decoder.py (only eco_bringup may
run the lockstep: docs/ARCHITECTURE.md, package DAG), with the helpers of this file.

pycrate's compiled modules and the ETSI source were written apart; a mistake in either
(a constraint, an extension marker, a field's order) shows as a difference here.
"""
from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest
from pycrate_asn1dir import ITS_IS
from v2x_bridge.spatem import decode_spatem, encode_spatem

_spec = importlib.util.spec_from_file_location(
    'spatem_samples', Path(__file__).with_name('spatem_samples.py'))
samples = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(samples)

ASN1_FILES = ('spatem_2_2_1.asn', 'dsrc_2_2_1.asn', 'cdd_2_2_1.asn')
# where `make test` (tools/fetch-etsi-asn1 $(VENV)/share/etsi-asn1) puts them
ASN1_DIR = Path(os.environ.get('ECO_ETSI_ASN1', Path(sys.prefix) / 'share' / 'etsi-asn1'))
REQUIRED_BY = 'ECO_REQUIRE_V2X_ASN1'


def require_asn1() -> None:
    """Skip without the ETSI ASN.1, or fail under make test (ECO_REQUIRE_V2X_ASN1=1), as
    the optional groups do (conftest.optional_group)."""
    missing = [name for name in ASN1_FILES if not (ASN1_DIR / name).is_file()]
    if missing:
        reason = (f'the ETSI ASN.1 is not in {ASN1_DIR} (missing {", ".join(missing)}): '
                  'tools/fetch-etsi-asn1 or make setup-etsi-asn1 fetches it')
        if os.environ.get(REQUIRED_BY) == '1':
            pytest.fail(f'{REQUIRED_BY}=1 but {reason}', pytrace=False)
        pytest.skip(reason)


@pytest.fixture(scope='module')
def etsi_spatem():
    """asn1tools' SPATEM compiled from the ETSI source (require_asn1 gates it)."""
    require_asn1()
    import asn1tools
    return asn1tools.compile_files([str(ASN1_DIR / name) for name in ASN1_FILES], 'uper')


def in_pycrates_form(value: dict) -> dict:
    """asn1tools' SPATEM value as pycrate gives it. The two differences, both of naming:
    the ETSI v2.2.1 CDD names the header's fields messageId and stationId (pycrate's
    compiled module: messageID, stationID), and asn1tools gives a BIT STRING as
    (bytes, bit count) where pycrate gives (int, bit count)."""
    header = value['header']
    intersections = [
        {**isect, 'status': (int.from_bytes(isect['status'][0], 'big')
                             >> (len(isect['status'][0]) * 8 - isect['status'][1]),
                             isect['status'][1])}
        for isect in value['spat']['intersections']]
    return {'header': {'protocolVersion': header['protocolVersion'],
                       'messageID': header['messageId'], 'stationID': header['stationId']},
            'spat': {**value['spat'], 'intersections': intersections}}


def pycrate_value(data: bytes) -> dict:
    spatem = ITS_IS.SPATEM_PDU_Descriptions.SPATEM
    spatem.from_uper(data)
    return spatem.get_val()


def assert_decoders_agree(etsi_spatem, data: bytes) -> None:
    independent = etsi_spatem.decode('SPATEM', data)
    expected = pycrate_value(data)
    assert in_pycrates_form(independent) == expected
    # the receiver's own view of it (decode_spatem) is the same message
    message = decode_spatem(data)
    assert (message.protocol_version, message.station_id, message.minute) == (
        independent['header']['protocolVersion'], independent['header']['stationId'],
        independent['spat'].get('timeStamp'))
    assert list(message.intersections) == expected['spat']['intersections']
    # and the independent encoder writes the same bits
    assert etsi_spatem.encode('SPATEM', independent) == data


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
