"""libsumo on the bench's clock: the ego mirrored in, SUMO's controller read back.

`SumoIntersection` owns one SUMO simulation (libsumo runs one per process). The bench
calls `advance(now)` with its ROS time and `on_odom` with the ego's state; SUMO steps
(`step_s`, 0.1 s by default) whenever the bench's clock has passed the next step, with the
ego moved to where the bench says it is (a vehicle SUMO does not drive: its detectors see
it, its followers would brake for it). Bench time t and SUMO time τ differ by a constant:
SUMO runs `warmup_s` on its own first, so the traffic and the controller are in a
steady state, seeded; then on until the ego's next red begins, which is the bench's
`start_time` (the reference experiment starts the vehicle as its red begins: SUMO's
controller then decides how long that red lasts).

What it gives back:
- `document(now)`: the eco_spat/1 document of the ego's signal group from the actuated
  program as it runs (see `schedule`), with its revision bumped exactly when
  eco_common.spat_revision says the change needs one;
- `record`: the signal the ego's movement really showed (`SignalRecord`), the ground
  truth of the red-light judge and the evaluation; a planner is never judged against
  what SUMO predicted;
- `lead(now)`: the vehicle ahead of the ego on its lane (eco_common.lead.LeadPrediction,
  the bench's approach frame, constant-acceleration prediction), and `lead_record`, the
  lead as SUMO ran it at each step it existed (eco_common.lead.LeadSample, its SUMO id as
  vehicle_id), the ground truth of the gap judge.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

from eco_common.lead import LeadPrediction, LeadSample, predict
from eco_common.signal_truth import SignalRecord
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from eco_common.spat_revision import revision_change

from spat_sim.sumo.scenario import (
    EGO_APPROACH,
    EGO_EXIT,
    EGO_ID,
    MAJOR_ARMS,
    TLS_ID,
    BuiltScenario,
    SumoScenario,
)

GREEN, YELLOW, RED = 'green', 'yellow', 'red'
# SUMO's signal characters (sumo.dlr.de "Traffic Lights": G/g green, y yellow, r red,
# u red-yellow, o/O off) as the eco_spat/1 state of the movement.
SUMO_STATES = {'G': GREEN, 'g': GREEN, 'y': YELLOW, 'Y': YELLOW, 'r': RED, 'u': RED,
               's': 'flashing_red', 'o': 'dark', 'O': 'dark'}
HORIZON_CYCLES = 2   # a document describes the phase in force and at least two cycles more
DEFAULT_WARMUP_S = 300.0
MAJOR_APPROACHES = tuple(f'{arm}2C' for arm in MAJOR_ARMS)
EXIT_MARGIN_M = 5.0
FAULTS = ('stop', 'stall')   # the injectable faults (tests)
STALL_FOREVER_S = 3600.0   # the ego leaves SUMO this far before the end of its exit lane
# The lead's sensor range: a SUMO vehicle counts as the lead only if its rear is at most this
# far ahead of the ego's front (a radar's or camera's range; V2X reaches further).
LEAD_RANGE_M = 150.0
LEAD_SOURCE = 'sumo'
# At the bench's start the ego's approach is cleared behind its entry (start_s) and this far
# ahead of it: a vehicle SUMO drove there would overlap the ego (a collision at t = 0), or
# block its insertion, which SUMO would then delay to a place the ego has left.
ENTRY_CLEARANCE_M = 10.0


class SumoFault(RuntimeError):
    """SUMO stopped, stalled or refused a command: the run ends as a fault."""


@dataclass(frozen=True)
class ProgramPhase:
    ego_state: str
    min_s: float
    max_s: float


def _schedule(phases: list[ProgramPhase], index: int, began: float, since: float,
              now: float, likely_end_now: float, predicted: list[float],
              horizon: int) -> list[SignalEvent]:
    """The ego's events from the program as it runs (`index` in force since `began`, the
    ego's state since `since`: earlier phases may have shown it the same).

    Each program phase ends in [earliest, latest]: the phase in force no earlier than its
    minimum or now, no later than its maximum; every later one starts when its predecessor
    ends and lasts [min_s, max_s]. Consecutive phases with the same state for the ego make
    one event, written with its earliest start (eco_common.spat_revision: an event that
    starts inside its predecessor's end range starts when the predecessor ends).
    likely_end is the predictor (`predicted_end`, `predicted_durations`): the phase in
    force ends at `likely_end_now`, a later one after `predicted[k]`; each clamped to its
    range.
    """
    n = len(phases)
    lo = hi = likely = began
    spans: list[tuple[str, float, float, float, float]] = []  # state, start, lo, hi, likely
    cycle_ends = 0
    k = index
    # whole events only: past the horizon, the phases that still show the ego the last
    # event's state belong to it (a trailing red cut short would widen when the horizon
    # moves on, which is a revision)
    while cycle_ends <= horizon or phases[k].ego_state == spans[-1][0]:
        ph = phases[k]
        start = lo
        if k == index and not spans:
            lo = max(began + ph.min_s, now)
            hi = max(began + ph.max_s, lo)
            likely = min(max(likely_end_now, lo), hi)
        else:
            lo, hi = lo + ph.min_s, hi + ph.max_s
            likely = min(max(likely + predicted[k], lo), hi)
        if spans and spans[-1][0] == ph.ego_state:
            state, first, _lo, _hi, _likely = spans[-1]
            spans[-1] = (state, first, lo, hi, likely)
        else:
            spans.append((ph.ego_state, start if spans else since, lo, hi, likely))
        k = (k + 1) % n
        if k == index:
            cycle_ends += 1
    return [SignalEvent(state, _us(start), _us(lo), _us(hi), _us(likely))
            for state, start, lo, hi, likely in spans]


def _us(t: float) -> float:
    return round(t, 6)  # whole microseconds, as spat_sim's own schedule writes them


class SumoIntersection:
    """One SUMO run of `built`, stepped by the bench's clock from `start_time`."""

    def __init__(self, scenario: SumoScenario, built: BuiltScenario, start_time: float,
                 warmup_s: float = DEFAULT_WARMUP_S, ego: bool = True,
                 intersection_id: int = 1, group_id: int = 1, fault_after_s: float = 0.0,
                 fault: str = 'stop'):
        try:
            import libsumo  # the optional dependency group
        except ImportError:
            raise SumoFault('SUMO is not installed: make setup-sumo') from None
        self._sumo = libsumo
        self.scenario, self.built = scenario, built
        self.intersection_id, self.group_id = intersection_id, group_id
        self.start_time = start_time
        self.offset = start_time - warmup_s        # bench t = SUMO τ + offset (set below)
        self.step_s = scenario.step_s
        self.with_ego = ego
        self.record = SignalRecord()
        self.revision = 0
        self.revisions_needed: list[tuple[float, str]] = []
        self._last_doc: SpatDocument | None = None
        self._ego_state: tuple[float, float] | None = None   # (s, v), latest odometry
        self._ego_in = False
        self._ego_seen = False   # SUMO has inserted it (an added ego may wait to be)
        self._ego_done = False
        self.steps = 0
        self.cleared: tuple[str, ...] = ()   # vehicles removed to clear the ego's entry
        # the lead at SUMO's time (None: none ahead) and at every recorded step it existed
        self._lead: LeadSample | None = None
        self.lead_record: list[LeadSample] = []
        # fault injection (tests): this long after the start SUMO is shut down, as if its
        # simulation died (the next step then fails as any SUMO failure does), or its step
        # never returns (`fault: stall`), as a hung simulation
        if fault not in FAULTS:
            raise SumoFault(f'sumo_fault: {fault!r} is not one of {", ".join(FAULTS)}')
        self._fault_at = start_time + fault_after_s if fault_after_s > 0 else math.inf
        self._fault = fault
        try:
            libsumo.start(['sumo', '-c', str(built.config_file), '--no-step-log', 'true',
                           '--no-warnings', 'true', '--seed', str(int(scenario.seed)),
                           '--step-length', f'{scenario.step_s:g}'])
        except Exception as err:  # libsumo raises its own TraCIException / FatalTraCIError
            raise SumoFault(f'SUMO did not start: {err}') from None
        self._open = True
        logic = libsumo.trafficlight.getAllProgramLogics(TLS_ID)[0]
        link = built.ego_link
        self.program = [ProgramPhase(SUMO_STATES.get(p.state[link], RED), float(p.minDur),
                                     float(p.maxDur)) for p in logic.phases]
        self._durations: list[list[float]] = [[] for _ in self.program]
        # the major road's detectors (their actuations extend the ego's red)
        loops = libsumo.inductionloop
        self._major_loops = [d for d in loops.getIDList()
                             if loops.getLaneID(d).split('_')[0] in MAJOR_APPROACHES]
        self._phase: tuple[int, float] | None = None   # (index, began τ)
        self._ego_lanes = ego_route_lanes(libsumo.lane)
        self._recording = False
        self._observe()
        while self._tau() < warmup_s - 1e-9:
            self._step()
        # on to the ego's next red onset (a cycle or two at most: the program was checked)
        limit = self._tau() + 3 * sum(p.max_s for p in self.program)
        while True:
            before = self.program[self._phase[0]].ego_state
            self._step()
            if before != RED and self.program[self._phase[0]].ego_state == RED:
                break
            if self._tau() > limit:
                self.close()
                raise SumoFault("the program never turned the ego's movement red")
        self.offset = start_time - self._tau()
        if ego:
            self.cleared = self._clear_entry()
        self._recording = True
        self._observe()
        self._observe_lead()

    # ------------------------------------------------------------------ clock and ego
    def _tau(self) -> float:
        return float(self._sumo.simulation.getTime())

    def now(self) -> float:
        """The bench time SUMO has reached."""
        return self._tau() + self.offset

    def on_odom(self, s: float, v: float) -> None:
        self._ego_state = (float(s), max(0.0, float(v)))

    def advance(self, now: float) -> None:
        """Step SUMO until it is past the bench's `now` (by at most one step): SUMO tells a
        phase that began at τ only after its step to τ + step_s, so the signal of every
        time before SUMO's own is final (`record`), and the judge never waits for it."""
        while self.now() <= now + 1e-9:
            self._move_ego()
            self._step()

    def _step(self) -> None:
        if self._recording and self.now() >= self._fault_at and self._open:
            if self._fault == 'stall':
                time.sleep(STALL_FOREVER_S)  # the injected fault: a step that never returns
            self._sumo.close()  # the injected fault: the simulation is gone
        try:
            self._sumo.simulationStep()
        except Exception as err:
            self._open = False
            raise SumoFault(f'SUMO stopped {self._last_now - self.start_time:.1f} s after the '
                            f'start: {err}') from None
        self.steps += 1
        self._observe()
        if self._recording:
            since = self._tau() - self.step_s - 1e-9
            entries = [entered for loop in self._major_loops
                       for _vid, _length, entered, _left, _type in
                       self._sumo.inductionloop.getVehicleData(loop) if entered >= since]
            self.record.actuations.extend(round(t + self.offset, 6) for t in sorted(entries))
            self._observe_lead()

    def _observe(self) -> None:
        self._last_now = self.now()
        tls = self._sumo.trafficlight
        index = int(tls.getPhase(TLS_ID))
        began = round(self._tau() - float(tls.getSpentDuration(TLS_ID)), 6)
        if self._phase is not None and self._phase[0] != index:
            last, since = self._phase
            self._durations[last].append(began - since)
        if self._phase is None or self._phase[0] != index:
            self._phase = (index, began)
        if self._recording:
            # final up to SUMO's own time: a change at τ is told after the step to τ + step
            self.record.add(self.program[index].ego_state, round(began + self.offset, 6),
                            round(self.now(), 6))

    def _move_ego(self) -> None:
        if not self.with_ego or self._ego_done or self._ego_state is None:
            return
        s, v = self._ego_state
        vehicle = self._sumo.vehicle
        x = network_x(self.built, self.scenario, s)
        try:
            if x >= self.built.x_exit_end - EXIT_MARGIN_M:
                # past the network's end (the bench drives on): the ego leaves SUMO
                if self._ego_in and EGO_ID in vehicle.getIDList():
                    vehicle.remove(EGO_ID)
                self._ego_done = True
                return
            if not self._ego_in or EGO_ID not in vehicle.getIDList():
                if self._ego_in and self._ego_seen:
                    return  # it has left the network
                # where the ego enters now (the bench may have held it at start_s for a
                # while, the full graph's start-up): clear it again, or a vehicle that
                # arrived meanwhile blocks its insertion and then drives through it
                self.cleared += self._clear_entry(s)
            if not self._ego_in:
                vehicle.add(EGO_ID, 'ego_route', typeID='ego_type', depart='now',
                            departPos=f'{ego_lane_position(self.built, self.scenario, s):.3f}',
                            departSpeed=f'{v:.3f}')
                vehicle.setSpeedMode(EGO_ID, 0)
                vehicle.setLaneChangeMode(EGO_ID, 0)
                self._ego_in = True
                return
            if EGO_ID not in vehicle.getIDList():
                return  # not inserted yet: SUMO inserts it once its entry is clear
            self._ego_seen = True
            vehicle.moveToXY(EGO_ID, '', -1, x, self.built.y_ego_lane, 90.0, keepRoute=1)
            vehicle.setSpeed(EGO_ID, v)
        except self._sumo.TraCIException as err:
            if 'not known' in str(err) or 'is not on' in str(err):
                self._ego_done = True  # past the end of the network: nothing to mirror
                return
            raise SumoFault(f'SUMO refused the ego at s = {s:.1f} m: {err}') from None

    def _clear_entry(self, s: float | None = None) -> tuple[str, ...]:
        """Remove the vehicles on the ego's approach lane whose rear is less than
        ENTRY_CLEARANCE_M ahead of the ego's entry (`s`, default start_s), those behind it included
        (inside it, or closing on it faster than they could brake); their ids. SUMO's
        traffic is otherwise left alone: a run without the ego, or without vehicles from
        the west, is the run it was."""
        vehicle = self._sumo.vehicle
        limit = (self.scenario.start_s if s is None else s) + ENTRY_CLEARANCE_M
        gone = tuple(vid for vid in self._sumo.lane.getLastStepVehicleIDs(self._ego_lanes[0])
                     if bench_rear(self.built, self.scenario, vehicle.getPosition(vid)[0],
                                   float(vehicle.getLength(vid))) < limit)
        for vid in gone:
            vehicle.remove(vid)
        return gone

    # ------------------------------------------------------------------ the lead
    def _observe_lead(self) -> None:
        """The lead at SUMO's time, kept for `lead()` and, when there is one, recorded."""
        self._lead = self._find_lead()
        if self._lead is not None:
            self.lead_record.append(self._lead)

    def _find_lead(self) -> LeadSample | None:
        """The nearest SUMO vehicle ahead of the ego on the ego's lanes (its approach lane,
        the junction's W-E lane(s), its exit lane), its rear within LEAD_RANGE_M of the
        ego's front. A vehicle on another lane (one that turned off) does not count. The
        ego's front is SUMO's ego while it is in SUMO, else the bench's last odometry (else
        its entry, start_s). Ahead means its front is ahead of the ego's: a vehicle that
        overlaps the ego is still the lead (a collision is the judge's, not hidden)."""
        vehicle, lane = self._sumo.vehicle, self._sumo.lane
        ego_s = None
        others = []
        for lane_id in self._ego_lanes:
            for vid in lane.getLastStepVehicleIDs(lane_id):
                if vid == EGO_ID:
                    ego_s = bench_rear(self.built, self.scenario,
                                       vehicle.getPosition(vid)[0], 0.0)
                else:
                    others.append(vid)
        if not others:
            return None
        if ego_s is None:
            ego_s = self._ego_state[0] if self._ego_state is not None else self.scenario.start_s
        best: tuple[float, str, float] | None = None
        for vid in others:
            length = float(vehicle.getLength(vid))
            rear = bench_rear(self.built, self.scenario, vehicle.getPosition(vid)[0], length)
            if rear + length > ego_s and rear - ego_s <= LEAD_RANGE_M \
                    and (best is None or rear < best[0]):
                best = (rear, vid, length)
        if best is None:
            return None
        rear, vid, length = best
        return LeadSample(round(self.now(), 6), rear, float(vehicle.getSpeed(vid)),
                          float(vehicle.getAcceleration(vid)), length, vid)

    def lead(self, now: float) -> LeadPrediction | None:
        """The vehicle ahead at `now` (SUMO first brought to `now`, as by `document`): its
        state at SUMO's time (the stamp, at most a step after `now`) and a constant-
        acceleration prediction from it; None when there is none within range."""
        self.advance(now)
        got = self._lead
        if got is None:
            return None
        return predict(got.s, got.v, got.a, got.length, got.t,
                       source=f'{LEAD_SOURCE}:{got.vehicle_id}')

    # ------------------------------------------------------------------ SPaT
    def predicted_end(self, index: int, began: float, now: float, next_switch: float) -> float:
        """When the phase in force (since `began`) likely ends: the mean of its earlier
        durations that were longer than it has lasted by `now` (the conditional mean of
        the run's own record), never before SUMO's own next switch (the actuated logic's
        projection from its detectors); that switch alone when no earlier one lasted as
        long."""
        spent = now - began
        longer = [d for d in self._durations[index] if d > spent]
        return max(next_switch, began + sum(longer) / len(longer)) if longer else next_switch

    def predicted_durations(self) -> list[float]:
        """How long each phase likely lasts when it begins: its mean over the run so far
        (its minimum before the first), inside [min, max]."""
        out = []
        for ph, seen in zip(self.program, self._durations, strict=True):
            mean = sum(seen) / len(seen) if seen else ph.min_s
            out.append(min(max(mean, ph.min_s), ph.max_s))
        return out

    def document(self, now: float) -> SpatDocument:
        """The ego group's eco_spat/1 document at `now` (SUMO first brought to `now`)."""
        self.advance(now)
        index, began = self._phase
        next_switch = float(self._sumo.trafficlight.getNextSwitch(TLS_ID))
        # the ego's state in force at SUMO's time (at most a step ahead of `now`, and its
        # phase began before `now`): since when the record has it
        since = self.record.starts[-1]
        likely = self.predicted_end(index, began + self.offset, now, next_switch + self.offset)
        events = _schedule(self.program, index, began + self.offset, since, now, likely,
                           self.predicted_durations(), HORIZON_CYCLES)
        doc = SpatDocument(self.intersection_id, self.revision, _us(now),
                           self.scenario.stop_line,
                           (SignalGroup(self.group_id, tuple(events)),))
        if self._last_doc is not None:
            change = revision_change(self._last_doc, doc)
            if change:
                self.revision += 1
                self.revisions_needed.append((now, change))
                doc = replace(doc, revision=self.revision)
        self._last_doc = doc
        return doc

    def close(self) -> None:
        if self._open:
            self._open = False
            try:
                self._sumo.close()
            except Exception:  # noqa: BLE001 - closing a simulation that already died
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def ego_lane_position(built: BuiltScenario, scenario: SumoScenario, s: float) -> float:
    """Bench s (m along the approach, stop line at scenario.stop_line) as the position on
    SUMO's approach lane W2C_0, whose end is the stop line; the one mapping, tested."""
    return built.approach_lane_length - (scenario.stop_line - s)


def bench_position(built: BuiltScenario, scenario: SumoScenario, lane_pos: float) -> float:
    """The inverse of `ego_lane_position` on the approach lane."""
    return scenario.stop_line - (built.approach_lane_length - lane_pos)


def bench_rear(built: BuiltScenario, scenario: SumoScenario, x: float, length: float) -> float:
    """Bench s of the rear of a vehicle `length` long whose SUMO position (its front bumper)
    has network x `x`, on any of the ego's lanes (approach, junction, exit: they run along
    +x at y_ego_lane); length 0 gives its front, the ego's s. The one mapping, tested; on
    the approach lane it is `bench_position` of the lane position, less the length."""
    return scenario.stop_line + (x - built.x_stop_line) - length


def network_x(built: BuiltScenario, scenario: SumoScenario, s: float,
              length: float = 0.0) -> float:
    """The inverse of `bench_rear`: the network x of the front of a vehicle whose rear is at
    bench s (length 0: the front is at s, where the ego is moved to)."""
    return built.x_stop_line + (s + length - scenario.stop_line)


def ego_route_lanes(lane) -> tuple[str, ...]:
    """The ego's lanes in driving order: its approach lane, the junction's internal lane(s)
    from it to the exit lane (more than one where the junction has an internal stop), the
    exit lane; `lane` is libsumo.lane."""
    approach, exit_lane = f'{EGO_APPROACH}_0', f'{EGO_EXIT}_0'
    lanes = [approach]
    via = next((link[4] for link in lane.getLinks(approach) if link[0] == exit_lane), '')
    while via:
        lanes.append(via)
        via = next((link[4] for link in lane.getLinks(via) if link[0] == exit_lane), '')
    lanes.append(exit_lane)
    return tuple(lanes)
