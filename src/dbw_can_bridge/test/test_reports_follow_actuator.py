"""Reports follow the actuator: every report frame states what the ECU applies.

Issue 21: after a counter-following injection of 80 % throttle (the ECU latched FAULT one
period later) THROTTLE_RPT kept reporting PEDAL_CMD 80 % for as long as the attacker
went on, while the ECU applied nothing and the output fell. The command a report states
is `EcuCore.applied_command`: the accepted command while ACTIVE, the safe stop's brake
once disengaged, 0 when the driver drives. Real EcuCore, real codec, simulated time.
"""
from __future__ import annotations

from dbw_can_bridge.protocol import EcuState, Reason
from dbw_can_bridge.sim_harness import SimHarness

CRUISE_PEDAL = 6.0
ATTACK_PEDAL = 80.0
PEDAL_LSB = 0.025   # THROTTLE_RPT PEDAL_CMD / PEDAL_OUTPUT resolution (%)
DECEL_LSB = 0.001   # BRAKE_RPT DECEL_CMD / DECEL_OUTPUT resolution (m/s²)


def _applied_per_report(h: SimHarness, seconds: float, attacker=None) -> list[tuple]:
    """Step 10 ms at a time (the tracker's 20 ms stream, `attacker(h)` after each of its
    frame pairs); per report released, (t, report signals, what the ECU applied then)."""
    rows = []
    for i in range(int(round(seconds / 0.01))):
        if i % 2 == 0:
            h.commands(CRUISE_PEDAL, 0.0)
            if attacker is not None:
                attacker(h)
        start = len(h.reports)
        h.advance(0.01)
        ecu = h.ecu
        applied = {'PEDAL_CMD': ecu.applied_command('throttle'),
                   'PEDAL_OUTPUT': ecu.vehicle.throttle_output_pct,
                   'DECEL_CMD': ecu.applied_command('brake'),
                   'DECEL_OUTPUT': ecu.vehicle.brake_output_decel, 'state': ecu.state}
        for t, msg in h.reports[start:]:
            rows.append((t, h.codec.decode(msg).signals, applied))
    return rows


def _follow_with_80_percent(h: SimHarness) -> None:
    """A frame with a valid CRC and the counter the tracker's next frame will carry."""
    counter = h.counters['THROTTLE_CMD'].value
    h.ecu.on_frame(h.frame('THROTTLE_CMD', {'PEDAL_CMD': ATTACK_PEDAL, 'ENABLE': 1}, counter),
                   h.now)


def test_after_a_counter_following_injection_throttle_rpt_falls_with_the_output():
    h = SimHarness()
    h.engage()
    h.advance(3.0, pedal=CRUISE_PEDAL)
    rows = _applied_per_report(h, 2.0, _follow_with_80_percent)
    assert h.ecu.state is EcuState.FAULT and h.ecu.reason in (Reason.COUNTER_CONFLICT,
                                                              Reason.CLEAR_REJECTED)
    # what the ECU was last asked is still the attacker's 80 %; it is not what it applies
    assert h.ecu.throttle_command.value == ATTACK_PEDAL
    throttle = [(t, sig, app) for t, sig, app in rows if 'PEDAL_CMD' in sig]
    faulted = [(t, sig, app) for t, sig, app in throttle if sig['FAULT']]
    assert len(faulted) > 80  # 20 ms reports for most of the 2 s
    for t, sig, app in throttle:
        assert abs(sig['PEDAL_CMD'] - app['PEDAL_CMD']) <= PEDAL_LSB, (t, sig)
        assert abs(sig['PEDAL_OUTPUT'] - app['PEDAL_OUTPUT']) <= PEDAL_LSB, (t, sig)
    assert all(sig['PEDAL_CMD'] == 0.0 for _t, sig, _a in faulted)
    outputs = [sig['PEDAL_OUTPUT'] for _t, sig, _a in faulted]
    assert outputs[0] > 1.0 and outputs[-1] < outputs[0] / 4  # it falls, and is reported so


def test_during_the_safe_stop_brake_rpt_states_the_brake_the_ecu_applies():
    h = SimHarness()
    h.engage()
    h.advance(3.0, pedal=CRUISE_PEDAL)
    rows = _applied_per_report(h, 2.0, _follow_with_80_percent)
    brake = [(t, sig, app) for t, sig, app in rows if 'DECEL_CMD' in sig]
    for t, sig, app in brake:
        assert abs(sig['DECEL_CMD'] - app['DECEL_CMD']) <= DECEL_LSB, (t, sig)
        assert abs(sig['DECEL_OUTPUT'] - app['DECEL_OUTPUT']) <= DECEL_LSB, (t, sig)
    # the tracker asked for no brake; the ECU's safe stop brakes, and the report says so
    assert h.ecu.brake_command.value == 0.0
    assert max(sig['DECEL_CMD'] for _t, sig, _a in brake if sig['FAULT']) > 1.0


def test_while_active_the_reports_state_the_accepted_command():
    h = SimHarness()
    h.engage()
    h.advance(1.0, pedal=CRUISE_PEDAL)
    rows = _applied_per_report(h, 1.0)
    throttle = [sig for _t, sig, _a in rows if 'PEDAL_CMD' in sig]
    assert throttle and all(sig['ENABLED'] and sig['PEDAL_CMD'] == CRUISE_PEDAL
                            for sig in throttle)
