"""SPaT message time against the bench clock: MinuteOfTheYear + DSecond and TimeMark, over
the year boundary, leap years, leap seconds and the hour rollover; the clock offset."""
from __future__ import annotations

import calendar

import pytest
from v2x_bridge.utc_time import (
    TIME_MARK_INDEFINITE,
    TIME_MARK_UNKNOWN,
    ClockOffset,
    TimeFieldError,
    decode_time_mark,
    from_message_time,
    to_message_time,
    to_time_mark,
)


def utc(year, month, day, hour=0, minute=0, second=0.0) -> float:
    """POSIX time of a UTC date (fractional seconds allowed)."""
    whole = int(second)
    return calendar.timegm((year, month, day, hour, minute, whole, 0, 0, 0)) + (second - whole)


MINUTES_COMMON_YEAR = 365 * 1440
MINUTES_LEAP_YEAR = 366 * 1440
LAST_MINUTE_LEAP_YEAR = MINUTES_LEAP_YEAR - 1  # 527039


# ---- MinuteOfTheYear + DSecond -----------------------------------------------------------

@pytest.mark.parametrize('t', [
    utc(2025, 1, 1),                          # the year's first millisecond
    utc(2025, 3, 14, 15, 9, 26.535),
    utc(2025, 6, 30, 23, 59, 59.999),
    utc(2024, 2, 29, 12, 0, 0.001),           # a leap day
    utc(2024, 12, 31, 23, 59, 59.999),        # the last millisecond of a leap year
    100.25,                                   # the lockstep's clock starts at 100 s (1970)
])
def test_message_time_round_trips_to_the_millisecond(t):
    stamp = to_message_time(t)
    assert 0 <= stamp.dsecond < 60000
    back = from_message_time(stamp.moy, stamp.dsecond, near=t)
    # milliseconds are rounded down, so the message never claims a time still to come
    # (1e-6: a float of today's epoch holds a time to ~0.2 us)
    assert t - 0.001 - 1e-6 <= back <= t + 1e-9


def test_minute_and_dsecond_fields_are_what_the_standard_defines():
    stamp = to_message_time(utc(2025, 1, 2, 0, 3, 4.5))
    assert (stamp.moy, stamp.dsecond) == (1440 + 3, 4500)


def test_message_in_the_last_minute_of_the_year_read_just_after_new_year():
    sent = utc(2025, 12, 31, 23, 59, 58.0)
    stamp = to_message_time(sent)
    assert stamp.moy == MINUTES_COMMON_YEAR - 1
    # the receiver's clock is already in 2026: the message still belongs to 2025
    assert from_message_time(stamp.moy, stamp.dsecond, near=utc(2026, 1, 1, 0, 0, 1.5)) \
        == pytest.approx(sent, abs=1e-6)


def test_message_of_new_year_read_just_before_it():
    sent = utc(2026, 1, 1, 0, 0, 0.4)
    stamp = to_message_time(sent)
    assert (stamp.moy, stamp.dsecond) == (0, 400)
    # the receiver's clock is still in 2025 (slow): minute 0 is next year's, not this one's
    assert from_message_time(0, 400, near=utc(2025, 12, 31, 23, 59, 59.7)) \
        == pytest.approx(sent, abs=1e-6)


def test_minute_527039_exists_in_leap_years_only():
    assert to_message_time(utc(2024, 12, 31, 23, 59, 30.0)).moy == LAST_MINUTE_LEAP_YEAR
    assert to_message_time(utc(2025, 12, 31, 23, 59, 30.0)).moy == MINUTES_COMMON_YEAR - 1
    assert from_message_time(LAST_MINUTE_LEAP_YEAR, 30000, near=utc(2024, 12, 31, 23, 59, 31)) \
        == pytest.approx(utc(2024, 12, 31, 23, 59, 30.0), abs=1e-6)
    # read just after New Year 2025, it is the leap year 2024's last minute
    assert from_message_time(LAST_MINUTE_LEAP_YEAR, 30000, near=utc(2025, 1, 1, 0, 0, 5)) \
        == pytest.approx(utc(2024, 12, 31, 23, 59, 30.0), abs=1e-6)
    # 2023 has no such minute, and neither has 2022: 2024's is a year away, not an answer
    with pytest.raises(TimeFieldError, match='leap years only'):
        from_message_time(LAST_MINUTE_LEAP_YEAR, 30000, near=utc(2023, 12, 31, 23, 59, 31))
    with pytest.raises(TimeFieldError, match='leap years only'):
        from_message_time(LAST_MINUTE_LEAP_YEAR, 0, near=utc(2023, 7, 1))


def test_the_day_after_february_28_depends_on_the_year():
    moy = 59 * 1440  # the 60th day's first minute
    assert from_message_time(moy, 0, near=utc(2024, 3, 1)) == utc(2024, 2, 29)
    assert from_message_time(moy, 0, near=utc(2025, 3, 1)) == utc(2025, 3, 1)


@pytest.mark.parametrize('dsecond', [60000, 60500, 60999])
def test_leap_second_is_held_at_the_minutes_last_millisecond(dsecond):
    # 31 December 2016 23:59:60 (a real leap second), 2016 being a leap year
    near = utc(2016, 12, 31, 23, 59, 59.9)
    held = from_message_time(LAST_MINUTE_LEAP_YEAR, dsecond, near=near)
    # POSIX time has no 23:59:60: never backwards, never into the next minute early
    assert held == pytest.approx(utc(2016, 12, 31, 23, 59, 59.999), abs=1e-6)
    assert held < utc(2017, 1, 1)
    assert held >= from_message_time(LAST_MINUTE_LEAP_YEAR, 59999, near=near)


@pytest.mark.parametrize('dsecond, word', [(65535, 'unavailable'), (61000, 'reserved'),
                                           (65534, 'reserved'), (-1, 'reserved')])
def test_dsecond_unavailable_or_reserved_is_refused(dsecond, word):
    with pytest.raises(TimeFieldError, match=word):
        from_message_time(10, dsecond, near=utc(2025, 1, 1))


@pytest.mark.parametrize('moy', [527040, 527041, -1])
def test_moy_out_of_range_is_refused(moy):
    with pytest.raises(TimeFieldError, match='invalid'):
        from_message_time(moy, 0, near=utc(2025, 1, 1))


# ---- TimeMark -----------------------------------------------------------------------------

MESSAGE = utc(2025, 5, 20, 14, 25, 12.345)


@pytest.mark.parametrize('ahead', [-1799.0, -3.2, 0.0, 0.04, 7.7, 95.3, 1799.0])
def test_time_mark_round_trips_within_half_a_tenth(ahead):
    t = MESSAGE + ahead
    back = decode_time_mark(to_time_mark(t, MESSAGE), MESSAGE)
    assert back == pytest.approx(t, abs=0.05 + 1e-9)


def test_event_in_the_next_hour_of_a_message_at_the_end_of_the_hour():
    message = utc(2025, 5, 20, 14, 59, 50.0)
    event = utc(2025, 5, 20, 15, 0, 20.0)
    mark = to_time_mark(event, message)
    assert mark == 200  # tenths within 15:00, not within the message's hour
    assert decode_time_mark(mark, message) == pytest.approx(event, abs=1e-6)


def test_phase_that_started_in_the_previous_hour():
    message = utc(2025, 5, 20, 15, 0, 10.0)
    began = utc(2025, 5, 20, 14, 59, 40.0)
    mark = to_time_mark(began, message)
    assert mark == 35800  # 59 min 40 s into 14:00
    assert decode_time_mark(mark, message) == pytest.approx(began, abs=1e-6)


def test_rollover_across_midnight_and_new_year():
    message = utc(2025, 12, 31, 23, 59, 55.0)
    first_of_january = utc(2026, 1, 1, 0, 0, 30.0)
    mark = to_time_mark(first_of_january, message)
    assert mark == 300
    assert decode_time_mark(mark, message) == pytest.approx(first_of_january, abs=1e-6)


def test_time_rounded_up_to_the_next_hour_comes_back_in_it():
    message = utc(2025, 5, 20, 14, 59, 0.0)
    t = utc(2025, 5, 20, 14, 59, 59.97)  # rounds to 15:00:00.0, TimeMark 0
    assert to_time_mark(t, message) == 0
    assert decode_time_mark(0, message) == pytest.approx(t, abs=0.05)


@pytest.mark.parametrize('mark', range(35991, 36000))
def test_time_marks_35991_to_35999_during_a_leap_second(mark):
    # the message is sent during 23:59:60 (held at 23:59:59.999): its events of the same
    # hour's last second read as that second's tenths, those of the next hour roll over
    message = from_message_time(LAST_MINUTE_LEAP_YEAR, 60400, near=utc(2016, 12, 31, 23, 59, 59))
    assert decode_time_mark(mark, message) == pytest.approx(
        utc(2016, 12, 31, 23, 0, 0) + mark / 10.0, abs=1e-6)
    assert decode_time_mark(5, message) == pytest.approx(utc(2017, 1, 1, 0, 0, 0.5), abs=1e-6)


def test_36000_is_indefinite_and_36001_unknown_neither_is_a_time():
    assert decode_time_mark(TIME_MARK_INDEFINITE, MESSAGE) is None
    assert decode_time_mark(TIME_MARK_UNKNOWN, MESSAGE) is None


@pytest.mark.parametrize('mark', [-1, 36002, 65535])
def test_time_mark_out_of_range_is_refused(mark):
    with pytest.raises(TimeFieldError, match='outside'):
        decode_time_mark(mark, MESSAGE)


@pytest.mark.parametrize('ahead', [3600.0, 3600.05, 7200.0, 1e7])
def test_time_an_hour_or_more_ahead_is_sent_as_indefinite(ahead):
    assert to_time_mark(MESSAGE + ahead, MESSAGE) == TIME_MARK_INDEFINITE


@pytest.mark.parametrize('ahead', [1800.0, 1799.97, 2400.0, 3599.9])
def test_time_half_an_hour_to_an_hour_ahead_has_no_time_mark(ahead):
    # the receiver places a TimeMark within half an hour of the message: a mark for
    # 40 min ahead would come back 20 min before the message, so none is sent; 1799.97 s
    # rounds to 1800.0 s (the message is on a tenth), which would come back an hour early
    message = utc(2025, 5, 20, 14, 25, 12.0)
    with pytest.raises(TimeFieldError, match='half an hour'):
        to_time_mark(message + ahead, message)


def test_time_more_than_half_an_hour_before_the_message_has_no_time_mark():
    with pytest.raises(TimeFieldError, match='half an hour'):
        to_time_mark(MESSAGE - 1800.2, MESSAGE)


# ---- the receiver clock's offset ----------------------------------------------------------

def test_clock_offset_is_the_lower_envelope_of_the_window():
    offset = ClockOffset(window=4)
    assert offset.estimate == 0.0 and offset.samples == 0
    # receiver 0.8 s ahead of the sender, plus 0..30 ms of delivery jitter
    for k, delivery in enumerate([0.002, 0.030, 0.017, 0.011]):
        offset.add(100.0 + k * 0.1 + 0.8 + delivery, 100.0 + k * 0.1)
    assert offset.estimate == pytest.approx(0.802)
    # the fastest delivery leaves the window: the next fastest remains
    offset.add(101.0 + 0.8 + 0.02, 101.0)
    assert offset.samples == 4
    assert offset.estimate == pytest.approx(0.811)


def test_clock_offset_window_must_hold_a_sample():
    with pytest.raises(ValueError):
        ClockOffset(window=0)
