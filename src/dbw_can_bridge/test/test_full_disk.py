"""The simulated vehicle survives a full disk: its status lines are dropped, not fatal.

On main, dbw_ecu_sim exited 1 on `OSError: [Errno 28]` from its once-a-second status print
when the run directory's disk was full. /dev/full gives a real ENOSPC on every
write, as a full tmpfs does.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

FULL = Path('/dev/full')
pytestmark = pytest.mark.skipif(not FULL.exists(), reason='no /dev/full on this system')


def run_ecu_sim(tmp_path, channel: str, stderr, duration_s: float):
    """dbw_ecu_sim for `duration_s` with its stdout on the full disk."""
    config = tmp_path / 'ecu.yaml'
    config.write_text(yaml.safe_dump({'status_period_s': 0.05}))
    argv = [sys.executable, '-m', 'dbw_can_bridge.ecu_sim', '--config', str(config),
            '--interface', 'virtual', '--channel', channel, '--duration', str(duration_s)]
    with FULL.open('w') as full:
        return subprocess.run(argv, stdout=full, stderr=full if stderr is FULL else stderr,
                              text=True, timeout=60)


def test_ecu_sim_runs_on_with_its_output_on_a_full_disk(tmp_path):
    proc = run_ecu_sim(tmp_path, 'eco_full_disk', subprocess.PIPE, 1.0)
    assert proc.returncode == 0, proc.stderr
    assert 'Traceback' not in proc.stderr
    assert 'log writes were dropped' in proc.stderr  # counted, and said once at the end


def test_ecu_sim_last_line_on_a_full_disk_is_dropped_too(tmp_path):
    # eco-run puts stdout and stderr in the same log: the count of dropped lines, the last
    # thing the process writes, meets the full disk as well. On the tree before it went to
    # sys.__stderr__, past the wrapper, and the ECU sim exited 1 at every stop.
    assert run_ecu_sim(tmp_path, 'eco_full_disk_both', FULL, 0.5).returncode == 0
