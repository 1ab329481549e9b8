"""A full disk drops log lines; it does not kill the process (a real ENOSPC, /dev/full)."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

FULL = Path('/dev/full')


@pytest.mark.skipif(not FULL.exists(), reason='no /dev/full on this system')
def test_prints_to_a_full_disk_are_dropped_and_counted():
    script = textwrap.dedent('''
        import sys
        from eco_common import safe_output
        safe_output.install()
        for i in range(100):
            print(f'status line {i}', flush=True)
        sys.stdout.flush()
        sys.__stderr__.write(f'alive dropped={safe_output.dropped()}\\n')
    ''')
    with FULL.open('w') as full:
        proc = subprocess.run([sys.executable, '-c', script], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert 'alive dropped=' in proc.stderr
    assert int(proc.stderr.split('dropped=')[1]) >= 100


@pytest.mark.skipif(not FULL.exists(), reason='no /dev/full on this system')
def test_without_it_the_same_print_kills_the_process():
    # the failure this guards against, shown on the same medium
    with FULL.open('w') as full:
        proc = subprocess.run([sys.executable, '-c', "print('x', flush=True)"], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=60)
    assert proc.returncode != 0 and 'No space left on device' in proc.stderr


def test_other_errors_are_not_hidden():
    from eco_common.safe_output import DroppingStream

    class Broken:
        def write(self, text):
            raise OSError(13, 'Permission denied')

        def flush(self):
            pass

    with pytest.raises(OSError):
        DroppingStream(Broken()).write('x')
