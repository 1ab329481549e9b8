"""Flood the ECU core with arbitrary frames on its IDs: no crash, no unearned acceleration,
and a safe state at the end."""
import can
from dbw_can_bridge.codec import Decoded, compute_crc
from dbw_can_bridge.protocol import DriveMode, EcuState
from dbw_can_bridge.sim_harness import SimHarness
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dbw_can_bridge import protocol as p

INPUT_IDS = list(p.ECU_INPUT_IDS)
# the longest a past throttle command can still push: dead time + 5 lag constants + timeout
THROTTLE_MEMORY_S = 0.05 + 5 * 0.25 + 0.1 + 0.05

raw_frames = st.builds(
    lambda fid, data, fix_crc, ext, dlc_ok: (fid, data, fix_crc, ext, dlc_ok),
    st.sampled_from(INPUT_IDS + [0x1B2, 0x7FF, 0x000]),
    st.binary(min_size=0, max_size=8),
    st.booleans(), st.booleans(), st.booleans())

valid_frames = st.one_of(
    st.builds(lambda pedal, en, clr: ('THROTTLE_CMD', {'PEDAL_CMD': pedal, 'ENABLE': en,
                                                       'CLEAR': clr}),
              st.sampled_from([0.0, 0.0, 5.0, 40.0, 100.0]), st.booleans(), st.booleans()),
    st.builds(lambda decel, en, clr: ('BRAKE_CMD', {'DECEL_CMD': decel, 'ENABLE': en,
                                                    'CLEAR': clr}),
              st.sampled_from([0.0, 0.0, 0.5, 3.0, 8.0]), st.booleans(), st.booleans()),
    st.builds(lambda req, clr: ('SYSTEM_CMD', {'REQUEST': req, 'CLEAR': clr}),
              st.sampled_from([0, 1, 1, 2]), st.booleans()),
    st.builds(lambda ov: ('DRIVER_OVERRIDE_TEST', {'OVERRIDE': ov}), st.booleans()),
)

# a tracker's pair of valid commands, so the fuzz spends time ACTIVE with real demands
command_pairs = st.builds(
    lambda pedal, decel, en: ('pair', pedal, decel, en),
    st.sampled_from([0.0, 10.0, 60.0, 100.0]), st.sampled_from([0.0, 0.0, 1.0, 6.0]),
    st.sampled_from([True, True, False]))
single_frames = st.tuples(valid_frames, st.sampled_from(['next', 'next', 'next', 'random']),
                          st.integers(0, 15))

actions = st.lists(st.tuples(
    st.one_of(command_pairs, command_pairs, single_frames, raw_frames),
    st.sampled_from([0, 0, 10, 10, 20, 30])), min_size=1, max_size=120)


def _raw_message(fid, data, fix_crc, ext, dlc_ok):
    data = bytearray(data)
    if dlc_ok:
        data = (data + bytes(8))[:8]
    if fix_crc and len(data) == 8:
        data[7] = compute_crc(fid, data)
    return can.Message(arbitration_id=fid, data=bytes(data), is_extended_id=ext,
                       dlc=len(data))


class Watch:
    """Check the safety invariants after every 10 ms tick."""

    def __init__(self, h):
        self.h = h
        self.last_throttle_grant = -1e9  # an accepted, enabled, non-zero pedal while ACTIVE
        self.previous_safe_stop_throttle = None

    def after_frame(self, result, was_active):
        ecu = self.h.ecu
        if ecu.state is EcuState.ACTIVE and not was_active:
            # the enable rule: zero pedal, fresh commands, no override
            throttle, brake = ecu.throttle_command, ecu.brake_command
            assert throttle.value == 0.0 and not ecu.override_latched
            assert self.h.now - throttle.t <= p.COMMAND_TIMEOUT_S
            assert self.h.now - brake.t <= p.COMMAND_TIMEOUT_S
        if isinstance(result, Decoded) and result.name == 'THROTTLE_CMD' \
                and result.signals['ENABLE'] and result.signals['PEDAL_CMD'] > 0 \
                and ecu.state is EcuState.ACTIVE:
            self.last_throttle_grant = self.h.now

    def tick(self, seconds):
        for _ in range(int(round(seconds / 0.01))):
            self.h.advance(0.01)
            self.check()

    def check(self):
        ecu, now = self.h.ecu, self.h.now
        state = ecu.vehicle_state
        if ecu.drive_mode is DriveMode.DBW:
            if ecu.throttle_request > 0:
                assert ecu.state is EcuState.ACTIVE and ecu.brake_request == 0.0
                assert now - self.last_throttle_grant <= p.COMMAND_TIMEOUT_S + 0.011
        if ecu.drive_mode is DriveMode.SAFE_STOP:
            if self.previous_safe_stop_throttle is not None:
                assert ecu.throttle_request <= self.previous_safe_stop_throttle + 1e-12
            self.previous_safe_stop_throttle = ecu.throttle_request
        else:
            self.previous_safe_stop_throttle = None
        if state.a > 0.05 and ecu.drive_mode is not DriveMode.DRIVER:
            assert now - self.last_throttle_grant <= THROTTLE_MEMORY_S, \
                f'accelerating at {state.a:.3f} m/s^2 in {ecu.drive_mode} without a command'
        if ecu.held:
            assert (state.s, state.v) == (-10.0, 5.0)


@settings(max_examples=50, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(engage_first=st.booleans(), script=actions)

def test_flooding_the_ecu_never_crashes_never_accelerates_unbidden_and_ends_safe(
        engage_first, script):
    h = SimHarness()
    watch = Watch(h)
    if engage_first:
        h.engage()
        watch.last_throttle_grant = -1e9
        assert h.ecu.state is EcuState.ACTIVE
    for frame, dt_ms in script:
        if frame[0] == 'pair':
            _, pedal, decel, enable = frame
            messages = [h.frame('THROTTLE_CMD', {'PEDAL_CMD': pedal, 'ENABLE': enable}),
                        h.frame('BRAKE_CMD', {'DECEL_CMD': decel, 'ENABLE': enable})]
        elif len(frame) == 5:
            messages = [_raw_message(*frame)]
        else:
            (name, signals), mode, counter = frame
            messages = [h.frame(name, signals, None if mode == 'next' else counter)]
        for msg in messages:
            was_active = h.ecu.state is EcuState.ACTIVE
            result = h.ecu.on_frame(msg, h.now)
            watch.after_frame(result, was_active)
        watch.tick(dt_ms / 1000.0)
    # silence: the watchdog must take the car out of ACTIVE and a safe stop must finish
    watch.tick(0.15)
    ecu = h.ecu
    assert ecu.state is not EcuState.ACTIVE
    stopped_for = 0.0
    for _ in range(1200):  # at most 12 s: from 15 m/s at 2 m/s^2 a stop takes 7.5 s
        if ecu.held or ecu.drive_mode is DriveMode.DRIVER or stopped_for >= 0.5:
            break
        watch.tick(0.01)
        stopped_for = stopped_for + 0.01 if ecu.vehicle_state.v == 0.0 else 0.0
    if ecu.drive_mode is DriveMode.SAFE_STOP:
        assert ecu.vehicle_state.v == 0.0 and ecu.brake_request > 0.0
        assert ecu.throttle_request == 0.0
    else:
        assert ecu.drive_mode is DriveMode.DRIVER  # MANUAL/override: the driver has it
    # the counts the ECU reports are the ones it kept
    assert ecu.counts.rx_frames >= ecu.counts.rx_bad_crc + ecu.counts.rx_bad_counter
