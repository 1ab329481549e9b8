"""The /planning/status DiagnosticArray: one status named 'planner' per cycle."""
from __future__ import annotations

import math
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eco_common.time_util import to_time_msg

STATUS_NAME = 'planner'
KEYS = ('plugin', 'solve_ms', 'status', 'fallback', 't_arrival', 'v_arrival', 'case',
        'spat_revision', 'spat_age_ms', 'fallback_by')

# Whose fallback plan a cycle published ('fallback_by'; '' when none): the bench's own, made
# instead of the plugin's result (PlannerCycle), or one the plugin flagged itself (the
# optimization planner's analytical plan after a failed solve). The status text cannot tell
# them apart: both read 'fallback:deadline(…)' when the deadline passed.
FALLBACK_BY_BENCH = 'bench'
FALLBACK_BY_PLUGIN = 'plugin'


@dataclass(frozen=True)
class PlannerReport:
    plugin: str
    solve_ms: float
    status: str
    fallback: bool
    t_arrival: float | None
    v_arrival: float | None
    case: str
    spat_revision: int
    spat_age_ms: float | None
    level: int = 0        # DiagnosticStatus.OK / WARN / ERROR
    message: str = ''
    fallback_by: str = ''  # FALLBACK_BY_BENCH / FALLBACK_BY_PLUGIN when fallback, else ''


# The causes of a plan the bench makes instead of the plugin's (PlannerCycle): the plugin
# raised, outlived plan_deadline_ms, or returned a plan that broke the contract.
CAUSE_EXCEPTION = 'planner_exception'
CAUSE_DEADLINE = 'deadline'
CAUSE_CONTRACT = 'contract'

# Marks a status whose bench fallback itself broke the plan contract (cycle.PlannerCycle):
# 'fallback:<cause>;fallback_broke:<rule>'.
FALLBACK_BROKE = 'fallback_broke:'


def fallback_broke(status: str) -> bool:
    """Whether the bench's own fallback plan broke the contract in this cycle."""
    return any(part.startswith(FALLBACK_BROKE) for part in status.split(';')[1:])


def fallback_cause(status: str) -> str:
    """'deadline' from 'fallback:deadline(35.1ms)', 'contract' from 'fallback:contract:…';
    '' for a status that is no fallback. The one parser of fallback causes (the report's
    counts, the lockstep rows)."""
    status = status.split(';', 1)[0]
    if not status.startswith('fallback:'):
        return ''
    cause = status[len('fallback:'):]
    for sep in ('(', ':'):
        cause = cause.split(sep, 1)[0]
    return cause or 'unnamed'


def _num(x, fmt: str) -> str:
    """Fixed-point text ('' for none); absolute ROS times need ms resolution at ~1.8e9 s."""
    if x is None:
        return ''
    x = float(x)
    return format(x, fmt) if math.isfinite(x) else ''


def report_values(report: PlannerReport) -> dict[str, str]:
    """The KeyValues of /planning/status, as text (the node and the lockstep record these)."""
    return {
        'plugin': report.plugin,
        'solve_ms': _num(report.solve_ms, '.3f'),
        'status': report.status,
        'fallback': 'true' if report.fallback else 'false',
        't_arrival': _num(report.t_arrival, '.3f'),
        'v_arrival': _num(report.v_arrival, '.3f'),
        'case': report.case,
        'spat_revision': str(report.spat_revision),
        'spat_age_ms': _num(report.spat_age_ms, '.1f'),
        'fallback_by': report.fallback_by,
    }


def report_to_msg(report: PlannerReport, stamp: float) -> DiagnosticArray:
    values = report_values(report)
    msg = DiagnosticArray()
    msg.header.stamp = to_time_msg(stamp)
    msg.status = [DiagnosticStatus(
        level=bytes([report.level]), name=STATUS_NAME, message=report.message or report.status,
        hardware_id='eco_planner', values=[KeyValue(key=k, value=values[k]) for k in KEYS])]
    return msg


def msg_to_values(msg: DiagnosticArray) -> dict[str, str]:
    """The planner status KeyValues as a dict (for consumers and tests)."""
    for st in msg.status:
        if st.name == STATUS_NAME:
            return {kv.key: kv.value for kv in st.values}
    raise KeyError(f'no {STATUS_NAME!r} status in DiagnosticArray')
