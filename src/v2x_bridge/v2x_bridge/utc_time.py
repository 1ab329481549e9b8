"""Time in SPaT messages, ROS-free: MinuteOfTheYear + DSecond and TimeMark against a clock.

What the standard says (ISO TS 19091 / SAE J2735, DSRC module comments):
- the message time is `moy` (whole minutes since the start of the UTC year, 527040 invalid)
  plus `timeStamp`, a DSecond: milliseconds within the minute, 60000..60999 inside a leap
  second, 65535 unavailable;
- a TimeMark is tenths of a second in the current or next UTC hour: 0..35999 within the
  hour, 35991..35999 also while a leap second occurs, 36000 a time more than an hour ahead
  (indefinite), 36001 unknown.

The bench's clock is POSIX time (the ROS clock: seconds since the epoch, UTC without leap
seconds), so a leap second is held at the last millisecond of its minute: time never runs
backwards and never jumps into the next minute early. The year is not in the message; it is
the one that puts the message time nearest the receiver's clock. A TimeMark is placed in
the hour that puts it nearest the message time (within half an hour either side): a phase
that began in the previous hour and one that ends in the next both come out right, and the
hour rollover needs no special case.
"""
from __future__ import annotations

import calendar
import math
import time
from dataclasses import dataclass

TENTHS_PER_HOUR = 36000
TIME_MARK_INDEFINITE = 36000   # more than an hour ahead
TIME_MARK_UNKNOWN = 36001
TIME_MARK_LEAP_FIRST = 35991   # 35991..35999: used while a leap second occurs
MOY_INVALID = 527040
DSECOND_LEAP_FIRST = 60000     # 60000..60999: the leap second of the minute
DSECOND_UNAVAILABLE = 65535
TIME_MARK_RESOLUTION_S = 0.1
HOUR_S = 3600.0
HALF_YEAR_S = 183 * 86400.0    # the farthest a moy is placed from the receiver's clock
# "more than an hour ahead" and "unknown" end bounds: the longest the message can speak of
INDEFINITE_S = HOUR_S


class TimeFieldError(ValueError):
    """A time field outside its range, or one that cannot be placed."""


def year_start(t: float) -> float:
    """POSIX time of 1 January 00:00 UTC of the year that holds t."""
    year = time.gmtime(math.floor(t)).tm_year
    return float(calendar.timegm((year, 1, 1, 0, 0, 0, 0, 0, 0)))


def _year_start_of(year: int) -> float:
    return float(calendar.timegm((year, 1, 1, 0, 0, 0, 0, 0, 0)))


def hour_start(t: float) -> float:
    return math.floor(t / HOUR_S) * HOUR_S


@dataclass(frozen=True)
class MessageTime:
    moy: int
    dsecond: int


def to_message_time(t: float) -> MessageTime:
    """moy and DSecond of POSIX time t (milliseconds rounded down: never in the future)."""
    base = year_start(t)
    # 1 µs of slack: at today's epochs a stamp on a whole millisecond is 1e-5 ms off it
    ms = math.floor((t - base) * 1000.0 + 1e-3)
    moy, dsecond = divmod(ms, 60000)
    return MessageTime(int(moy), int(dsecond))


def from_message_time(moy: int, dsecond: int, near: float) -> float:
    """POSIX time of (moy, DSecond) in the year that puts it nearest `near` (the receiver's
    clock). A leap-second DSecond is held at the minute's last millisecond."""
    if not 0 <= moy < MOY_INVALID:
        raise TimeFieldError(f'moy {moy} is invalid (0..{MOY_INVALID - 1})')
    if not 0 <= dsecond <= 60999:
        raise TimeFieldError(f'timeStamp (DSecond) {dsecond} is '
                             + ('unavailable' if dsecond == DSECOND_UNAVAILABLE else
                                'reserved'))
    within = min(dsecond, DSECOND_LEAP_FIRST - 1) / 1000.0
    year = time.gmtime(math.floor(near)).tm_year
    best = None
    for candidate_year in (year - 1, year, year + 1):
        base = _year_start_of(candidate_year)
        days = (_year_start_of(candidate_year + 1) - base) / 86400.0
        if moy >= days * 1440:
            continue  # minute 527039 exists in leap years only
        t = base + moy * 60.0 + within
        if best is None or abs(t - near) < abs(best - near):
            best = t
    # Every minute of a common year has a candidate within half a year of `near`; only 31
    # December's last minute of a leap year (527039) can be skipped in both neighbours,
    # and the next leap year's would be more than a year away.
    if best is None or abs(best - near) > HALF_YEAR_S:
        raise TimeFieldError(f'moy {moy} does not exist in the years around '
                             f'{time.gmtime(math.floor(near)).tm_year} (527039: leap years '
                             'only)')
    return best


def to_time_mark(t: float, message_t: float) -> int:
    """The TimeMark of POSIX time t, in a message of time `message_t`: tenths within t's hour,
    rounded to the nearest (`decode_time_mark` gives t back within 0.05 s); a time an hour
    or more ahead of the message is 36000. The receiver places a TimeMark within half an
    hour of the message time, so a time that is, once rounded, half an hour to an hour
    ahead, or more than half an hour before, has no TimeMark: it would come back an hour
    off. The check is on the rounded time, which is what the receiver places."""
    if t - message_t >= HOUR_S:
        return TIME_MARK_INDEFINITE
    base = hour_start(t)
    tenths = round((t - base) * 10.0)
    placed = base + tenths / 10.0
    if placed - message_t >= HOUR_S / 2 or message_t - placed > HOUR_S / 2:
        raise TimeFieldError(f'{t:.3f} is {t - message_t:+.1f} s from the message time '
                             f'{message_t:.3f}: a TimeMark places only times within half '
                             'an hour of it, or an hour and more ahead (36000)')
    return tenths % TENTHS_PER_HOUR


def decode_time_mark(mark: int, message_t: float) -> float | None:
    """POSIX time of a TimeMark in a message of time `message_t`; None for 36000 (more than an
    hour ahead) and 36001 (unknown): the caller decides the bound, nothing is invented."""
    if not 0 <= mark <= TIME_MARK_UNKNOWN:
        raise TimeFieldError(f'TimeMark {mark} is outside 0..{TIME_MARK_UNKNOWN}')
    if mark >= TIME_MARK_INDEFINITE:
        return None
    base = hour_start(message_t)
    t = base + mark / 10.0
    # the hour that puts it nearest the message time: [message - 30 min, message + 30 min)
    if t - message_t >= HOUR_S / 2:
        t -= HOUR_S
    elif message_t - t > HOUR_S / 2:
        t += HOUR_S
    return t


class ClockOffset:
    """The receiver clock against the senders' message times: the lower envelope of
    (receive time - message time) over the last `window` datagrams.

    That is the clock offset plus the fastest delivery of the window: one-way messages
    cannot tell the two apart, so the estimate errs by the channel's smallest latency
    (sub-millisecond from an OBU on the vehicle's network), never by its jitter.
    """

    def __init__(self, window: int = 32):
        if window < 1:
            raise ValueError('window must be >= 1')
        self.window = window
        self._samples: list[float] = []

    def add(self, receive_t: float, message_t: float) -> float:
        self._samples.append(receive_t - message_t)
        if len(self._samples) > self.window:
            del self._samples[0]
        return self.estimate

    @property
    def estimate(self) -> float:
        return min(self._samples) if self._samples else 0.0

    @property
    def samples(self) -> int:
        return len(self._samples)
