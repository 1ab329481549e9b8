"""The small rclpy node inside eco-run that watches the graph during a test.

It only listens: odometry feeds the lifecycle (t0, violation check at control rate, end
condition), the other topics feed readiness, the ECU checks and the progress line.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray
from eco_common.time_util import to_sec
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import String

from eco_bringup.lifecycle import Lifecycle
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
    planning: dict = field(default_factory=dict)
    planning_count: int = 0
    control: dict = field(default_factory=dict)
    control_count: int = 0
    dbw: dict = field(default_factory=dict)
    dbw_count: int = 0
    dbw_states: list = field(default_factory=list)  # transitions (time, state)
    s: float | None = None
    v: float = 0.0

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
        self.create_subscription(DiagnosticArray, topics.PLANNING_STATUS, self._on_planning,
                                 topics.qos_for(topics.PLANNING_STATUS))
        self.create_subscription(DiagnosticArray, topics.CONTROL_STATUS, self._on_control,
                                 topics.qos_for(topics.CONTROL_STATUS))
        self.create_subscription(DiagnosticArray, topics.DBW_STATUS, self._on_dbw,
                                 topics.qos_for(topics.DBW_STATUS))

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
        # Every sample, from the first: the vehicle may cross s = 0 before the test starts.
        stamp = to_sec(msg.header.stamp)
        self.lifecycle.on_state(stamp if stamp > 0 else self.now_s(), s, v)

    def _on_spat(self, msg: String) -> None:
        from eco_common.spat_codec import SpatError, decode
        self.seen.spat_count += 1
        try:
            self.seen.spat_doc = decode(msg.data)
        except SpatError:
            self.seen.spat_errors += 1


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
