"""The check `make vcan-test` runs in its QEMU guest (tools/vcan/dbw_socketcan_check.py),
run here on a transport this machine has, so its scenario logic is part of the normal suite.

In the guest it runs over a real SocketCAN vcan0 (docs/VCAN.md); here over python-can's
udp_multicast in a private network namespace (or vcan0, where the namespace has one), from
the source trees, as the guest imports them. And `tools/vcan-test` without qemu says in one
line which make target installs it.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECK = ROOT / 'tools' / 'vcan' / 'dbw_socketcan_check.py'
MARKER = 'ECO_VCAN_RESULT '
FRAMES = 5000


def _result(stdout: str) -> dict:
    lines = [line for line in stdout.splitlines() if line.startswith(MARKER)]
    assert lines, f'no {MARKER.strip()} line:\n{stdout[-4000:]}'
    return json.loads(lines[-1][len(MARKER):])


@pytest.mark.multiprocess
@pytest.mark.slow
def test_the_vcan_guest_check_passes_on_the_host_transport(isolated_net):
    interface = 'socketcan' if 'vcan0' in isolated_net.interfaces() else 'udp_multicast'
    sources = [str(ROOT / 'src' / name) for name in
               ('dbw_can_bridge', 'eco_control_pkg', 'eco_common')]
    path = os.pathsep.join(sources + [os.environ.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    out = isolated_net.run(
        isolated_net.python(str(CHECK), '--interface', interface, '--frames', str(FRAMES),
                            '--drive-s', '2.0'),
        env={'PYTHONPATH': path}, timeout=120.0)
    result = _result(out.stdout)
    assert out.returncode == 0 and result['verdict'] == 'PASS', \
        f'{result["failures"]}\n{out.stdout[-4000:]}\n{out.stderr[-2000:]}'
    checks = {c['name']: c['pass'] for c in result['tracker']['checks']}
    assert checks == {name: True for name in (
        'ECU reports', 'engage', 'drive', 'disengage', 're-engage for the bad-CRC frame',
        'bad CRC rejected', 're-engage for the watchdog', 'watchdog trip')}
    # the ECU's own counters: exactly the injected bad CRC and watchdog trip
    counts = result['ecu']['counts']
    assert (counts['rx_bad_crc'], counts['timeouts'], counts['rx_bad_counter']) == (1, 1, 0)
    states = [state for _, state, _ in result['tracker']['transitions']]
    assert states[:3] == ['MANUAL', 'READY', 'ACTIVE']
    sink = result['throughput']['sink']
    assert (sink['received'], sink['missing'], sink['duplicates']) == (FRAMES, 0, 0)
    assert all(not count for count in result['kernel_drops'].values()), result['kernel_drops']


def test_vcan_test_without_qemu_names_the_make_target(tmp_path):
    bin_dir = tmp_path / 'bin'
    bin_dir.mkdir()
    for tool in ('bash', 'dirname'):  # what the script needs before its qemu check
        (bin_dir / tool).symlink_to(shutil.which(tool))
    out = subprocess.run([str(bin_dir / 'bash'), str(ROOT / 'tools' / 'vcan-test')],
                         env={'PATH': str(bin_dir)}, capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 2
    assert out.stdout == ''
    assert out.stderr == ("make vcan-test: qemu-system-x86_64 is not installed; "
                          "run 'make setup-vcan'\n")


def test_make_vcan_test_without_qemu_is_one_line():
    out = subprocess.run(['make', '--no-print-directory', '-C', str(ROOT), 'vcan-test',
                          'VCAN_QEMU=qemu-system-not-installed'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode != 0
    lines = out.stderr.splitlines()
    assert len(lines) == 1 and lines[0].endswith(
        "make vcan-test: qemu-system-not-installed is not installed; run 'make setup-vcan'.  "
        "Stop."), out.stderr
