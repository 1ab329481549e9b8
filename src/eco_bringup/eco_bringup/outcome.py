"""Exit codes of eco-run, one per cause, so scripts and campaigns can tell them apart."""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class Exit(IntEnum):
    PASS = 0
    ERROR = 1              # eco-run itself failed (a bug, or the environment)
    BAD_CARD = 2           # the card or the command line is invalid
    NODE_CRASH = 3         # a process ended during the run
    ECU_FAULT = 4          # ECU FAULT, an unexpected disengage, or command timeouts
    TIMEOUT = 5            # nodes not ready, ECU never ACTIVE, or the time limit expired
    RED_LIGHT = 6          # the vehicle crossed the stop line on red or yellow
    NO_REPORT = 7          # MCAP missing or not finalised, eco-eval failed, report missing
    NETWORK_REFUSED = 8    # would send UDP multicast / DDS off an un-isolated host
    TRACKER_EMERGENCY = 9  # the tracker braked to a stop: stale plan/state, tracking error
    INTERRUPTED = 130      # Ctrl-C / SIGTERM; processes stopped in order, bag finalised


@dataclass
class Outcome:
    code: Exit
    cause: str

    @property
    def passed(self) -> bool:
        return self.code == Exit.PASS
