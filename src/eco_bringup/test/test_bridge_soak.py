"""The bridge soak, short: 60 s of dbw_ecu_sim + dbw_bridge_node at the control path's
real-time priority, with contention, and no /vehicle/odom gap over 50 ms of the bridge's own.

The 10-minute acceptance run (no gap in 10 min) is the same script, outside `make test`:
    tools/netns-run python src/eco_bringup/test/bench_bridge_soak.py --duration 600
(figures in docs/BENCHMARKS.md, "Bridge soak").
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

BENCH = str(Path(__file__).with_name('bench_bridge_soak.py'))
DURATION_S = float(os.environ.get('ECO_BRIDGE_SOAK_S', '60'))


@pytest.mark.multiprocess
@pytest.mark.slow
@pytest.mark.timeout(DURATION_S + 240)
def test_bridge_publishes_odometry_without_stalls_under_contention(isolated_net):
    # two busy processes at the same SCHED_RR level as the bridge (eco-run's
    # control_rt_priority): before the fix the receive thread queued behind them
    done = isolated_net.run(isolated_net.python(BENCH, '--duration', str(DURATION_S),
                                                '--hogs', '2'), timeout=DURATION_S + 200)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert 'error' not in result, done.stderr[-3000:]
    assert result['odom'] >= 0.9 * 100 * DURATION_S, result  # one per 10 ms frame
    assert result['bridge_gaps'] == 0, result
    assert result['bridge_exit'] in (0, -2, 130) and result['ecu_exit'] == 0, result
