"""eco-monitor: the process that judges a test, for eco-run and for the launch file alike.

One monitor process is part of every node set (nodeset.node_set). It only listens:
odometry feeds the lifecycle (t0, red-light check on every sample, exit point, time
limit), the other topics feed readiness, the ECU and tracker checks and the progress.
What it decides it tells the runner (eco-run, or ros2 launch with eco_test.launch.py) as
event lines on stdout, `ECO_MONITOR {json}`:
  ready     every stage-0 node is up and the recorder records the graph: start stage 1
  testing   the ECU is ACTIVE: the test runs
  progress  twice a second: stage, position, speed, signal, plan, ECU state
  ending    a fault or crash: waiting for the vehicle to stand still (at most 10 s), so
            the bag shows the safe stop
  end       the outcome (the verdict); also written to <run_dir>/monitor.json; the exit
            code is its Exit
stdout is a pipe the runner reads (EventReader), not a file: the verdict and the live
progress must reach the runner when the run directory's disk is full. The runner copies
the lines into logs/monitor.log as far as the disk takes them. The runner starts and stops
the processes. It reports a crash with SIGUSR1 and asks for an interrupt with SIGINT/SIGTERM.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray
from eco_common.gap_judge import GapJudge, GapVerdict
from eco_common.lead import LeadError, msg_to_lead
from eco_common.time_util import to_sec
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from eco_bringup.lifecycle import Lifecycle, RecordedTruth
from eco_bringup.outcome import Exit, Outcome, dbw_reason, ecu_timeouts, judge_checks, tracker_note
from eco_common import topics


def diagnostics_to_dict(msg: DiagnosticArray) -> dict[str, str]:
    """All KeyValues of all statuses in one flat dict (later statuses win), plus messages."""
    out: dict[str, str] = {}
    for status in msg.status:
        if status.message:
            out.setdefault('message', status.message)
        for kv in status.values:
            out[kv.key] = kv.value
    return out


@dataclass
class Observed:
    odom_count: int = 0
    spat_count: int = 0
    spat_doc: object = None
    spat_errors: int = 0
    truth_errors: int = 0          # /spat/truth messages the judge did not take
    planning: dict = field(default_factory=dict)
    planning_count: int = 0
    control: dict = field(default_factory=dict)
    control_count: int = 0
    dbw: dict = field(default_factory=dict)
    dbw_count: int = 0
    dbw_states: list = field(default_factory=list)  # transitions (time, state)
    s: float | None = None
    v: float = 0.0
    v_peak: float = 0.0           # the highest measured speed of the run
    gaps: GapVerdict = field(default_factory=GapVerdict)   # the vehicle ahead (gap_judge)
    lead_errors: int = 0          # /perception/lead messages not in the format

    @property
    def dbw_state(self) -> str:
        return self.dbw.get('state', '')


class RunMonitor(Node):
    def __init__(self, lifecycle: Lifecycle):
        super().__init__('eco_run_monitor')
        self.lifecycle = lifecycle
        self.seen = Observed()
        self.create_subscription(Odometry, topics.ODOM, self._on_odom,
                                 topics.qos_for(topics.ODOM))
        self.create_subscription(String, topics.SPAT, self._on_spat, topics.qos_for(topics.SPAT))
        if isinstance(lifecycle.truth, RecordedTruth):
            self.create_subscription(String, topics.SPAT_TRUTH, self._on_truth,
                                     topics.qos_for(topics.SPAT_TRUTH))
        self.create_subscription(DiagnosticArray, topics.PLANNING_STATUS, self._on_planning,
                                 topics.qos_for(topics.PLANNING_STATUS))
        self.create_subscription(DiagnosticArray, topics.CONTROL_STATUS, self._on_control,
                                 topics.qos_for(topics.CONTROL_STATUS))
        self.create_subscription(DiagnosticArray, topics.DBW_STATUS, self._on_dbw,
                                 topics.qos_for(topics.DBW_STATUS))
        # the collision and gap judge, beside the red-light judge, at the odometry's rate
        self.gap_judge = GapJudge(verdict=self.seen.gaps)
        self.create_subscription(JointTrajectory, topics.LEAD, self._on_lead,
                                 topics.qos_for(topics.LEAD))

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def graph_nodes(self) -> set[str]:
        names = set()
        for name, ns in self.get_node_names_and_namespaces():
            names.add(('' if ns == '/' else ns) + '/' + name)
        return names

    def subscriber_nodes(self, topic: str) -> set[str]:
        names = set()
        for info in self.get_subscriptions_info_by_topic(topic):
            ns = info.node_namespace
            names.add(('' if ns == '/' else ns) + '/' + info.node_name)
        return names

    def _on_odom(self, msg: Odometry) -> None:
        self.seen.odom_count += 1
        s = msg.pose.pose.position.x
        v = msg.twist.twist.linear.x
        self.seen.s, self.seen.v = s, v
        self.seen.v_peak = max(self.seen.v_peak, v)
        # Every sample, from the first: the vehicle may cross s = 0 before the test starts.
        stamp = to_sec(msg.header.stamp)
        self.lifecycle.on_state(stamp if stamp > 0 else self.now_s(), s, v)
        self.gap_judge.on_state(stamp if stamp > 0 else self.now_s(), s, v)

    def _on_lead(self, msg: JointTrajectory) -> None:
        try:
            lead = msg_to_lead(msg)
        except LeadError:
            self.seen.lead_errors += 1
            return
        self.gap_judge.on_lead(lead, self.now_s(), self.seen.s, self.seen.v)

    def _on_spat(self, msg: String) -> None:
        from eco_common.spat_codec import SpatError, decode
        self.seen.spat_count += 1
        try:
            self.seen.spat_doc = decode(msg.data)
        except SpatError:
            self.seen.spat_errors += 1


    def _on_truth(self, msg: String) -> None:
        """SUMO's signal as it ran: the judge's record. A message that does not follow it
        (malformed, older, another state for a known start) is counted and dropped."""
        from eco_common.signal_truth import TruthError, decode
        try:
            message = decode(msg.data)
        except TruthError:
            self.seen.truth_errors += 1
            return
        if not message.into(self.lifecycle.truth.record):
            self.seen.truth_errors += 1

    def _on_planning(self, msg: DiagnosticArray) -> None:
        self.seen.planning_count += 1
        self.seen.planning = diagnostics_to_dict(msg)

    def _on_control(self, msg: DiagnosticArray) -> None:
        self.seen.control_count += 1
        self.seen.control = diagnostics_to_dict(msg)

    def _on_dbw(self, msg: DiagnosticArray) -> None:
        self.seen.dbw_count += 1
        values = diagnostics_to_dict(msg)
        state = values.get('state', '')
        if state and state != self.seen.dbw_state:
            self.seen.dbw_states.append((self.now_s(), state))
        self.seen.dbw = values

    def spat_phase(self) -> tuple[str, float | None]:
        """(state, seconds to its end) of the received SPaT now, for the progress line."""
        doc = self.seen.spat_doc
        if doc is None:
            return ('no SPaT', None)
        now = self.now_s()
        try:
            event = doc.group().event_at(now)
        except (KeyError, IndexError):
            return ('?', None)
        if event is None:
            return ('?', None)
        return (event.state, event.likely_end - now)


# ---- the judge ------------------------------------------------------------------------
EVENT_PREFIX = 'ECO_MONITOR '
MONITOR_FILE = 'monitor.json'
# What the recorder must be recording before the vehicle (the ECU sim) starts.
RECORDED_BEFORE_START = ('/vehicle/odom', '/spat', '/dbw/status', '/planning/status',
                         '/planning/trajectory', '/control/status')
# After a fault or a crash: keep the graph running until the vehicle has stood still this
# long, or at most ENDING_MAX_S, so the bag shows the safe stop (a bag that ends at the
# fault cannot show whether the vehicle stopped safely).
STANDSTILL_S = 1.0
STANDSTILL_SPEED = 0.05      # m/s
ENDING_MAX_S = 10.0
# A fault shows on several topics within a few status periods; the cause is judged on
# all of them after this long, not on whichever message arrived first.
SETTLE_S = 0.3
PROGRESS_PERIOD_S = 0.5
GRAPH_PERIOD_S = 0.25        # graph queries cost CPU the tracker needs at engagement


def parse_event(line: str) -> dict | None:
    """The event of one stdout line of the monitor, or None for other lines."""
    import json
    at = line.find(EVENT_PREFIX)
    if at < 0:
        return None
    try:
        event = json.loads(line[at + len(EVENT_PREFIX):])
    except ValueError:
        return None
    return event if isinstance(event, dict) and 'event' in event else None


def emit(event: str, **fields) -> None:
    import json
    # main() wraps stdout (eco_common.safe_output): a closed pipe drops the line
    print(EVENT_PREFIX + json.dumps({'event': event, **fields}, default=str), flush=True)


class EventReader:
    """The monitor's events from chunks of its stdout as they arrive; keeps the verdict."""

    def __init__(self):
        self._partial = ''
        self.verdict: dict | None = None   # the 'end' event's fields: what monitor.json holds

    def feed(self, data: bytes) -> list[dict]:
        text = self._partial + data.decode(errors='replace')
        lines = text.split('\n')
        self._partial = lines.pop()
        events = [e for e in map(parse_event, lines) if e is not None]
        for event in events:
            if event['event'] == 'end':
                self.verdict = {k: v for k, v in event.items() if k != 'event'}
        return events


def not_ready(monitor: RunMonitor, specs) -> list[str]:
    """What is still missing: ROS nodes in the graph, the recorder's subscriptions."""
    nodes = monitor.graph_nodes()
    missing = [s.name for s in specs if s.ready_check.kind == 'ros_node'
               and s.ready_check.value not in nodes]
    recorder = next((s.ready_check.value for s in specs if s.name == 'recorder'), None)
    if recorder and recorder in nodes:
        late = [t for t in RECORDED_BEFORE_START
                if recorder not in monitor.subscriber_nodes(t)]
        if late:
            missing.append(f'recorder (not yet recording {", ".join(late)})')
    return missing


def plan_text(seen: Observed) -> str:
    if not seen.planning_count:
        return 'waiting'
    p = seen.planning
    solve = p.get('solve_ms', '')
    text = f"{p.get('status', '?')} {p.get('case', '')}".strip()
    if solve:
        text += f' {float(solve):.0f} ms'
    if p.get('fallback') == 'true':
        text += ' FALLBACK'
    return text[:32]


class Standstill:
    """Has the vehicle stood still for `hold_s`? (fed with (time, speed) samples)"""

    def __init__(self, hold_s: float = STANDSTILL_S, speed: float = STANDSTILL_SPEED):
        self.hold_s, self.speed = hold_s, speed
        self.since: float | None = None

    def update(self, t: float, v: float | None) -> bool:
        if v is None or abs(v) > self.speed:
            self.since = None
            return False
        if self.since is None:
            self.since = t
        return t - self.since >= self.hold_s


class Judge:
    """Stages starting -> engaging -> testing -> (ending) -> end, on a RunMonitor."""

    def __init__(self, card, run_dir, specs, monitor: RunMonitor, clock=None):
        import time
        self.card, self.run_dir, self.monitor = card, run_dir, monitor
        self.clock = clock or time.monotonic
        self.specs = [s for s in specs if s.start_stage == 0 and s.name != 'monitor']
        self.stage = 'starting'
        self.t_start = self.clock()
        self.test_start: float | None = None
        self.baseline_timeouts: dict[str, int] = {}
        self.outcome = None               # the judged Outcome, once known
        self.pending = None               # (first seen, provisional Outcome) while settling
        self.ending_since: float | None = None
        self.standstill = Standstill()
        self.timings: dict[str, float] = {}
        self.crash_reported = False
        self.interrupted = False
        self._last_graph = self._last_progress = -1e9

    # -- inputs from signal handlers ----------------------------------------------------
    def report_crash(self) -> None:
        self.crash_reported = True

    def interrupt(self) -> None:
        self.interrupted = True

    # -- one pass ------------------------------------------------------------------------
    def step(self) -> bool:
        """Advance; True when the monitor is done (outcome final, ending over)."""
        now = self.clock()
        seen = self.monitor.seen
        limits = self.card.run.limits
        if self.interrupted and self.outcome is None:
            self.outcome = Outcome(Exit.INTERRUPTED, f'interrupted during {self.stage}')
            return True
        if self.crash_reported and self.outcome is None:
            self.outcome = Outcome(Exit.NODE_CRASH, 'node crash (reported by the runner)')
        if self.outcome is None:
            found = self._check(now, seen, limits)
            if found is not None:
                self._settle(now, found)
        if now - self._last_progress >= PROGRESS_PERIOD_S:
            self._last_progress = now
            phase, to_change = self.monitor.spat_phase()
            emit('progress', stage=self.stage, elapsed=round(now - self.t_start, 2),
                 s=seen.s, v=seen.v, stop_line=self.card.scenario.stop_line, phase=phase,
                 to_change=to_change, plan=plan_text(seen), ecu=seen.dbw_state)
        if self.outcome is None:
            return False
        if self.interrupted:
            return True
        return self._ending(now, seen)

    def _check(self, now, seen, limits):
        if self.stage in ('starting', 'engaging'):
            if now - self._last_graph < GRAPH_PERIOD_S:
                return None
            self._last_graph = now
        if self.stage == 'starting':
            missing = not_ready(self.monitor, self.specs)
            if not missing:
                self.stage = 'engaging'
                self.timings['nodes_up_s'] = round(now - self.t_start, 2)
                emit('ready', after_s=round(now - self.t_start, 2))
                return None
            return self._start_up_failure(now, seen, limits, ', '.join(missing))
        if self.stage == 'engaging':
            was_active = any(state == 'ACTIVE' for _, state in seen.dbw_states)
            if was_active and seen.dbw_state not in ('ACTIVE', ''):
                return Outcome(Exit.ECU_FAULT, 'ECU disengaged right after the tracker '
                               'engaged it: ' + dbw_reason(seen.dbw) + tracker_note(seen))
            if seen.dbw_state == 'ACTIVE':
                self.stage = 'testing'
                self.test_start = now
                self.timings['ready_s'] = round(now - self.t_start, 2)
                self.baseline_timeouts = ecu_timeouts(seen.dbw)
                emit('testing', after_s=round(now - self.t_start, 2))
                return None
            return self._start_up_failure(
                now, seen, limits,
                f'ECU state {seen.dbw_state}, never ACTIVE (the tracker enables it)'
                if seen.dbw_state else 'ecu (no ECU state on /dbw/status yet)')
        return judge_checks(self.card, self.monitor.lifecycle, seen, self.baseline_timeouts,
                           now - self.test_start)

    def _start_up_failure(self, now, seen, limits, waiting_for: str):
        """Before the test: an ECU FAULT, or the start-up time limit passed while still
        `waiting_for` something; None while neither."""
        if seen.dbw_state == 'FAULT':
            return Outcome(Exit.ECU_FAULT, 'ECU FAULT during start-up: ' + dbw_reason(seen.dbw))
        if now - self.t_start > limits.ready_s:
            return Outcome(Exit.TIMEOUT, f'start-up timeout after {limits.ready_s:.0f} s: '
                           f'waiting for {waiting_for}')
        return None

    def _settle(self, now, found):
        if found.code in (Exit.PASS, Exit.RED_LIGHT, Exit.COLLISION, Exit.TIMEOUT):
            self.outcome = found  # facts of the odometry or the clock: no race to settle
            return
        if self.pending is None:
            self.pending = now
            return
        if now - self.pending >= SETTLE_S:
            # every status has had time to arrive: the cause by priority, not arrival order
            self.outcome = found

    def _ending(self, now, seen) -> bool:
        if self.outcome.code in (Exit.PASS, Exit.TIMEOUT) and not self.crash_reported:
            return True
        if not seen.odom_count:
            return True  # the vehicle never reported: there is no stop to wait for
        if self.ending_since is None:
            self.ending_since = now
            emit('ending', cause=self.outcome.cause, max_s=ENDING_MAX_S)
        stopped = self.standstill.update(now, seen.v if seen.odom_count else None)
        if stopped:
            self.timings['standstill_after_s'] = round(now - self.ending_since, 2)
            return True
        if now - self.ending_since >= ENDING_MAX_S:
            self.timings['standstill_after_s'] = None
            return True
        return False

    def result(self) -> dict:
        lc = self.monitor.lifecycle
        if self.test_start is not None:
            self.timings['test_s'] = round(self.clock() - self.test_start, 2)
        return {'exit_code': int(self.outcome.code), 'outcome': self.outcome.code.name,
                'cause': self.outcome.cause, 'stage': self.stage, 't0': lc.t0,
                'stop_line_crossing_time': lc.crossing_time,
                'stop_line_crossing_state': lc.crossing_state,
                'stop_line_crossing_after_green_onset_s': lc.crossing_margin_s,
                'timings_s': self.timings, 'dbw_status_at_end': dict(self.monitor.seen.dbw),
                'final_speed': self.monitor.seen.v, 'envelope': self.envelope(),
                'lead': self.monitor.gap_judge.finish(self.monitor.now_s()).as_dict()
                if self.monitor.seen.gaps.lead_reports else None}

    def envelope(self) -> dict:
        """The speed limit and the tracker's envelope as the run kept them: the peak of the
        measured speed (/vehicle/odom, sensor noise included: the lockstep judges the
        vehicle model's true speed) against the tracker's v_max, and its interventions."""
        from eco_control_pkg.envelope import counts_from_status

        from eco_bringup.node_params import TRACKER, node_params
        seen = self.monitor.seen
        v_max = float(node_params(self.card)[TRACKER]['v_max'])
        return {'v_peak': round(seen.v_peak, 3), 'v_max': v_max,
                'v_over': round(max(0.0, seen.v_peak - v_max), 3),
                **counts_from_status(seen.control)}


def write_result(run_dir, result: dict) -> None:
    """monitor.json, atomically: the record of the verdict on disk. When the disk refuses
    it, a line on stderr (dropped too if that is the same disk); the runner has the
    verdict anyway, from the 'end' event on the pipe."""
    import json
    import sys
    from pathlib import Path

    from eco_common.files import atomic_write_text, describe_os_error
    text = json.dumps(result, indent=2, default=str)
    try:
        atomic_write_text(Path(run_dir) / MONITOR_FILE, text)
    except OSError as err:
        print(f'eco-monitor: cannot write {MONITOR_FILE}: '
              f'{describe_os_error(err, "in the run directory")}; the verdict is the end '
              'event on stdout', file=sys.stderr, flush=True)


def main(args=None) -> int:
    import argparse
    import os
    import signal
    import sys
    import time
    from pathlib import Path

    import rclpy
    from eco_common.shutdown import ShutdownGuard
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from eco_bringup.card import CardError, load_card
    from eco_bringup.nodeset import node_set
    from eco_common import safe_output

    safe_output.install()  # a full disk or a gone runner drops a line, never the verdict
    parser = argparse.ArgumentParser(prog='eco-monitor', description=__doc__.split('\n')[0])
    parser.add_argument('--run-dir', required=True,
                        help='run directory holding the resolved card.yaml')
    ns, _ros_args = parser.parse_known_args(sys.argv[1:] if args is None else args)
    run_dir = Path(ns.run_dir)
    try:
        card = load_card(run_dir / 'card.yaml')
        specs = node_set(card, run_dir, write=False)
    except CardError as err:
        print(f'eco-monitor: {err}', file=sys.stderr)
        return int(Exit.BAD_CARD)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # SIGUSR1: a crash, reported by the runner. Caught from here on, before rclpy starts
    # and before the guard (test_monitor_startup relies on that order): a crash reported
    # during a slow start-up (a loaded host) ended the monitor by SIGUSR1's default action,
    # with no verdict and no monitor.json.
    crash_reported = []
    signal.signal(signal.SIGUSR1, lambda *_: crash_reported.append(True))
    # SIGINT/SIGTERM: end now (interrupted); later ones are ignored.
    guard = ShutdownGuard('eco-monitor', deadline_s=5.0, raise_first=False).install()
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    truth = None
    if card.scenario.signal.source == 'sumo':  # one signal: spat_sim's SUMO, by its record
        from eco_common.signal_truth import SignalRecord
        truth = RecordedTruth(SignalRecord())
    # ROS time is wall time
    monitor = RunMonitor(Lifecycle.from_card(card, time.time(), truth))
    judge = Judge(card, run_dir, specs, monitor)
    executor = SingleThreadedExecutor()
    executor.add_node(monitor)
    try:
        while True:
            executor.spin_once(timeout_sec=0.02)
            if guard.requested:
                judge.interrupt()
            if crash_reported:
                judge.report_crash()
            if judge.step():
                break
    finally:
        result = judge.result() if judge.outcome is not None else {
            'exit_code': int(Exit.ERROR), 'outcome': 'ERROR', 'cause': 'monitor failed'}
        write_result(run_dir, result)
        emit('end', **result)
        executor.shutdown()
        monitor.destroy_node()
        rclpy.try_shutdown()
        guard.done()
        safe_output.report_dropped('eco-monitor')
    return int(result['exit_code'])


if __name__ == '__main__':
    raise SystemExit(main())
