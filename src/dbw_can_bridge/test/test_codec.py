import math

import can
import pytest
from crccheck.crc import Crc8SaeJ1850
from dbw_can_bridge.codec import (
    OWNED_SIGNALS,
    CounterCheck,
    DbwCodec,
    Decoded,
    EncodeError,
    Rejected,
    RejectReason,
    RollingCounter,
    compute_crc,
    crc8_sae_j1850,
    default_dbc_path,
)
from dbw_can_bridge.protocol import SPEED_INVALID
from hypothesis import given, settings
from hypothesis import strategies as st

CONTRACT = {
    0x1A0: ('THROTTLE_CMD', {'PEDAL_CMD', 'ENABLE', 'CLEAR'}),
    0x1A1: ('BRAKE_CMD', {'DECEL_CMD', 'ENABLE', 'CLEAR'}),
    0x1A2: ('SYSTEM_CMD', {'REQUEST', 'CLEAR'}),
    0x1B0: ('THROTTLE_RPT', {'PEDAL_CMD', 'PEDAL_OUTPUT', 'ENABLED', 'OVERRIDE', 'FAULT',
                             'TIMEOUT', 'BAD_CRC', 'BAD_COUNTER'}),
    0x1B1: ('BRAKE_RPT', {'DECEL_CMD', 'DECEL_OUTPUT', 'ENABLED', 'OVERRIDE', 'FAULT',
                          'TIMEOUT', 'BAD_CRC', 'BAD_COUNTER', 'CONFLICT'}),
    0x1B2: ('VEHICLE_STATE', {'SPEED', 'ACCEL'}),
    0x1B3: ('ODOMETRY', {'DISTANCE'}),
    0x1B4: ('SYSTEM_RPT', {'STATE', 'REASON', 'RX_BAD_CRC', 'RX_BAD_COUNTER', 'TIMEOUTS'}),
    0x1C0: ('DRIVER_OVERRIDE_TEST', {'OVERRIDE'}),
}


def reference_crc8_j1850(data: bytes) -> int:
    """Bitwise CRC-8 SAE J1850, written from the definition, independent of crccheck."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


@pytest.fixture(scope='module')
def codec():
    return DbwCodec()


def test_dbc_defines_the_contract_frames_and_signals(codec):
    for frame_id, (name, signals) in CONTRACT.items():
        assert codec.frame_id(name) == frame_id
        assert signals <= set(codec.signal_names(name)), name
        message = codec.db.get_message_by_name(name)
        assert message.length == 8 and not message.is_extended_frame
        crc = message.get_signal_by_name('CRC')
        counter = message.get_signal_by_name('COUNTER')
        assert (crc.start, crc.length) == (56, 8)
        assert counter.length == 4
        assert all(s.byte_order == 'little_endian' for s in message.signals)


def test_dbc_scaling_and_units(codec):
    sig = codec.db.get_message_by_name('THROTTLE_CMD').get_signal_by_name('PEDAL_CMD')
    assert (sig.scale, sig.minimum, sig.maximum, sig.unit) == (0.025, 0, 100, '%')
    sig = codec.db.get_message_by_name('BRAKE_CMD').get_signal_by_name('DECEL_CMD')
    assert (sig.scale, sig.minimum, sig.maximum, sig.unit) == (0.001, 0, 8, 'm/s^2')
    sig = codec.db.get_message_by_name('VEHICLE_STATE').get_signal_by_name('SPEED')
    assert (sig.scale, sig.is_signed, sig.length) == (0.01, True, 16)
    sig = codec.db.get_message_by_name('ODOMETRY').get_signal_by_name('DISTANCE')
    assert (sig.scale, sig.is_signed, sig.length) == (0.001, True, 32)
    assert codec.period_s('VEHICLE_STATE') == 0.010
    assert codec.period_s('THROTTLE_CMD') == 0.020


def test_default_dbc_is_found_from_the_sources_or_the_share_dir():
    assert default_dbc_path().name == 'eco_dbw.dbc'
    assert DbwCodec(default_dbc_path()).frame_names == DbwCodec().frame_names


def test_a_dbc_frame_without_crc_is_refused(tmp_path):
    bad = tmp_path / 'bad.dbc'
    bad.write_text('VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: A\n\n'
                   'BO_ 416 THROTTLE_CMD: 8 A\n SG_ PEDAL_CMD : 0|16@1+ (0.025,0) [0|100] "%" A\n'
                   ' SG_ COUNTER : 48|4@1+ (1,0) [0|15] "" A\n')
    with pytest.raises(ValueError, match='THROTTLE_CMD.*CRC'):
        DbwCodec(bad)


def _grid_values(codec, name):
    """Minimum, maximum and an interior on-grid value of every signal of a frame."""
    message = codec.db.get_message_by_name(name)
    cases = []
    for pick in ('min', 'max', 'mid'):
        values = {}
        for sig in message.signals:
            if sig.name in OWNED_SIGNALS:
                continue
            lo, hi = codec.signal_range(name, sig.name)
            if pick == 'min':
                value = lo
            elif pick == 'max':
                value = hi
            else:
                value = round((lo + (hi - lo) * 0.37) / sig.scale) * sig.scale
            values[sig.name] = value
        cases.append(values)
    return cases


@pytest.mark.parametrize('name', [name for name, _ in CONTRACT.values()])
def test_every_frame_round_trips_at_its_range_limits(codec, name):
    for counter, values in enumerate(_grid_values(codec, name)):
        msg = codec.encode(name, values, counter)
        assert msg.dlc == 8 and not msg.is_extended_id
        got = codec.decode(msg)
        assert isinstance(got, Decoded), got
        assert (got.name, got.frame_id, got.counter) == (name, codec.frame_id(name), counter)
        for sig, value in values.items():
            assert got.signals[sig] == pytest.approx(value, abs=1e-6), sig
        assert set(got.signals) == set(values)


def test_crc_matches_the_published_sae_j1850_check_values():
    # AUTOSAR SWS CRC Library, CRC8 (SAE J1850) check table, and the catalogue check value.
    table = {'00000000': 0x59, 'F20183': 0x37, '0FAA0055': 0x79, '00FF5511': 0xB8,
             '332255AABBCCDDEEFF': 0xCB, '926B55': 0x8C, 'FFFFFFFF': 0x74}
    for hexdata, expected in table.items():
        assert crc8_sae_j1850(bytes.fromhex(hexdata)) == expected, hexdata
        assert reference_crc8_j1850(bytes.fromhex(hexdata)) == expected, hexdata
    assert crc8_sae_j1850(b'123456789') == 0x4B


def test_frame_crc_covers_the_id_low_byte_first_then_bytes_0_to_6(codec):
    msg = codec.encode('THROTTLE_CMD', {'PEDAL_CMD': 12.5, 'ENABLE': 1}, 3)
    # Pinned bytes: pedal 500 raw = F4 01, enable bit 16, counter 3 in byte 6.
    assert bytes(msg.data[:7]) == bytes.fromhex('F4010100000003')
    assert msg.data[7] == reference_crc8_j1850(bytes.fromhex('A001') + bytes(msg.data[:7]))
    assert msg.data[7] == 0x24
    assert compute_crc(0x1A0, msg.data) == msg.data[7]
    # the same payload under another ID gets another CRC: the ID is protected too
    assert compute_crc(0x1A1, msg.data) != msg.data[7]


def test_every_single_bit_error_is_caught_as_bad_crc(codec):
    msg = codec.encode('BRAKE_CMD', {'DECEL_CMD': 2.5, 'ENABLE': 1}, 9)
    for bit in range(64):
        data = bytearray(msg.data)
        data[bit // 8] ^= 1 << (bit % 8)
        got = codec.decode(can.Message(arbitration_id=0x1A1, data=data, is_extended_id=False))
        assert isinstance(got, Rejected) and got.reason is RejectReason.BAD_CRC, bit


def test_rolling_counter_wraps_from_15_to_0():
    counter = RollingCounter(14)
    assert [counter.next() for _ in range(4)] == [14, 15, 0, 1]
    counter.continue_after(15)
    assert counter.value == 0


def test_counter_check_accepts_the_wrap_and_rejects_repeats_and_skips(codec):
    check = CounterCheck()
    # command frames: a 16-bit freshness value that wraps at 65536
    sequence = [65533, 65534, 65535, 0, 1]
    for c in sequence:
        got = codec.decode(codec.encode('THROTTLE_CMD', {}, c), check)
        assert isinstance(got, Decoded), got
    repeated = codec.decode(codec.encode('THROTTLE_CMD', {}, 1), check)
    assert repeated.reason is RejectReason.COUNTER_CONFLICT and 'repeated' in repeated.detail
    skipped = codec.decode(codec.encode('THROTTLE_CMD', {}, 4), check)
    assert skipped.reason is RejectReason.BAD_COUNTER and 'expected 2' in skipped.detail
    # the sender's new sequence is followed after one rejection
    assert isinstance(codec.decode(codec.encode('THROTTLE_CMD', {}, 5), check), Decoded)
    # other IDs have their own sequence; reports keep the 4-bit counter and its wrap
    assert isinstance(codec.decode(codec.encode('BRAKE_CMD', {}, 0), check), Decoded)
    for c in (14, 15, 0, 1):
        assert isinstance(codec.decode(codec.encode('SYSTEM_RPT', {}, c), check), Decoded)
    assert codec.decode(codec.encode('SYSTEM_RPT', {}, 1), check).reason \
        is RejectReason.COUNTER_CONFLICT


def test_a_frame_captured_16_frames_earlier_is_stale_not_fresh(codec):
    check = CounterCheck(resync_after_s=0.1)
    captured = None
    for i in range(40):
        msg = codec.encode('THROTTLE_CMD', {'PEDAL_CMD': 0.5 * i, 'ENABLE': 1}, i)
        if i == 40 - 16:
            captured = msg
        assert isinstance(codec.decode(msg, check, now=i * 0.02), Decoded)
    # 16 frames later its 4-bit COUNTER is the expected one, its freshness value is not
    assert captured.data[6] & 0x0F == 40 % 16
    got = codec.decode(captured, check, now=40 * 0.02)
    assert got.reason is RejectReason.COUNTER_CONFLICT and 'stale' in got.detail


def test_authenticated_frames_fail_without_the_key_and_with_a_wrong_one(codec, tmp_path):
    from dbw_can_bridge.codec import AuthKeyError, load_auth_key
    key_file = tmp_path / 'key'
    key_file.write_text('00112233445566778899aabbccddeeff\n')
    key = load_auth_key(key_file)
    assert key == bytes.fromhex('00112233445566778899aabbccddeeff')
    ecu = DbwCodec(auth_key=key)
    good = ecu.encode('THROTTLE_CMD', {'PEDAL_CMD': 20.0, 'ENABLE': 1}, 7)
    assert isinstance(ecu.decode(good), Decoded)
    # the attacker knows the DBC and the CRC, not the key
    for forger in (codec, DbwCodec(auth_key=b'x' * 16)):
        forged = forger.encode('THROTTLE_CMD', {'PEDAL_CMD': 80.0, 'ENABLE': 1}, 8)
        assert ecu.decode(forged).reason is RejectReason.BAD_MAC
    # the MAC covers the ID: the same bytes on BRAKE_CMD fail
    moved = can.Message(arbitration_id=0x1A1, data=good.data, is_extended_id=False)
    moved.data[7] = compute_crc(0x1A1, moved.data)
    assert ecu.decode(moved).reason is RejectReason.BAD_MAC
    short = tmp_path / 'short'
    short.write_text('0011')
    with pytest.raises(AuthKeyError, match='at least 16'):
        load_auth_key(short)
    with pytest.raises(AuthKeyError, match='missing'):
        load_auth_key(tmp_path / 'missing')


def test_counter_check_resyncs_after_a_silence(codec):
    check = CounterCheck(resync_after_s={0x1A0: 0.1})
    assert isinstance(codec.decode(codec.encode('THROTTLE_CMD', {}, 3), check, now=1.0), Decoded)
    assert isinstance(codec.decode(codec.encode('THROTTLE_CMD', {}, 9), check, now=1.05),
                      Rejected)
    assert isinstance(codec.decode(codec.encode('THROTTLE_CMD', {}, 0), check, now=1.30),
                      Decoded)


def test_a_frame_lost_to_a_bad_crc_is_not_rejected_twice(codec):
    check = CounterCheck()
    codec.decode(codec.encode('THROTTLE_CMD', {}, 0), check)
    corrupt = codec.encode('THROTTLE_CMD', {}, 1)
    corrupt.data[7] ^= 0xFF
    assert codec.decode(corrupt, check).reason is RejectReason.BAD_CRC
    # the next frame may carry 1 (a retransmission) or 2 (the sender moved on)
    assert isinstance(codec.decode(codec.encode('THROTTLE_CMD', {}, 2), check), Decoded)
    # the allowance is used up: a later skip is rejected again
    assert codec.decode(codec.encode('THROTTLE_CMD', {}, 4), check).reason \
        is RejectReason.BAD_COUNTER
    other = CounterCheck()
    codec.decode(codec.encode('THROTTLE_CMD', {}, 0), other)
    codec.decode(corrupt, other)
    assert isinstance(codec.decode(codec.encode('THROTTLE_CMD', {}, 1), other), Decoded)


@pytest.mark.parametrize('frame, signals, counter, match', [
    ('THROTTLE_CMD', {'PEDAL_CMD': 100.01}, 0, r'outside \[0, 100\]'),
    ('THROTTLE_CMD', {'PEDAL_CMD': -0.1}, 0, 'outside'),
    ('BRAKE_CMD', {'DECEL_CMD': 8.5}, 0, 'outside'),
    ('SYSTEM_CMD', {'REQUEST': 3}, 0, 'outside'),
    ('VEHICLE_STATE', {'SPEED': 400.0}, 0, 'outside'),
    ('THROTTLE_CMD', {'PEDAL_CMD': math.nan}, 0, 'finite'),
    ('THROTTLE_CMD', {'PEDAL_CMD': math.inf}, 0, 'finite'),
    ('THROTTLE_CMD', {'PEDAL_CMD': '10'}, 0, 'finite'),
    ('THROTTLE_CMD', {'PEDAL': 10.0}, 0, 'no signal'),
    ('THROTTLE_CMD', {'COUNTER': 1}, 0, 'set by the codec'),
    ('THROTTLE_CMD', {'CRC': 1}, 0, 'set by the codec'),
    ('THROTTLE_COMMAND', {}, 0, 'unknown frame'),
    ('THROTTLE_CMD', {}, 65536, 'counter'),
    ('SYSTEM_RPT', {}, 16, 'counter'),
    ('THROTTLE_CMD', {}, -1, 'counter'),
    ('THROTTLE_CMD', {}, True, 'counter'),
])
def test_strict_encode_errors(codec, frame, signals, counter, match):
    with pytest.raises(EncodeError, match=match):
        codec.encode(frame, signals, counter)


def _with_crc(frame_id, payload7):
    data = bytearray(payload7) + b'\x00'
    data[7] = compute_crc(frame_id, data)
    return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)


def test_decode_rejections_are_typed(codec):
    assert codec.decode(_with_crc(0x123, bytes(7))).reason is RejectReason.UNKNOWN_ID
    ext = codec.encode('THROTTLE_CMD', {}, 0)
    ext.is_extended_id = True
    assert codec.decode(ext).reason is RejectReason.UNKNOWN_ID
    short = can.Message(arbitration_id=0x1A0, data=bytes(7), is_extended_id=False)
    assert codec.decode(short).reason is RejectReason.BAD_DLC
    remote = can.Message(arbitration_id=0x1A0, is_remote_frame=True, dlc=8,
                         is_extended_id=False)
    assert codec.decode(remote).reason is RejectReason.BAD_DLC
    # a CRC-valid frame whose raw pedal (0xFFFF * 0.025 %) is outside the DBC range
    raw_pedal = _with_crc(0x1A0, bytes.fromhex('FFFF0000000000'))
    got = codec.decode(raw_pedal)
    assert got.reason is RejectReason.DECODE_ERROR and 'PEDAL_CMD' in got.detail
    raw_request = _with_crc(0x1A2, bytes.fromhex('03000000000000'))
    assert codec.decode(raw_request).reason is RejectReason.DECODE_ERROR


def test_invalid_speed_marker_round_trips(codec):
    got = codec.decode(codec.encode('VEHICLE_STATE', {'SPEED': SPEED_INVALID}, 0))
    assert got.signals['SPEED'] == pytest.approx(-327.68)
    assert codec.encode('VEHICLE_STATE', {'SPEED': SPEED_INVALID}, 0).data[:2] == b'\x00\x80'


def test_negative_distance_round_trips(codec):
    got = codec.decode(codec.encode('ODOMETRY', {'DISTANCE': -10.0}, 0))
    assert got.signals['DISTANCE'] == pytest.approx(-10.0)


@settings(database=None)
@given(data=st.binary(min_size=0, max_size=64))
def test_table_crc_equals_crccheck_on_any_data(data):
    assert crc8_sae_j1850(data) == Crc8SaeJ1850.calc(data) == reference_crc8_j1850(data)


@settings(database=None)
@given(pedal=st.integers(0, 4000), decel=st.integers(0, 8000), counter=st.integers(0, 15),
       enable=st.booleans())
def test_command_round_trip_property(pedal, decel, counter, enable):
    codec = _shared_codec()
    got = codec.decode(codec.encode('THROTTLE_CMD', {'PEDAL_CMD': pedal * 0.025,
                                                     'ENABLE': enable}, counter))
    assert got.signals['PEDAL_CMD'] == pytest.approx(pedal * 0.025)
    assert got.signals['ENABLE'] == int(enable) and got.counter == counter
    got = codec.decode(codec.encode('BRAKE_CMD', {'DECEL_CMD': decel * 0.001}, counter))
    assert got.signals['DECEL_CMD'] == pytest.approx(decel * 0.001)


_CODEC = []


def _shared_codec():
    if not _CODEC:
        _CODEC.append(DbwCodec())
    return _CODEC[0]


def _shipped_messages():
    import cantools
    from dbw_can_bridge.resources import package_file
    out = []
    for dbc in ('eco_dbw.dbc', 'pacmod3_longitudinal.dbc'):
        for message in cantools.database.load_file(str(package_file('dbc', dbc))).messages:
            out.append(pytest.param(message, id=f'{dbc}:{message.name}'))
    return out


@pytest.mark.parametrize('message', _shipped_messages())
def test_the_fast_layout_packs_and_unpacks_exactly_as_cantools(message):
    """The codec's shift-and-mask packing (_Layout) against cantools' own Message.encode /
    decode, byte for byte and value for value (types included), on random raw values of
    every signal, random off-grid physical values, and random frame bytes; Intel and
    Motorola signals (PACMod 3 is big-endian)."""
    import random

    from dbw_can_bridge.codec import _Layout
    layout = _Layout.for_message(message)
    assert layout is not None, 'every shipped frame takes the fast path'
    rng = random.Random(20261218)
    for _ in range(2000):
        raw = {}
        for sig in message.signals:
            lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
            hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
            raw[sig.name] = rng.randint(lo, hi)
        scaled = {s.name: s.conversion.raw_to_scaled(raw[s.name], False)
                  for s in message.signals}
        data = message.encode(scaled, strict=False)
        assert layout.pack(scaled) == data
        # physical values between grid points: cantools' rounding, not a second one
        between = {s.name: v + s.scale * rng.uniform(-0.49, 0.49) if s.scale != 1 else v
                   for s, v in zip(message.signals, scaled.values(), strict=True)}
        try:
            expected = message.encode(between, strict=False)
        except Exception:   # noqa: BLE001 - rounded past the field: the layout refuses too
            with pytest.raises(ValueError):
                layout.pack(between)
        else:
            assert layout.pack(between) == expected
        for frame in (data, bytes(rng.getrandbits(8) for _ in range(message.length))):
            want = message.decode(frame, decode_choices=False, scaling=True)
            got = layout.unpack(frame)
            assert got == want and list(got) == list(want)
            assert [type(v) for v in got.values()] == [type(v) for v in want.values()]


def test_a_raw_value_that_does_not_fit_its_bits_is_refused_not_wrapped():
    import cantools
    from dbw_can_bridge.codec import _Layout
    db = cantools.database.load_string(
        'VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: A\n\nBO_ 256 T: 8 A\n'
        ' SG_ U : 0|4@1+ (1,0) [0|15] "" A\n SG_ S : 8|4@1- (1,0) [-8|7] "" A\n')
    layout = _Layout.for_message(db.get_message_by_name('T'))
    assert layout.pack({'U': 15, 'S': -8}) == db.encode_message('T', {'U': 15, 'S': -8})
    for bad in ({'U': 16, 'S': 0}, {'U': 0, 'S': 8}, {'U': 0, 'S': -9}, {'U': -1, 'S': 0}):
        with pytest.raises(ValueError, match='does not fit'):
            layout.pack(bad)
        with pytest.raises(Exception):  # noqa: B017 - cantools refuses these too
            db.get_message_by_name('T').encode(bad, strict=False)


def test_codecs_share_one_parse_of_a_dbc_and_a_changed_file_is_parsed_again(tmp_path):
    from dbw_can_bridge.codec import default_dbc_path
    a, b = DbwCodec(), DbwCodec()
    assert a.db is b.db  # parsed once
    copy = tmp_path / 'copy.dbc'
    copy.write_text(default_dbc_path().read_text())
    first = DbwCodec(copy)
    assert first.db is not a.db
    copy.write_text(copy.read_text().replace('THROTTLE_CMD', 'THROTTLE_CMX'))
    import os
    os.utime(copy, ns=(1, 1))     # a different mtime, whatever the clock's resolution
    assert 'THROTTLE_CMX' in DbwCodec(copy).frame_names
