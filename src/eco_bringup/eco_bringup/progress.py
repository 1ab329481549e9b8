"""The live progress line: rich on a terminal, a plain line every few seconds otherwise."""
from __future__ import annotations

import sys
import time

from rich.console import Console
from rich.live import Live
from rich.text import Text

PHASE_STYLE = {'red': 'bold red', 'yellow': 'bold yellow', 'green': 'bold green'}


def progress_text(stage: str, elapsed: float, s: float | None, stop_line: float,
                  phase: str, to_change: float | None, v: float, plan: str, ecu: str) -> Text:
    text = Text()
    text.append(f'{stage:<8}', style='bold cyan')
    text.append(f' {elapsed:6.1f} s  ')
    if s is None:
        text.append('no odometry yet  ')
    else:
        text.append(f's {s:7.1f} m  to stop line {stop_line - s:7.1f} m  ')
    text.append(f'{phase.upper():<7}', style=PHASE_STYLE.get(phase, 'bold'))
    text.append(f' {to_change:5.1f} s to change  ' if to_change is not None else ' ' * 20)
    text.append(f'v {v:5.2f} m/s  plan {plan}  ECU {ecu or "?"}')
    return text


class ProgressLine:
    def __init__(self, console: Console | None = None, plain_every_s: float = 5.0):
        self.console = console or Console()
        self.live_mode = sys.stdout.isatty()
        self._live: Live | None = None
        self._last_plain = 0.0
        self.plain_every_s = plain_every_s

    def __enter__(self):
        if self.live_mode:
            self._live = Live(Text(''), console=self.console, refresh_per_second=8,
                              transient=False)
            self._live.__enter__()
        return self

    def update(self, text: Text) -> None:
        if self._live is not None:
            self._live.update(text)
            return
        now = time.monotonic()
        if now - self._last_plain >= self.plain_every_s:
            self._last_plain = now
            print(text.plain, flush=True)

    def note(self, message: str) -> None:
        """A line that stays (above the live line)."""
        self.console.print(message)

    def __exit__(self, *exc):
        if self._live is not None:
            self._live.__exit__(*exc)
            self._live = None
        return False
