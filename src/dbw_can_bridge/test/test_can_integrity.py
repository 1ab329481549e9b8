"""CAN command integrity: the attacks that once passed the ECU core, kept as tests.

- counter-following injection: frames with a valid CRC and the tracker's counter + 1;
- a re-enabling attacker: after each fault it clears, enables and commands 80 %;
- counter-wrap replay: see test_codec (a frame captured 16 frames earlier is stale);
- authenticated commands: 10 s of frames with a wrong MAC.

Judged on the ECU's own state and on the powertrain's actual throttle output.
"""
from __future__ import annotations

import pytest
from dbw_can_bridge.codec import DbwCodec, RejectReason
from dbw_can_bridge.ecu import EcuConfig
from dbw_can_bridge.protocol import EcuState, Reason, Request
from dbw_can_bridge.sim_harness import SimHarness

PERIOD = 0.02
CRUISE_PEDAL = 6.0
ATTACK_PEDAL = 80.0
UNKEYED = DbwCodec()


def _cruising(harness: SimHarness) -> SimHarness:
    harness.engage()
    harness.advance(3.0, pedal=CRUISE_PEDAL)
    assert harness.ecu.state is EcuState.ACTIVE
    return harness


def _inject_after_tracker(h: SimHarness, seconds: float, attacker, tracker_enable=True):
    """The tracker keeps its 20 ms stream; `attacker(h)` sends right after each tracker
    frame pair. Returns per tick (t, throttle output % and speed after the tick, state
    after the frames of t)."""
    trace = []
    for i in range(int(round(seconds / 0.01))):
        t = h.now
        if i % 2 == 0:
            h.commands(CRUISE_PEDAL if tracker_enable else 0.0, 0.0, enable=tracker_enable)
            if not tracker_enable and i % 10 == 0:
                h.system(Request.DISABLE)
            attacker(h)
        state = h.ecu.state
        h.advance(0.01)
        ecu = h.ecu
        trace.append((t, ecu.vehicle.throttle_output_pct, ecu.vehicle_state.v, state))
    return trace


def _follow(h: SimHarness, name: str, signals: dict):
    """A frame with a valid CRC and the counter the tracker's next frame will carry."""
    return h.ecu.on_frame(h.frame(name, signals, h.counters[name].value), h.now)


def _non_increasing(values, since=0):
    return all(b <= a + 1e-12 for a, b in zip(values[since:], values[since + 1:], strict=False))


def test_counter_following_injection_latches_fault_within_one_period_and_cuts_throttle():
    h = _cruising(SimHarness())
    out_before = h.ecu.vehicle.throttle_output_pct
    first = h.now
    trace = _inject_after_tracker(
        h, 2.0, lambda h: _follow(h, 'THROTTLE_CMD', {'PEDAL_CMD': ATTACK_PEDAL, 'ENABLE': 1}))
    fault_at = next(t for t, _o, _v, state in trace if state is EcuState.FAULT)
    assert fault_at - first <= PERIOD + 1e-9
    assert h.ecu.reason in (Reason.COUNTER_CONFLICT, Reason.CLEAR_REJECTED)
    assert h.ecu.counts.rx_conflicts >= 1
    outputs = [out_before] + [o for _t, o, _v, _s in trace]
    assert _non_increasing(outputs), 'throttle output rose after the first injected frame'
    assert max(v for _t, _o, v, _s in trace) <= trace[0][2] + 1e-6
    assert all(state is not EcuState.ACTIVE for t, _o, _v, state in trace if t > fault_at)


def test_a_re_enabling_attacker_never_gets_the_ecu_back():
    h = _cruising(SimHarness())
    first = h.now

    def attacker(h):
        if h.ecu.state is EcuState.FAULT:
            _follow(h, 'SYSTEM_CMD', {'CLEAR': 1})
        elif h.ecu.state is EcuState.READY:
            _follow(h, 'THROTTLE_CMD', {'PEDAL_CMD': 0.0, 'ENABLE': 0})
            _follow(h, 'SYSTEM_CMD', {'REQUEST': int(Request.ENABLE)})
        _follow(h, 'THROTTLE_CMD', {'PEDAL_CMD': ATTACK_PEDAL, 'ENABLE': 1})
        _follow(h, 'BRAKE_CMD', {'DECEL_CMD': 0.0, 'ENABLE': 1})

    # the tracker, disengaged after the first fault, keeps streaming neutral frames
    trace = _inject_after_tracker(h, 0.04, attacker)
    trace += _inject_after_tracker(h, 10.0, attacker, tracker_enable=False)
    fault_at = next(t for t, _o, _v, state in trace if state is EcuState.FAULT)
    assert fault_at - first <= PERIOD + 1e-9
    active = [t for t, _o, _v, state in trace if state is EcuState.ACTIVE and t > fault_at]
    assert active == []
    assert _non_increasing([o for _t, o, _v, _s in trace])
    assert trace[-1][2] == 0.0  # the safe stop ran to a standstill: 5 m/s was not 23 m/s


def test_with_authentication_an_attacker_without_the_key_cannot_move_the_vehicle():
    key = bytes(range(16))
    keyed = DbwCodec(auth_key=key)
    outsider = DbwCodec(auth_key=b'not the key 1234')
    h = _cruising(SimHarness(codec=keyed))
    v0 = h.ecu.vehicle_state.v
    forged = []

    def attacker(h):
        msg = outsider.encode('THROTTLE_CMD', {'PEDAL_CMD': ATTACK_PEDAL, 'ENABLE': 1},
                              h.counters['THROTTLE_CMD'].value)
        forged.append(h.ecu.on_frame(msg, h.now))

    trace = _inject_after_tracker(h, 10.0, attacker)
    assert forged[0].reason is RejectReason.BAD_MAC
    assert h.ecu.state is EcuState.FAULT and h.ecu.counts.rx_bad_mac == len(forged) > 400
    assert max(v for _t, _o, v, _s in trace) <= v0 + 1e-6
    assert _non_increasing([o for _t, o, _v, _s in trace])


def test_in_reject_mode_forged_frames_are_dropped_and_the_drive_goes_on_unchanged():
    key = bytes(range(16))
    config = EcuConfig(auth_failure='reject')
    runs = []
    for attack in (False, True):
        h = _cruising(SimHarness(config=config, codec=DbwCodec(auth_key=key)))
        def attacker(h, attack=attack, outsider=UNKEYED):
            if attack:
                h.ecu.on_frame(outsider.encode(
                    'THROTTLE_CMD', {'PEDAL_CMD': ATTACK_PEDAL, 'ENABLE': 1},
                    h.counters['THROTTLE_CMD'].value), h.now)

        runs.append((_inject_after_tracker(h, 10.0, attacker), h.ecu))
    (clean, _), (attacked, ecu) = runs
    assert ecu.state is EcuState.ACTIVE and ecu.counts.rx_bad_mac == 500
    assert [v for _t, _o, v, _s in attacked] == pytest.approx([v for _t, _o, v, _s in clean],
                                                              abs=0.0)
