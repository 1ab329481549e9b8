"""Files the bench writes: atomic replacement, and one wording for a failed file operation."""
from __future__ import annotations

import errno
import os
from pathlib import Path


def atomic_write_text(path: Path, text: str, sync: bool = True):
    """Replace `path` with `text` so that a reader sees the old or the new file, never half.

    On failure (e.g. ENOSPC) the temporary file is removed and the old file stays.
    """
    path = Path(path)
    tmp = path.with_name(f'.{path.name}.tmp')
    try:
        with open(tmp, 'w') as handle:
            handle.write(text)
            handle.flush()
            if sync:
                os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise


def describe_os_error(err: OSError, what: str) -> str:
    """'ENOSPC (No space left on device) writing run.mcap in /runs/x' style text."""
    name = errno.errorcode.get(err.errno, 'OSError') if err.errno else type(err).__name__
    where = f' ({err.filename})' if err.filename else ''
    return f'{name} ({err.strerror or err}) {what}{where}'
