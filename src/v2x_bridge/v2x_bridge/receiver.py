"""The V2X receiver core, ROS-free: one datagram in, an eco_spat/1 document or a named
rejection out. The node (v2x_bridge.node) and the lockstep's V2X path both use it.

Order of the checks, cheapest first, so a hostile datagram costs as little as possible:
1. size (`max_datagram_bytes`) before any decoding, then the OBU forwarder's header
   (`payload_offset`) is skipped;
2. the format's decoder (SPATEM via pycrate, J2735 via asn1tools): truncated, trailing
   bytes, wrong message id, protocol version, undecodable;
3. the intersection (by id) and its status (a controller in failure, off or without a valid
   SPaT gives nothing);
4. the message time: the receiver clock's offset (`ClockOffset`) is measured from it, and a
   time too far from the receiver's clock is refused (`clock_offset`);
5. the signal groups of the card, the document built and validated (eco_spat/1's rules);
6. the revision, a MsgCount that wraps at 128, unwrapped; then eco_common's SPaT trust (one
   source: station and sender; stamp and revision order; a schedule change needs a new
   revision). While the trust holds a fault, nothing is published.
Every rejection is counted by its reason; `log_line` rate-limits what the node logs.
"""
from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field

from eco_common.spat_codec import SpatDocument, SpatError, validate
from eco_common.spat_trust import REVISION_BACK, SpatTrust

from v2x_bridge.spatem import (
    MSG_COUNT_MODULO,
    STATUS,
    TRUNCATED,
    UNUSABLE_STATUS,
    Decoder,
    RejectedDatagram,
    find_intersection,
    intersection_document,
    message_time,
    status_flags,
)
from v2x_bridge.utc_time import ClockOffset

DEFAULT_PORT = 4400           # where the bridge listens and the RSU emulator sends
OVERSIZED = 'oversized'
CLOCK_OFFSET = 'clock_offset'
INVALID_SCHEDULE = 'invalid_schedule'
HELD = 'source_fault'          # a valid document held back while the trust is in doubt
CLOCK_MODES = ('measured', 'none')
LOG_EVERY_S = 5.0
MINUTE_S = 60.0               # a message time of a minute alone is that minute's start
# The applied clock correction follows the measured offset only once they differ by more
# than this (half TimeMark's resolution): every change moves the whole schedule, which
# needs a new revision (eco_common.spat_revision), so the bridge then adds one of its own.
# A correction that followed every sub-millisecond wobble of the estimate would make each
# document a schedule change without a revision, and the trust would hold /spat back.
CORRECTION_STEP_S = 0.05


@dataclass(frozen=True)
class ReceiverConfig:
    intersection_id: int
    stop_line: float
    group_ids: tuple[int, ...] = ()    # the card's signal groups; empty: every group
    max_datagram_bytes: int = 2048
    payload_offset: int = 0            # bytes of forwarder header before the message
    clock_mode: str = 'measured'       # 'none': the vehicle clock is trusted (GNSS/PTP)
    max_clock_offset_s: float = 1.0
    max_delivery_s: float = 1.0        # receive time may trail the message time this much more
    offset_window: int = 32
    clear_after_s: float = 2.0

    def __post_init__(self):
        if self.clock_mode not in CLOCK_MODES:
            raise ValueError(f'clock_mode {self.clock_mode!r} is not one of {CLOCK_MODES}')
        if self.max_datagram_bytes < 8 or self.payload_offset < 0:
            raise ValueError('max_datagram_bytes must be >= 8 and payload_offset >= 0')


# ReceiverConfig's fields, each from the v2x_bridge_node parameter of the same name; also
# what marks the bridge's parameter set in a recorded run (eco_eval.replan)
RECEIVER_PARAMETERS = ('intersection_id', 'stop_line', 'group_ids', 'max_datagram_bytes',
                       'payload_offset', 'clock_mode', 'max_clock_offset_s', 'max_delivery_s',
                       'offset_window', 'clear_after_s')


def receiver_config(values: Mapping) -> ReceiverConfig:
    """The receiver's configuration from v2x_bridge_node's parameter values: the node's own
    (declared), a recorded run's (eco-replan --redecode) or a card's (the lockstep). The one
    mapping of parameters to ReceiverConfig; the node's other parameters (the socket, the
    format's decoder, the status period) are not the receiver's and are ignored. A missing
    field keeps ReceiverConfig's default; ValueError when intersection_id or stop_line (they
    have none) is missing or the values are not a valid configuration."""
    missing = [name for name in ('intersection_id', 'stop_line') if name not in values]
    if missing:
        raise ValueError(f'no {" and no ".join(missing)} among the parameters')
    fields = {name: values[name] for name in RECEIVER_PARAMETERS if name in values}
    if 'group_ids' in fields:
        fields['group_ids'] = tuple(fields['group_ids'])
    return ReceiverConfig(**fields)


@dataclass(frozen=True)
class Received:
    document: SpatDocument | None
    reason: str = ''     # the rejection's name ('' when a document came out)
    detail: str = ''

    @property
    def text(self) -> str:
        return f'{self.reason}: {self.detail}' if self.reason else 'accepted'


@dataclass
class _Revision:
    raw: int
    unwrapped: int


@dataclass
class ReceiverStats:
    datagrams: int = 0
    bytes: int = 0
    accepted: int = 0
    rejected: Counter = field(default_factory=Counter)


class V2xReceiver:
    def __init__(self, config: ReceiverConfig, decoder=None):
        self.config = config
        self.decoder = decoder if decoder is not None else Decoder()
        self.trust = SpatTrust(config.clear_after_s)
        self.offset = ClockOffset(config.offset_window)
        self.stats = ReceiverStats()
        self.last_source = ''
        self.last_rejection = ''
        self._revision: _Revision | None = None
        self._pending_revision: _Revision | None = None
        self.correction: float | None = None   # the applied clock correction (s)
        self.corrections = 0                   # changes of it after the first: revisions added
        self._logged: dict[str, tuple[float, int]] = {}  # reason -> (logged at, count then)

    # -- one datagram ---------------------------------------------------------------------
    def on_datagram(self, data: bytes, sender: str, receive_t: float) -> Received:
        self.stats.datagrams += 1
        self.stats.bytes += len(data)
        try:
            doc = self._document(data, sender, receive_t)
        except RejectedDatagram as rejected:
            return self._reject(rejected.reason, rejected.detail)
        verdict = self.trust.on_document(doc, receive_t)
        if verdict.accepted or verdict.fault:
            self._revision = self._pending_revision
        if not verdict.accepted:
            reason, _, detail = verdict.reason.partition(': ')
            return self._reject(reason, detail)
        fault = self.trust.fault(receive_t)
        if fault:
            return self._reject(HELD, f'held while the SPaT trust is in doubt ({fault})')
        self.stats.accepted += 1
        self.last_source = doc.source
        return Received(doc)

    def _document(self, data: bytes, sender: str, receive_t: float) -> SpatDocument:
        cfg = self.config
        if len(data) > cfg.max_datagram_bytes:
            raise RejectedDatagram(OVERSIZED, f'{len(data)} bytes, the limit is '
                                              f'{cfg.max_datagram_bytes} (max_datagram_bytes)')
        payload = bytes(data[cfg.payload_offset:])
        if not payload:
            raise RejectedDatagram(TRUNCATED, f'nothing after the {cfg.payload_offset}-byte '
                                              'forwarder header (payload_offset)')
        message = self.decoder.decode(payload)
        isect = find_intersection(message, cfg.intersection_id)
        unusable = [f for f in status_flags(isect) if f in UNUSABLE_STATUS]
        if unusable:
            raise RejectedDatagram(STATUS, f'intersection {cfg.intersection_id} reports '
                                           f'{", ".join(unusable)}')
        sender_clock = receive_t - self.offset.estimate
        message_t, exact = message_time(isect, message.minute, sender_clock)
        if exact:
            delivery = receive_t - message_t
            if not -cfg.max_clock_offset_s <= delivery <= \
                    cfg.max_clock_offset_s + cfg.max_delivery_s:
                raise RejectedDatagram(CLOCK_OFFSET, f'received {delivery:+.3f} s after its '
                                       f'message time: beyond the clock offset '
                                       f'({cfg.max_clock_offset_s} s) and delivery '
                                       f'({cfg.max_delivery_s} s) allowed')
            self.offset.add(receive_t, message_t)
        elif message_t is None:
            message_t = sender_clock  # no time in the message: the receiver's is all there is
        else:
            # only the minute (moy without timeStamp): its start, up to a minute before the
            # message's time. Unchecked, one such datagram from months ahead would be
            # accepted, and its stamp, the trust's last, would refuse every real document
            # (stamp back) for as long.
            behind = receive_t - message_t
            if not -cfg.max_clock_offset_s <= behind <= \
                    MINUTE_S + cfg.max_clock_offset_s + cfg.max_delivery_s:
                raise RejectedDatagram(CLOCK_OFFSET, f'received {behind:+.3f} s after the '
                                       f'start of its minute (moy without timeStamp): '
                                       f'beyond the minute, the clock offset '
                                       f'({cfg.max_clock_offset_s} s) and delivery '
                                       f'({cfg.max_delivery_s} s) allowed')
        if abs(self.offset.estimate) > cfg.max_clock_offset_s:
            raise RejectedDatagram(CLOCK_OFFSET, f'the receiver clock is '
                                   f'{self.offset.estimate:+.3f} s off the sender\'s, more '
                                   f'than {cfg.max_clock_offset_s} s (max_clock_offset_s)')
        shift = self._correction() if cfg.clock_mode == 'measured' else 0.0
        revision = self._unwrap(isect['revision'], receive_t) + self.corrections
        fmt = self.decoder.format
        station = f' station {message.station_id}' if message.station_id >= 0 else ''
        host = sender.rsplit(':', 1)[0] if sender else 'unknown'
        # a minute-only or timeless message is stamped when it came: its minute's start
        # would make it up to a minute old to every consumer that judges SPaT by its age
        doc = intersection_document(isect, message_t, cfg.group_ids, cfg.stop_line, revision,
                                    shift, source=f'{fmt}{station} from {host}',
                                    stamp=None if exact else receive_t)
        try:
            return validate(doc)  # eco_spat/1's own rules, as every consumer's
        except SpatError as err:
            raise RejectedDatagram(INVALID_SCHEDULE, str(err)) from None

    def _correction(self) -> float:
        estimate = self.offset.estimate
        if self.correction is None:
            self.correction = estimate
        elif abs(estimate - self.correction) > CORRECTION_STEP_S:
            self.correction = estimate
            self.corrections += 1
        return self.correction

    def _unwrap(self, raw: int, now: float) -> int:
        last = self._revision
        if last is None:
            self._pending_revision = _Revision(raw, raw)
            return raw
        step = (raw - last.raw) % MSG_COUNT_MODULO
        if step >= MSG_COUNT_MODULO // 2:  # behind: an old message, or another source
            back = last.unwrapped - (MSG_COUNT_MODULO - step)
            if back < 0:
                reason = f'revision {raw} after {last.raw} (MsgCount, modulo 128)'
                self.trust.on_fault(f'{REVISION_BACK}: {reason}', now)
                raise RejectedDatagram(REVISION_BACK, reason)
            self._pending_revision = _Revision(raw, back)
            return back
        self._pending_revision = _Revision(raw, last.unwrapped + step)
        return last.unwrapped + step

    def _reject(self, reason: str, detail: str) -> Received:
        self.stats.rejected[reason] += 1
        self.last_rejection = f'{reason}: {detail}'
        return Received(None, reason, detail)

    # -- what the node reports ------------------------------------------------------------
    def log_line(self, received: Received, now: float) -> str | None:
        """The line to log for a rejection, at most one per reason every LOG_EVERY_S, with
        the count since the last one; None when it is not due (or nothing was rejected)."""
        if not received.reason:
            return None
        count = self.stats.rejected[received.reason]
        at, count_then = self._logged.get(received.reason, (-math.inf, 0))
        if now - at < LOG_EVERY_S:
            return None
        self._logged[received.reason] = (now, count)
        more = count - count_then - 1
        tail = f' ({more} more since the last report)' if more > 0 else ''
        return f'datagram rejected, {received.text}{tail}'

    def status(self, now: float) -> dict:
        s = self.stats
        return {'datagrams': s.datagrams, 'bytes': s.bytes, 'accepted': s.accepted,
                'rejected': dict(sorted(s.rejected.items())),
                'clock_offset_s': round(self.offset.estimate, 6),
                'clock_correction_s': round(self.correction or 0.0, 6),
                'clock_corrections': self.corrections,
                'clock_offset_samples': self.offset.samples,
                'clock_mode': self.config.clock_mode,
                'source': self.last_source, 'fault': self.trust.fault(now),
                'last_rejection': self.last_rejection}
