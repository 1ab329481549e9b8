"""J2735 MessageFrame SPaT through the bridge's receiver (asn1tools, from ASN.1 the user
supplies): the emulator's frames decode to the documents it encoded, a frame of another
message or a broken one is a named rejection, and ASN.1 that is missing or does not compile
is refused at start-up with one line. SAE's module cannot ship, so the ASN.1 here is a
stand-in of J2735's frame around the ETSI DSRC SPAT (j2735_stand_in.asn says how close)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from v2x_bridge.formats import decoder_for, encoder_for
from v2x_bridge.j2735 import J2735Codec, J2735ConfigError
from v2x_bridge.receiver import ReceiverConfig, V2xReceiver
from v2x_bridge.spatem import max_time_error

STAND_IN = Path(__file__).with_name('j2735_stand_in.asn')
T0 = 1_798_128_000.0


@pytest.fixture(scope='module')
def asn1_files(etsi_asn1_dir):
    """The stand-in and the ETSI files it imports (the fixture gates on them)."""
    return [str(STAND_IN), *(str(etsi_asn1_dir / name)
                             for name in ('dsrc_2_2_1.asn', 'cdd_2_2_1.asn'))]


def document(stamp: float, revision: int = 2) -> SpatDocument:
    red = SignalEvent('red', T0 - 3.0, T0 + 20.0, T0 + 26.0, T0 + 21.0)
    green = SignalEvent('green', T0 + 20.0, T0 + 60.0, T0 + 60.0, T0 + 60.0)
    yellow = SignalEvent('yellow', T0 + 60.0, T0 + 63.0, T0 + 63.0, T0 + 63.0)
    return SpatDocument(5, revision, stamp, 160.0, (SignalGroup(3, (red, green, yellow)),))


def test_frames_from_the_emulator_decode_to_its_documents(asn1_files):
    encoder = encoder_for('j2735', 0, asn1_files)
    receiver = V2xReceiver(ReceiverConfig(5, 160.0, (3,), clock_mode='none'),
                           decoder_for({'format': 'j2735', 'j2735_asn1': asn1_files}))
    for k in range(30):
        doc = document(T0 + 0.1 * k)
        got = receiver.on_datagram(encoder.encode(doc), '10.0.0.7:4400', doc.stamp)
        assert got.document is not None, got.text
        assert got.document.source == 'j2735 from 10.0.0.7'
        assert max_time_error(replace(got.document, source=''), doc) <= 0.05 + 1e-6
    assert receiver.stats.accepted == 30


def test_another_message_or_a_broken_frame_is_a_named_rejection(asn1_files):
    codec = J2735Codec(asn1_files)
    frame = codec.encode(document(T0))
    # messageId 18 (MapData in J2735): the stand-in's set is extensible, so it encodes
    import asn1tools
    spec = asn1tools.compile_files(asn1_files, 'uper')
    other = spec.encode('MessageFrame', {'messageId': 18, 'value': b'\x00'})
    receiver = V2xReceiver(ReceiverConfig(5, 160.0, (3,), clock_mode='none'), codec)
    assert receiver.on_datagram(other, 'x:1', T0).reason == 'wrong_message_id'
    assert receiver.on_datagram(frame[:5], 'x:1', T0).reason in ('truncated', 'undecodable')
    # messageId 19 and 32 bytes of value that are no SPAT
    garbage = bytes([0x00, 0x13, 0x20]) + bytes(range(200, 232))
    assert receiver.on_datagram(garbage, 'x:1', T0).reason in ('truncated', 'undecodable')
    assert receiver.stats.accepted == 0 and sum(receiver.stats.rejected.values()) == 3


def test_asn1_that_is_missing_or_does_not_compile_is_refused(tmp_path, asn1_files):
    with pytest.raises(J2735ConfigError, match='no such file'):
        J2735Codec([str(tmp_path / 'j2735.asn')])
    with pytest.raises(J2735ConfigError, match='no such file'):
        J2735Codec([])
    broken = tmp_path / 'broken.asn'
    broken.write_text('J2735 DEFINITIONS ::= BEGIN MessageFrame ::= SEQUENCE { END')
    with pytest.raises(J2735ConfigError, match='does not compile'):
        J2735Codec([str(broken)])
    with pytest.raises(J2735ConfigError, match='defines no type Frame'):
        J2735Codec(asn1_files, frame_type='Frame')
