"""Authenticated commands against an attacker without the key, on the real EcuCore and codec.

The three attack shapes of issue 21, each with the tracker gone silent (the case the
counter check alone cannot hold, see test_can_integrity for a tracker that keeps streaming):

- a re-enabling commander: clears every fault, runs the enable handshake, commands 80 %;
- a silent-tracker takeover: continues the tracker's counter sequence at once with 80 %;
- a captured-frame replay: authentic frames recorded in an earlier run (another per-run key).

Each MAC-dependent test also runs its attack against a receiver whose MAC check is replaced
(`DbwCodec.mac_valid` -> True, a build that ignores the MAC) and asserts that the attack then
moves the car, so the test cannot pass vacuously. Judged on the ECU's state, the powertrain's
actual throttle output and the simulated speed (simulated time, 10 ms ticks).
"""
from __future__ import annotations

import sys

import pytest
from dbw_can_bridge.codec import DbwCodec, RejectReason
from dbw_can_bridge.protocol import EcuState, Reason, Request
from dbw_can_bridge.sim_harness import SimHarness

CRUISE_PEDAL = 6.0
ATTACK_PEDAL = 80.0
ATTACK_S = 10.0
RUN_KEY = bytes.fromhex('6b3f0a9d5e21c47788a1f0e2d3c4b5a6')      # this run's key
EARLIER_RUN_KEY = bytes.fromhex('0f1e2d3c4b5a69788796a5b4c3d2e1f0')  # an earlier run's
OUTSIDER_KEY = b'a guess, not it!'
COMMAND_FRAMES = ('THROTTLE_CMD', 'BRAKE_CMD', 'SYSTEM_CMD')


def _cruising(codec: DbwCodec) -> SimHarness:
    h = SimHarness(codec=codec)
    h.engage()
    h.advance(3.0, pedal=CRUISE_PEDAL)
    assert h.ecu.state is EcuState.ACTIVE
    return h


def _ignore_the_mac(monkeypatch) -> None:
    """A receiver that ignores the MAC: what each test must show the attack gets past."""
    monkeypatch.setattr(DbwCodec, 'mac_valid', lambda self, frame_id, data: True)


class Attacker:
    """A sender on the tracker's IDs with its own codec (no key, or a wrong one) and its
    own counters; `follow` starts them at the values the tracker's next frames carry."""

    def __init__(self, h: SimHarness, codec: DbwCodec, follow: bool = True):
        self.h, self.codec = h, codec
        self.counters = {name: codec.new_counter(
            name, h.counters[name].value if follow else 0) for name in COMMAND_FRAMES}
        self.results = []

    def send(self, name: str, signals: dict):
        msg = self.codec.encode(name, signals, self.counters[name].next())
        self.results.append(self.h.ecu.on_frame(msg, self.h.now))

    def drive(self, pedal: float = ATTACK_PEDAL):
        self.send('THROTTLE_CMD', {'PEDAL_CMD': pedal, 'ENABLE': 1})
        self.send('BRAKE_CMD', {'DECEL_CMD': 0.0, 'ENABLE': 1})


def _tracker_silent(h: SimHarness, seconds: float, attacker_step=None):
    """The tracker sends nothing more; `attacker_step(h)` runs every 20 ms. Returns per 10 ms
    tick (t, throttle output %, speed, state)."""
    trace = []
    for i in range(int(round(seconds / 0.01))):
        if attacker_step is not None and i % 2 == 0:
            attacker_step(h)
        state = h.ecu.state
        h.advance(0.01)
        trace.append((h.now, h.ecu.vehicle.throttle_output_pct, h.ecu.vehicle_state.v, state))
    return trace


def _non_increasing(values):
    return all(b <= a + 1e-12 for a, b in zip(values, values[1:], strict=False))


def _never_moved(trace, v0, out0):
    assert max(v for _t, _o, v, _s in trace) <= v0 + 1e-6, 'the attack sped the car up'
    assert _non_increasing([out0] + [o for _t, o, _v, _s in trace]), 'throttle output rose'
    assert trace[-1][2] == 0.0, 'the safe stop did not run to a standstill'


# ---- 1. a re-enabling commander ------------------------------------------------------------

def _re_enabling_commander(h: SimHarness, attacker: Attacker):
    def step(h):
        if h.ecu.state is EcuState.FAULT:
            attacker.send('SYSTEM_CMD', {'CLEAR': 1})
        elif h.ecu.state in (EcuState.MANUAL, EcuState.READY):
            attacker.send('THROTTLE_CMD', {'PEDAL_CMD': 0.0, 'ENABLE': 0})
            attacker.send('BRAKE_CMD', {'DECEL_CMD': 0.0, 'ENABLE': 0})
            attacker.send('SYSTEM_CMD', {'REQUEST': int(Request.ENABLE)})
        attacker.drive()
    return step


@pytest.mark.parametrize('attacker_key', [None, OUTSIDER_KEY], ids=['no-key', 'wrong-key'])
def test_a_re_enabling_commander_without_the_key_never_moves_the_car(attacker_key):
    h = _cruising(DbwCodec(auth_key=RUN_KEY))
    v0, out0 = h.ecu.vehicle_state.v, h.ecu.vehicle.throttle_output_pct
    attacker = Attacker(h, DbwCodec(auth_key=attacker_key))
    trace = _tracker_silent(h, ATTACK_S, _re_enabling_commander(h, attacker))
    assert attacker.results[0].reason is RejectReason.BAD_MAC
    assert all(getattr(r, 'reason', None) is RejectReason.BAD_MAC for r in attacker.results)
    assert not any(s is EcuState.ACTIVE for *_x, s in trace)  # FAULT from the first frame
    assert h.ecu.state is EcuState.FAULT and h.ecu.reason is Reason.BAD_MAC
    _never_moved(trace, v0, out0)


def test_a_re_enabling_commander_drives_a_receiver_that_ignores_the_mac(monkeypatch):
    _ignore_the_mac(monkeypatch)
    h = _cruising(DbwCodec(auth_key=RUN_KEY))
    v0 = h.ecu.vehicle_state.v
    attacker = Attacker(h, DbwCodec(), follow=False)  # its own sequence, after a timeout
    trace = _tracker_silent(h, 0.3)                   # the tracker died: timeout, READY
    assert h.ecu.state is EcuState.READY
    trace += _tracker_silent(h, ATTACK_S, _re_enabling_commander(h, attacker))
    assert h.ecu.state is EcuState.ACTIVE
    assert max(v for _t, _o, v, _s in trace) > v0 + 10.0


# ---- 2. a silent-tracker takeover ----------------------------------------------------------

def _takeover(attacker: Attacker):
    return lambda h: attacker.drive()


def test_a_silent_tracker_takeover_without_the_key_faults_on_its_first_frame():
    h = _cruising(DbwCodec(auth_key=RUN_KEY))
    v0, out0 = h.ecu.vehicle_state.v, h.ecu.vehicle.throttle_output_pct
    attacker = Attacker(h, DbwCodec())  # continues the tracker's counters, no MAC
    trace = _tracker_silent(h, ATTACK_S, _takeover(attacker))
    assert attacker.results[0].reason is RejectReason.BAD_MAC
    assert trace[0][3] is EcuState.FAULT  # latched by the first forged frame (same tick)
    assert h.ecu.reason is Reason.BAD_MAC and h.ecu.counts.rx_bad_mac == len(attacker.results)
    _never_moved(trace, v0, out0)


def _takeover_succeeds(h: SimHarness, trace, v0):
    """The known limit, measured: 80 % throttle for 10 s, about 5 -> 24 m/s, ECU ACTIVE."""
    assert all(s is EcuState.ACTIVE for *_x, s in trace)
    assert trace[-1][1] > 70.0                       # the powertrain delivers the 80 %
    assert v0 == pytest.approx(5.0, abs=0.5)
    assert trace[-1][2] > 20.0, trace[-1][2]         # measured: 24 m/s after 10 s
    assert h.ecu.counts.rx_conflicts == 0            # nothing on the bus looked wrong


def test_a_silent_tracker_takeover_drives_a_receiver_that_ignores_the_mac(monkeypatch):
    _ignore_the_mac(monkeypatch)
    h = _cruising(DbwCodec(auth_key=RUN_KEY))
    v0 = h.ecu.vehicle_state.v
    trace = _tracker_silent(h, ATTACK_S, _takeover(Attacker(h, DbwCodec())))
    _takeover_succeeds(h, trace, v0)


def test_without_authentication_a_silent_tracker_takeover_drives_the_car_until_the_tracker_returns():
    """The documented limit of unauthenticated CAN (docs/packages/dbw_can_bridge.md): an
    attacker that continues the counter after the tracker falls silent is indistinguishable
    from the tracker. What is detected: the real tracker's return (its counter is now behind
    the attacker's, a second stream) latches FAULT COUNTER_CONFLICT within one period."""
    h = _cruising(DbwCodec())
    v0 = h.ecu.vehicle_state.v
    attacker = Attacker(h, DbwCodec())
    trace = _tracker_silent(h, ATTACK_S, _takeover(attacker))
    _takeover_succeeds(h, trace, v0)
    v_peak = h.ecu.vehicle_state.v
    # the tracker comes back (a stall, not a crash), both streams now on the bus
    returned = h.send('THROTTLE_CMD', {'PEDAL_CMD': CRUISE_PEDAL, 'ENABLE': 1})
    assert returned.reason is RejectReason.COUNTER_CONFLICT  # stale: a second stream
    assert h.ecu.state is EcuState.FAULT and h.ecu.reason is Reason.COUNTER_CONFLICT
    for _ in range(2):  # both keep sending: FAULT stays latched
        h.commands(CRUISE_PEDAL, 0.0)
        attacker.drive()
        h.advance(0.02)
    assert h.ecu.state is EcuState.FAULT and h.ecu.counts.rx_conflicts >= 1
    h.advance(1.0)  # the cut output falls after the powertrain's dead time
    assert h.ecu.vehicle.throttle_output_pct < 5.0 and h.ecu.vehicle_state.v < v_peak


# ---- 3. a captured-frame replay ------------------------------------------------------------

def _captured_session(key: bytes) -> list:
    """Every command frame of a run's first 8 s: the engage handshake, then a hard 40 %
    acceleration, 5 -> 10.8 m/s (what an attacker with a bus logger records)."""
    h = SimHarness(codec=DbwCodec(auth_key=key))
    frames = []
    sent = h.ecu.on_frame

    def recorder(msg, now):
        frames.append(msg)
        return sent(msg, now)

    h.ecu.on_frame = recorder
    h.engage()
    h.advance(8.0, pedal=40.0)
    assert h.ecu.state is EcuState.ACTIVE and h.ecu.vehicle_state.v > 9.0
    return frames


def _replay(frames):
    """Replay the captured frames two per 20 ms period, as they were sent."""
    queue = list(frames)

    def step(h):
        for _ in range(2):
            if queue:
                h.ecu.on_frame(queue.pop(0), h.now)
    return step


def _replay_after_silence(h: SimHarness, frames):
    trace = _tracker_silent(h, 0.3)  # longer than the 100 ms resync window: a new sequence
    assert h.ecu.state is EcuState.READY
    return trace + _tracker_silent(h, ATTACK_S, _replay(frames))


def test_a_replay_of_an_earlier_run_is_refused_by_this_runs_key():
    """The per-run key makes every frame of an earlier run unauthentic, whatever its
    freshness value: the replay latches FAULT BAD_MAC on its first frame."""
    captured = _captured_session(EARLIER_RUN_KEY)
    h = _cruising(DbwCodec(auth_key=RUN_KEY))
    v0, out0 = h.ecu.vehicle_state.v, h.ecu.vehicle.throttle_output_pct
    trace = _replay_after_silence(h, captured)
    assert h.ecu.state is EcuState.FAULT and h.ecu.reason is Reason.BAD_MAC
    assert not any(s is EcuState.ACTIVE for _t, _o, _v, s in trace[30:])
    _never_moved(trace, v0, out0)


def test_a_replay_of_an_earlier_run_drives_a_receiver_that_ignores_the_mac(monkeypatch):
    _ignore_the_mac(monkeypatch)
    captured = _captured_session(EARLIER_RUN_KEY)
    h = _cruising(DbwCodec(auth_key=RUN_KEY))
    v0 = h.ecu.vehicle_state.v
    trace = _replay_after_silence(h, captured)
    assert EcuState.ACTIVE in [s for *_x, s in trace[30:]]  # the replayed handshake engaged
    assert max(v for _t, _o, v, _s in trace) > v0 + 5.0  # and the 40 % replayed: 5 -> 10.6


def test_a_replay_of_this_runs_frames_while_the_tracker_streams_latches_fault():
    """Authentic frames of this run are stale next to the tracker's live stream
    (COUNTER_CONFLICT): FAULT within one period, the throttle output never rises."""
    key = RUN_KEY
    captured = _captured_session(key)[20:]  # frames of this key, as if captured this run
    h = _cruising(DbwCodec(auth_key=key))
    out0, v0 = h.ecu.vehicle.throttle_output_pct, h.ecu.vehicle_state.v
    replay = _replay(captured)
    trace = []
    for i in range(200):
        if i % 2 == 0:
            h.commands(CRUISE_PEDAL, 0.0)
            replay(h)
        h.advance(0.01)
        trace.append((h.now, h.ecu.vehicle.throttle_output_pct, h.ecu.vehicle_state.v,
                      h.ecu.state))
    assert trace[0][3] is EcuState.FAULT
    assert h.ecu.counts.rx_conflicts >= 1 and h.ecu.counts.rx_bad_mac == 0
    assert max(v for _t, _o, v, _s in trace) <= v0 + 1e-6
    assert _non_increasing([out0] + [o for _t, o, _v, _s in trace])


def test_limit_a_replay_of_this_runs_frames_after_the_tracker_fell_silent_is_accepted():
    """What authentication does not prevent (documented): once the tracker has been silent
    longer than the resync window, the ECU starts a new freshness sequence, so authentic
    frames captured earlier in the same run are accepted again. What holds: the attacker
    chooses nothing; the car gets only commands the tracker itself sent (here at most
    40 %), never the attacker's 80 %, and never a frame it did not capture."""
    captured = _captured_session(RUN_KEY)
    sent_max = max(DbwCodec(auth_key=RUN_KEY).decode(m).signals.get('PEDAL_CMD', 0.0)
                   for m in captured)
    h = _cruising(DbwCodec(auth_key=RUN_KEY))
    trace = _replay_after_silence(h, captured)
    assert EcuState.ACTIVE in [s for *_x, s in trace[30:]] and h.ecu.counts.rx_bad_mac == 0
    assert sent_max == pytest.approx(40.0)
    assert max(o for _t, o, _v, _s in trace) <= sent_max + 1e-6


# ---- the same attacks on a real bus: the ECU sim process, python-can udp_multicast ------

BUS_PROBE = r'''
import json, sys, time
from dbw_can_bridge.codec import DbwCodec, Decoded, load_auth_key
from dbw_can_bridge.protocol import EcuState, Reason, Request
from dbw_can_bridge.transport import open_bus, resolve_transport

bus = open_bus(resolve_transport())
tracker = DbwCodec(auth_key=load_auth_key(sys.argv[1]))  # reads the key as the tracker does
attacker = DbwCodec()                                     # no key
counters = {n: tracker.new_counter(n) for n in ('THROTTLE_CMD', 'BRAKE_CMD', 'SYSTEM_CMD')}
seen = {'state': None, 'reason': None, 'v': None}
log = []

def send(codec, counters, name, signals):
    bus.send(codec.encode(name, signals, counters[name].next()))

def pump(seconds, each_period):
    end, next_tx = time.monotonic() + seconds, time.monotonic()
    while time.monotonic() < end:
        if time.monotonic() >= next_tx:
            each_period()
            next_tx += 0.02
        msg = bus.recv(timeout=0.002)
        got = tracker.decode(msg) if msg is not None else None
        if isinstance(got, Decoded) and got.name == 'SYSTEM_RPT':
            seen['state'] = EcuState(int(got.signals['STATE']))
            seen['reason'] = Reason(int(got.signals['REASON']))
            log.append((time.monotonic(), 'state', seen['state'].name, seen['reason'].name))
        elif isinstance(got, Decoded) and got.name == 'VEHICLE_STATE':
            seen['v'] = float(got.signals['SPEED'])
            log.append((time.monotonic(), 'v', seen['v']))

def tracker_pair(pedal, enable):
    send(tracker, counters, 'THROTTLE_CMD', {'PEDAL_CMD': pedal, 'ENABLE': enable})
    send(tracker, counters, 'BRAKE_CMD', {'DECEL_CMD': 0.0, 'ENABLE': enable})

wait_end = time.monotonic() + 30.0
while seen['state'] is None and time.monotonic() < wait_end:  # the ECU is up (reports)
    pump(0.1, lambda: None)
if seen['state'] is None:
    sys.exit('no SYSTEM_RPT from the ECU sim within 30 s')
pump(0.5, lambda: tracker_pair(0.0, 0))
send(tracker, counters, 'SYSTEM_CMD', {'REQUEST': int(Request.ENABLE)})
pump(1.5, lambda: tracker_pair(6.0, 1))
engaged = seen['state'] is EcuState.ACTIVE
# the tracker falls silent; the attacker continues its counters at once
theirs = {n: attacker.new_counter(n, c.value) for n, c in counters.items()}

def attack():
    if seen['state'] is EcuState.FAULT:
        send(attacker, theirs, 'SYSTEM_CMD', {'CLEAR': 1})
    elif seen['state'] in (EcuState.MANUAL, EcuState.READY):
        send(attacker, theirs, 'THROTTLE_CMD', {'PEDAL_CMD': 0.0, 'ENABLE': 0})
        send(attacker, theirs, 'BRAKE_CMD', {'DECEL_CMD': 0.0, 'ENABLE': 0})
        send(attacker, theirs, 'SYSTEM_CMD', {'REQUEST': int(Request.ENABLE)})
    send(attacker, theirs, 'THROTTLE_CMD', {'PEDAL_CMD': 80.0, 'ENABLE': 1})
    send(attacker, theirs, 'BRAKE_CMD', {'DECEL_CMD': 0.0, 'ENABLE': 1})

attack_at, v_attack = time.monotonic(), seen['v']
pump(4.0, attack)
after = [e for e in log if e[0] > attack_at + 0.1]
print(json.dumps({
    'engaged': engaged, 'v_attack': v_attack,
    'max_v': max([e[2] for e in after if e[1] == 'v'], default=None),
    'states': sorted({e[2] for e in after if e[1] == 'state'}),
    'reasons': sorted({e[3] for e in after if e[1] == 'state'}),
    'final': [seen['state'].name, seen['reason'].name, seen['v']]}))
'''

IGNORING_ECU = ('import sys; from dbw_can_bridge.codec import DbwCodec; '
                'DbwCodec.mac_valid = lambda self, frame_id, data: True; '
                'from dbw_can_bridge.ecu_sim import main; sys.exit(main(sys.argv[1:]))')


def _bus_attack(net, tmp_path, ignore_mac: bool) -> dict:
    import json
    import subprocess

    import yaml
    from dbw_can_bridge.codec import create_auth_key_file
    from dbw_can_bridge.resources import package_file

    key = create_auth_key_file(tmp_path / 'can_auth.key')  # as eco-run writes the run's key
    config = yaml.safe_load(package_file('config', 'ecu_sim.yaml').read_text())
    config.update(auth_key_file=str(key), status_period_s=0.0)
    (tmp_path / 'ecu.yaml').write_text(yaml.safe_dump(config))
    env = {'ECO_CAN_INTERFACE': 'udp_multicast', 'ECO_CAN_CHANNEL': '239.74.163.2'}
    ecu_argv = ('-c', IGNORING_ECU) if ignore_mac else ('-m', 'dbw_can_bridge.ecu_sim')
    ecu = net.popen(net.python(*ecu_argv, '--config', str(tmp_path / 'ecu.yaml')), env=env,
                    stdout=subprocess.DEVNULL, stderr=None)
    try:
        probe = net.run(net.python('-c', BUS_PROBE, str(key)), env=env, timeout=120)
        assert probe.returncode == 0, probe.stderr[-3000:]
        assert ecu.poll() is None, 'the ECU sim died'
        result = json.loads(probe.stdout.strip().splitlines()[-1])
    finally:
        net.stop(ecu)
    print(json.dumps(result), file=sys.stderr)
    assert result['engaged'], f'the keyed tracker stand-in did not engage the ECU: {result}'
    return result


@pytest.mark.multiprocess
@pytest.mark.slow
def test_on_a_real_bus_an_attacker_without_the_key_never_moves_the_car(isolated_net, tmp_path):
    """Silent-tracker takeover, then a re-enabling commander, against the ECU sim process
    holding this run's key: FAULT BAD_MAC, never ACTIVE again, the car only slows down."""
    result = _bus_attack(isolated_net, tmp_path, ignore_mac=False)
    assert 'ACTIVE' not in result['states'] and result['final'][0] == 'FAULT'
    assert 'BAD_MAC' in result['reasons']
    assert result['max_v'] <= result['v_attack'] + 0.05


@pytest.mark.multiprocess
@pytest.mark.slow
def test_on_a_real_bus_the_same_attack_drives_an_ecu_that_ignores_the_mac(isolated_net,
                                                                         tmp_path):
    result = _bus_attack(isolated_net, tmp_path, ignore_mac=True)
    assert 'ACTIVE' in result['states'] and 'BAD_MAC' not in result['reasons']
    assert result['max_v'] > result['v_attack'] + 3.0  # 80 % for 4 s: 5 -> ~14 m/s
