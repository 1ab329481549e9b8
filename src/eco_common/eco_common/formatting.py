"""The one table-cell formatter of the bench's reports (eco-eval, eco-replan, sweeps,
campaign summaries), and the one "did you mean" of its error lines."""
from __future__ import annotations

import difflib
import math
from collections.abc import Iterable


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """' (did you mean a, b?)' for the known names closest to a mistyped one, else ''.

    Dotted names also match on their last part (a parameter given under the wrong prefix)."""
    known = list(known)
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
    if not close:
        leaf = name.split('.')[-1]
        close = [k for k in known if '.' in k and k.split('.')[-1] == leaf]
    return f' (did you mean {", ".join(close)}?)' if close else ''


def format_value(value, digits: int = 4) -> str:
    """A table cell: – for missing or non-finite, floats to `digits` places (one place from
    1000 on). The one cell formatter of eco-eval, sweep and campaign tables."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '–'
    if isinstance(value, float):
        return f'{value:.{digits}f}' if abs(value) < 1000 else f'{value:.1f}'
    return str(value)
