"""The one table-cell formatter of the bench's reports (eco-eval, eco-replan, sweeps,
campaign summaries)."""
from __future__ import annotations

import math


def format_value(value, digits: int = 4) -> str:
    """A table cell: – for missing or non-finite, floats to `digits` places (one place from
    1000 on). The one cell formatter of eco-eval, sweep and campaign tables."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '–'
    if isinstance(value, float):
        return f'{value:.{digits}f}' if abs(value) < 1000 else f'{value:.1f}'
    return str(value)
