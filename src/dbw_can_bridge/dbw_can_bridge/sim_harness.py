"""A simulated-time driver for EcuCore: a stand-in tracker that sends frames on a 10 ms grid.

Used by this package's tests and usable by any closed-loop test against the ECU core
(no bus, no clock): `h = SimHarness(); h.engage(); h.advance(2.0, pedal=30.0)`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from dbw_can_bridge.codec import CounterCheck, DbwCodec, Decoded
from dbw_can_bridge.ecu import EcuConfig, EcuCore
from dbw_can_bridge.profiles import load_profile
from dbw_can_bridge.protocol import Request
from dbw_can_bridge.vehicle_model import Disturbances, load_vehicle_params

PROFILE = load_profile('eco_dbw')  # the frames below are eco_dbw's
CODEC = DbwCodec()
PARAMS = load_vehicle_params()
TICK = 0.01


@dataclass
class SimHarness:
    config: EcuConfig = field(default_factory=EcuConfig)
    disturbances: Disturbances | None = None
    now: float = 0.0
    codec: DbwCodec = CODEC  # e.g. one with an authentication key

    def __post_init__(self):
        self.ecu = EcuCore(PARAMS, self.config, self.disturbances, self.codec, t0=self.now,
                           profile=PROFILE)
        self.counters = {name: self.codec.new_counter(name) for name in
                         ('THROTTLE_CMD', 'BRAKE_CMD', 'SYSTEM_CMD', 'DRIVER_OVERRIDE_TEST')}
        self.reports = []  # (time, can.Message)
        self.trace = []  # (time, VehicleState) per tick

    def frame(self, name, signals, counter=None):
        if counter is None:
            counter = self.counters[name].next()
        return self.codec.encode(name, signals, counter)

    def send(self, name, signals, counter=None):
        return self.ecu.on_frame(self.frame(name, signals, counter), self.now)

    def commands(self, pedal=0.0, decel=0.0, enable=True, clear=False):
        self.send('THROTTLE_CMD', {'PEDAL_CMD': pedal, 'ENABLE': enable, 'CLEAR': clear})
        self.send('BRAKE_CMD', {'DECEL_CMD': decel, 'ENABLE': enable, 'CLEAR': clear})

    def system(self, request=Request.NONE, clear=False):
        return self.send('SYSTEM_CMD', {'REQUEST': int(request), 'CLEAR': clear})

    def advance(self, seconds, pedal=None, decel=0.0, enable=True):
        """Step in 10 ms ticks; with pedal set, send commands every 20 ms like a tracker."""
        ticks = int(round(seconds / TICK))
        for i in range(ticks):
            if pedal is not None and i % 2 == 0:
                self.commands(pedal, decel, enable)
            self.now = round(self.now + TICK, 9)
            for msg in self.ecu.step(self.now):
                self.reports.append((self.now, msg))
            self.trace.append((self.now, self.ecu.vehicle_state))

    def engage(self):
        """The documented handshake: ENABLE=0 commands (MANUAL->READY), then an enable."""
        self.advance(0.1, pedal=0.0, enable=False)
        self.system(Request.ENABLE)
        self.advance(0.02, pedal=0.0, enable=True)

    def decoded_reports(self, name):
        check = CounterCheck()
        out = []
        for t, msg in self.reports:
            if CODEC.frame_name(msg.arbitration_id) == name:
                got = CODEC.decode(msg, check)
                if not isinstance(got, Decoded):
                    raise ValueError(f'the ECU sent a frame that does not check: {got}')
                out.append((t, got))
        return out
