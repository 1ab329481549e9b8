"""Signal plan files (YAML) for intersections other than the reference one.

    schema: eco_signal_plan/1
    intersection_id: 7
    group_id: 2
    stop_line: 120.0     # m along the approach
    red_s: 40.0
    yellow_s: 4.0
    green_s: 30.0
    red_offset_s: 0.0    # optional; red begins this long after the anchor

Unknown keys are refused (a typo must not silently fall back to a default).
"""
from __future__ import annotations

from pathlib import Path

import yaml
from eco_common.errors import FieldError

from spat_sim.signal_plan import PlanError, SignalPlan

PLAN_SCHEMA = 'eco_signal_plan/1'
REQUIRED = ('red_s', 'yellow_s', 'green_s')
OPTIONAL = ('red_offset_s', 'intersection_id', 'group_id', 'stop_line')


class PlanFileError(FieldError):
    """A plan file is unreadable or invalid; names the file, the field and the reason."""

    def __init__(self, source: str, field: str, reason: str):
        super().__init__(field, reason)
        self.args = (f'{source}: {self}',)
        self.source = source


def plan_from_mapping(obj, source: str = 'plan') -> SignalPlan:
    if not isinstance(obj, dict):
        raise PlanFileError(source, 'document', 'must be a mapping of plan fields')
    if obj.get('schema') != PLAN_SCHEMA:
        raise PlanFileError(source, 'schema',
                            f'{obj.get("schema")!r} is not {PLAN_SCHEMA!r}')
    unknown = sorted(str(k) for k in obj if k != 'schema' and k not in REQUIRED + OPTIONAL)
    if unknown:
        raise PlanFileError(source, unknown[0], 'unknown key; known keys: '
                            + ', '.join(('schema',) + REQUIRED + OPTIONAL))
    for key in REQUIRED:
        if key not in obj:
            raise PlanFileError(source, key, 'missing')
    fields = {k: obj[k] for k in REQUIRED + OPTIONAL if k in obj}
    try:
        return SignalPlan(**fields)
    except PlanError as err:
        raise PlanFileError(source, err.field, err.reason) from None


def load_plan(path: str | Path) -> SignalPlan:
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        raise PlanFileError(str(path), 'file', f'cannot read: {err.strerror or err}') from None
    except UnicodeDecodeError:
        raise PlanFileError(str(path), 'file', 'not UTF-8 text') from None
    try:
        obj = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise PlanFileError(str(path), 'file', f'not valid YAML: {err}') from None
    return plan_from_mapping(obj, str(path))
