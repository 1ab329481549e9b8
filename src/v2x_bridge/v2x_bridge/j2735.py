"""SAE J2735 MessageFrame SPaT, encoded and decoded with asn1tools from the ASN.1 the user
supplies.

SAE's ASN.1 is licensed and cannot ship, so the card names the files (`j2735_asn1`). The
frame's messageId must be 19 (signalPhaseAndTimingMessage); its value is the SPAT, whose
types J2735 shares with ISO TS 19091, so the result feeds the same mapping as SPATEM's
(v2x_bridge.spatem), both ways: the RSU emulator's frames carry the same SPAT value its
SPATEMs do. asn1tools treats J2735's open type (`value`) as the bytes of the encoded SPAT,
which is also its UPER form on the wire; a decoded value (a module that declares the frame
otherwise) is taken too.
"""
from __future__ import annotations

from pathlib import Path

from eco_common.spat_codec import SpatDocument

from v2x_bridge.spatem import (
    TRUNCATED,
    UNDECODABLE,
    WRONG_MESSAGE_ID,
    EncodeError,
    RejectedDatagram,
    Spatem,
    spatem_value,
)

J2735_SPAT_MESSAGE_ID = 19
FORMAT = 'j2735'


def asn1_files_problem(value) -> str | None:
    """The parameter check of a list of J2735 ASN.1 files (the bridge's j2735_asn1, the RSU
    emulator's rsu_j2735_asn1): None when it is one."""
    return None if all(isinstance(f, str) for f in value) else 'must be a list of paths'


class J2735ConfigError(ValueError):
    """The ASN.1 files are missing or do not compile into a MessageFrame and a SPAT."""


class J2735Codec:
    format = FORMAT

    def __init__(self, asn1_files: list[str] | tuple[str, ...],
                 frame_type: str = 'MessageFrame', spat_type: str = 'SPAT'):
        import asn1tools
        files = [str(Path(f)) for f in asn1_files if f]
        missing = [f for f in files if not Path(f).is_file()]
        if not files or missing:
            raise J2735ConfigError(f'j2735_asn1: no such file(s) {missing or "(none given)"}')
        try:
            self._spec = asn1tools.compile_files(files, 'uper')
        except Exception as err:  # asn1tools' parse and compile errors share no base
            raise J2735ConfigError(f'j2735_asn1 does not compile: {type(err).__name__}: '
                                   f'{str(err)[:200]}') from None
        for name in (frame_type, spat_type):
            if name not in self._spec.types:
                raise J2735ConfigError(f'j2735_asn1 defines no type {name}')
        self._frame, self._spat = frame_type, spat_type

    def load(self) -> None:
        """Compiled in __init__ already."""

    def encode(self, doc: SpatDocument) -> bytes:
        """The MessageFrame of one intersection's document (the emulator's)."""
        spat = spatem_value(doc, 0)['spat']
        for isect in spat['intersections']:
            bits, length = isect['status']
            isect['status'] = (bits.to_bytes((length + 7) // 8, 'big'), length)
        try:
            value = self._spec.encode(self._spat, spat)
            return self._spec.encode(self._frame, {'messageId': J2735_SPAT_MESSAGE_ID,
                                                   'value': value})
        except Exception as err:  # asn1tools' encode errors share no base class
            raise EncodeError(f'J2735 encoding failed: {type(err).__name__}: {err}') from None

    def decode(self, data: bytes) -> Spatem:
        try:
            frame = self._spec.decode(self._frame, bytes(data))
        except Exception as err:  # noqa: BLE001 - the boundary: no input may crash the node
            text = f'{type(err).__name__}: {str(err)[:120]}'
            reason = TRUNCATED if 'out of data' in str(err) else UNDECODABLE
            raise RejectedDatagram(reason, text) from None
        message_id = frame.get('messageId')
        if message_id != J2735_SPAT_MESSAGE_ID:
            raise RejectedDatagram(WRONG_MESSAGE_ID, f'J2735 messageId {message_id}, SPaT is '
                                                     f'{J2735_SPAT_MESSAGE_ID}')
        value = frame.get('value')
        if isinstance(value, tuple):        # (type name, value) of a decoded open type
            value = value[1]
        if isinstance(value, (bytes, bytearray)):
            try:
                value = self._spec.decode(self._spat, bytes(value))
            except Exception as err:  # noqa: BLE001
                raise RejectedDatagram(UNDECODABLE, f'SPAT: {type(err).__name__}: '
                                                    f'{str(err)[:120]}') from None
        if not isinstance(value, dict) or 'intersections' not in value:
            raise RejectedDatagram(UNDECODABLE, 'the MessageFrame value is not a SPAT')
        return Spatem(0, -1, tuple(value['intersections']), value.get('timeStamp'))
