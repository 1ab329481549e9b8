"""The message formats, both ways, from parameters: the one place a `format` (and its
J2735 ASN.1) becomes a decoder (v2x_bridge_node, eco-replan --redecode) or an encoder (the
RSU emulator, the lockstep's in-process chain). ROS-free."""
from __future__ import annotations

from collections.abc import Mapping, Sequence

from eco_common.spat_codec import SpatDocument
from eco_common.v2x_raw import FORMATS

from v2x_bridge.spatem import Decoder, encode_spatem

ETSI_SPATEM, J2735 = FORMATS
J2735_FRAME_TYPE = 'MessageFrame'
J2735_SPAT_TYPE = 'SPAT'


def _j2735(files: Sequence[str], frame_type: str, spat_type: str):
    from v2x_bridge.j2735 import J2735Codec  # asn1tools: only where J2735 is used
    return J2735Codec([f for f in files if f], frame_type, spat_type)


def decoder_for(values: Mapping):
    """The decoder of v2x_bridge_node's parameter values (`format`, `j2735_asn1`,
    `j2735_frame_type`, `j2735_spat_type`); J2735ConfigError when the ASN.1 does not load."""
    fmt = values.get('format', ETSI_SPATEM)
    if fmt == ETSI_SPATEM:
        return Decoder()
    if fmt != J2735:
        raise ValueError(f'format {fmt!r} is not one of {", ".join(FORMATS)}')
    return _j2735(values.get('j2735_asn1', ()), values.get('j2735_frame_type',
                                                            J2735_FRAME_TYPE),
                  values.get('j2735_spat_type', J2735_SPAT_TYPE))


class SpatemEncoder:
    format = ETSI_SPATEM

    def __init__(self, station_id: int):
        self.station_id = station_id

    def encode(self, doc: SpatDocument) -> bytes:
        return encode_spatem(doc, self.station_id)


def encoder_for(fmt: str, station_id: int, j2735_asn1: Sequence[str] = (),
                frame_type: str = J2735_FRAME_TYPE, spat_type: str = J2735_SPAT_TYPE):
    """The RSU emulator's encoder of `fmt` (J2735 frames carry no station id)."""
    if fmt == ETSI_SPATEM:
        return SpatemEncoder(station_id)
    if fmt != J2735:
        raise ValueError(f'format {fmt!r} is not one of {", ".join(FORMATS)}')
    return _j2735(j2735_asn1, frame_type, spat_type)
