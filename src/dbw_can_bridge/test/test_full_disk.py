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


@pytest.mark.skipif(not FULL.exists(), reason='no /dev/full on this system')
def test_ecu_sim_runs_on_with_its_output_on_a_full_disk(tmp_path):
    config = tmp_path / 'ecu.yaml'
    config.write_text(yaml.safe_dump({'status_period_s': 0.05}))
    argv = [sys.executable, '-m', 'dbw_can_bridge.ecu_sim', '--config', str(config),
            '--interface', 'virtual', '--channel', 'eco_full_disk', '--duration', '1.0']
    with FULL.open('w') as full:
        proc = subprocess.run(argv, stdout=full, stderr=subprocess.PIPE, text=True,
                              timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert 'Traceback' not in proc.stderr
    assert 'log writes were dropped' in proc.stderr  # counted, and said once at the end
