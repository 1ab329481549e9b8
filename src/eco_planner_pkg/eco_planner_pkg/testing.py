"""Helpers for testing planner plugins: a plugin distribution installed into a directory.

The bench's own tests and a plugin author's use them alike: what they install is a real
distribution (a module and a .dist-info with entry_points.txt), found by the registry
through importlib.metadata exactly as an installed package would be.
"""
from __future__ import annotations

from pathlib import Path

from eco_planner_pkg.registry import GROUP


def write_plugin_distribution(directory: Path, module: str, source: str,
                              entries: dict[str, str]) -> Path:
    """`module`.py holding `source`, its planners registered under the planner group as
    {name: 'module:Class'}; put `directory` on sys.path (pytest: monkeypatch.syspath_prepend)
    to install it."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / f'{module}.py').write_text(source)
    dist = directory / f'{module}-0.0.dist-info'
    dist.mkdir(exist_ok=True)
    (dist / 'METADATA').write_text(f'Metadata-Version: 2.1\nName: {module}\nVersion: 0.0\n')
    (dist / 'entry_points.txt').write_text(
        f'[{GROUP}]\n' + ''.join(f'{name} = {target}\n' for name, target in entries.items()))
    return directory


# A plugin with the five faults a third-party planner can have, ten calls each while the
# vehicle approaches the red line: it raises, returns NaN, takes 150 ms (past the node's
# 80 ms deadline), plans straight through the red, returns a 2-sample plan; otherwise it is
# the shipped analytical planner. The bench's fault tests (full graph and lockstep) run it.
FAULT_CYCLE = '''
import time
import numpy as np
from eco_common.trajectory import Trajectory
from eco_planner_pkg.plugins.analytical import AnalyticalPlanner

FAULTS = ((40, "raise"), (50, "nan"), (60, "slow"), (80, "red"), (90, "short"))


class Faulty(AnalyticalPlanner):
    name = "faultcycle"

    def configure(self, params):
        super().configure(params)
        self.calls = 0

    def plan(self, ego, signal, now):
        self.calls += 1
        fault = next((f for start, f in FAULTS if start <= self.calls < start + 10), None)
        if fault == "raise":
            raise RuntimeError("boom")
        if fault == "slow":
            time.sleep(0.15)
        plan = super().plan(ego, signal, now)
        if fault == "nan":
            plan.s[5] = float("nan")
        elif fault in ("red", "short"):
            n = 2 if fault == "short" else 400
            t = now + self.limits.dt * np.arange(n)
            v = np.full(n, max(ego.v, 5.0))
            plan = Trajectory.from_arrays(t, ego.s + v * (t - now), v, np.zeros(n), now,
                                          self.name, case="cruise", t_arrival=None,
                                          v_arrival=None, fallback=False, status="ok")
        return plan
'''


def install_fault_cycle(directory: Path) -> Path:
    """The 'faultcycle' plugin installed as a distribution under `directory` (put it on
    sys.path or PYTHONPATH)."""
    return write_plugin_distribution(directory, 'eco_faultcycle_planner', FAULT_CYCLE,
                                     {'faultcycle': 'eco_faultcycle_planner:Faulty'})


# A planner written for API 1 that knows nothing of the vehicle ahead: it cruises towards
# v_exp and stops only for the light (the shipped analytical planner's plan, called without
# the lead). The vehicles-ahead acceptance runs it beside the bench's planners: the cycle
# must call it as it was written, and the tracker's gap layer alone keeps it off the lead.
LEAD_BLIND = '''
from eco_planner_pkg.plugins.analytical import AnalyticalPlanner


class LeadBlind(AnalyticalPlanner):
    api_version = 1
    name = "leadblind"

    def plan(self, ego, signal, now):
        return super().plan(ego, signal, now)
'''


def install_lead_blind(directory: Path) -> Path:
    """The 'leadblind' plugin (API 1, no lead) installed as a distribution under
    `directory` (put it on sys.path or PYTHONPATH)."""
    return write_plugin_distribution(directory, 'eco_leadblind_planner', LEAD_BLIND,
                                     {'leadblind': 'eco_leadblind_planner:LeadBlind'})
