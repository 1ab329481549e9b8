"""The shared file helpers (atomic replacement, OS-error wording) and the table-cell formatter."""
from __future__ import annotations

import errno
import math

import pytest
from eco_common.files import atomic_write_text, describe_os_error
from eco_common.formatting import format_value


def test_atomic_write_replaces_the_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / 'monitor.json'
    path.write_text('old')
    atomic_write_text(path, 'new', sync=False)
    assert path.read_text() == 'new'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['monitor.json']


def test_a_failed_replacement_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    target = tmp_path / 'metadata.yaml'
    target.mkdir()                      # os.replace of a file onto a non-empty directory fails
    (target / 'keep').write_text('old')
    with pytest.raises(OSError):
        atomic_write_text(target, 'new')
    assert (target / 'keep').read_text() == 'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['metadata.yaml']


def test_os_errors_are_described_by_name_reason_and_file():
    err = OSError(errno.ENOSPC, 'No space left on device', '/runs/x/run.mcap')
    assert describe_os_error(err, 'writing run.mcap') == \
        'ENOSPC (No space left on device) writing run.mcap (/runs/x/run.mcap)'
    assert describe_os_error(PermissionError('denied'), 'in the run directory') == \
        'PermissionError (denied) in the run directory'


def test_table_cells():
    assert format_value(None) == format_value(math.nan) == format_value(math.inf) == '–'
    assert format_value(0.123456) == '0.1235'
    assert format_value(0.5, digits=1) == '0.5'
    assert format_value(12345.678) == '12345.7'   # one place from 1000 on
    assert format_value(7) == '7' and format_value('bench') == 'bench'
