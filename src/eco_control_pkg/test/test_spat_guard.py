"""The tracker's stop-line guard keeps its own view of the signal (it
once trusted the same forged document as the planner).

It accepts SPaT through its own SpatTrust and remembers every red an accepted document
announced, so a later document (even a consistent one with a revision bump) cannot turn
that red green before its min_end, and the overshoot prediction still fires.
"""
from __future__ import annotations

from eco_common.params import resolve_values
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from eco_control_pkg.parameters import SPECS, make_tracker_core
from eco_control_pkg.safety import SafetyLimits, stop_line_overshoot

T_GREEN = 130.0


def red_until_green(stamp: float, revision: int = 0) -> SpatDocument:
    events = (SignalEvent('red', 100.0, T_GREEN, T_GREEN + 6.0, T_GREEN),
              SignalEvent('green', T_GREEN, T_GREEN + 30, T_GREEN + 30, T_GREEN + 30))
    return SpatDocument(1, revision, stamp, 160.0, (SignalGroup(1, events),))


def green_for_60s(stamp: float, revision: int) -> SpatDocument:
    ev = SignalEvent('green', stamp - 1.0, stamp + 60, stamp + 60, stamp + 60)
    return SpatDocument(1, revision, stamp, 160.0, (SignalGroup(1, (ev,)),))


def core(**overrides):
    return make_tracker_core(resolve_values(SPECS, overrides))


def test_a_later_consistent_green_does_not_end_an_announced_red():
    tracker = core()
    assert tracker.on_spat(red_until_green(110.0), 110.0).accepted
    assert tracker.red_phase(111.0).until == T_GREEN
    # one source, revision bumped, stamps forward: consistent, and accepted ...
    assert tracker.on_spat(green_for_60s(111.0, revision=1), 111.0).accepted
    # ... but the red announced before holds until its min_end
    red = tracker.red_phase(112.0)
    assert red is not None and red.until == T_GREEN
    # 30 m before the line at 15 m/s cannot stop at 3 m/s²: the guard reports it
    reason = stop_line_overshoot(112.0, 130.0, 15.0, red, SafetyLimits())
    assert 'predicted stop-line overshoot on red' in reason
    assert tracker.red_phase(T_GREEN + 0.1) is None  # after the red: green is believed


def test_an_inconsistent_document_is_rejected_and_the_fault_shown():
    tracker = core(spat_fault_hold=2.0)
    tracker.on_spat(red_until_green(110.0), 110.0)
    verdict = tracker.on_spat(green_for_60s(110.1, revision=0), 110.1)  # no revision bump
    assert not verdict.accepted and verdict.fault
    assert tracker.spat_trust.fault(110.5).startswith('spat_schedule_without_revision')
    assert tracker.spat.revision == 0 and tracker.red_phase(110.5).until == T_GREEN
    tracker.on_spat_publishers(2, 111.0)
    assert tracker.spat_trust.fault(111.5).startswith('spat_publishers')
    assert tracker.spat_trust.fault(113.1) == ''
