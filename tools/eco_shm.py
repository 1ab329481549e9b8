"""Fast DDS shared-memory files an isolated run leaves in /dev/shm, and their removal.

Fast DDS's shared-memory transport keeps one segment per participant (fastrtps_<id>), one
per port (fastrtps_port<n>), their lock files (<name>_el, <name>_sl) and a named
semaphore per port (sem.fastrtps_port<n>_mutex); data sharing adds fast_datasharing_*. A
process that ends without Fast DDS's clean-up (SIGKILL, a crash, os._exit) leaves them,
and network namespaces do not separate /dev/shm: a day of runs left 180.

An isolated run removes what appeared during it, once its processes have ended, and only
what no live process still uses: a file some process maps (/proc/*/maps), or whose Fast
DDS lock file some process holds (flock; the owner's lock dies with it), stays. Files
that existed before the run are never touched, so a concurrent run or a ros2 daemon keeps
its segments.

CLI: python3 tools/eco_shm.py run -- COMMAND...  runs COMMAND (tools/netns-run does) and
cleans after it, exiting with COMMAND's code; stdlib only, so any python3 runs it.
"""
from __future__ import annotations

import fcntl
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

SHM_DIR = Path('/dev/shm')
# every name Fast DDS's shared-memory transport and data sharing create
FAST_DDS_NAME = re.compile(r'^(sem\.)?(fastrtps_|fast_datasharing)')
LOCK_SUFFIXES = ('_el', '_sl')


def fast_dds_files(shm_dir: Path = SHM_DIR) -> set[str]:
    """The names of the Fast DDS files in shm_dir now."""
    try:
        return {name for name in os.listdir(shm_dir) if FAST_DDS_NAME.match(name)}
    except OSError:
        return set()


def segment_of(name: str) -> str:
    """The segment a file belongs to: itself, or the one its lock or semaphore guards."""
    base = name[len('sem.'):] if name.startswith('sem.') else name
    base = base.removesuffix('_mutex')
    for suffix in LOCK_SUFFIXES:
        if base.endswith(suffix):
            return base[:-len(suffix)]
    return base


def lock_held(path: Path) -> bool:
    """True when some process holds a flock on path (Fast DDS's owner-alive lock)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return True  # cannot tell: treat it as in use
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def mapped_files(shm_dir: Path = SHM_DIR, proc: Path = Path('/proc')) -> set[str]:
    """Names in shm_dir that some live process has mapped."""
    prefix = str(shm_dir) + '/'
    found = set()
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            text = (entry / 'maps').read_text()
        except OSError:
            continue  # gone meanwhile, or not ours to read
        for line in text.splitlines():
            at = line.find(prefix)
            if at >= 0:
                found.add(line[at + len(prefix):].removesuffix(' (deleted)'))
    return found


def in_use_segments(names: set[str], shm_dir: Path = SHM_DIR) -> set[str]:
    """The segments among `names` that a live process maps or holds the lock of."""
    mapped = {segment_of(n) for n in mapped_files(shm_dir)}
    used = set()
    for segment in {segment_of(n) for n in names}:
        if segment in mapped or any(lock_held(shm_dir / (segment + s)) for s in LOCK_SUFFIXES):
            used.add(segment)
    return used


def remove_left_behind(before: set[str], shm_dir: Path = SHM_DIR) -> list[str]:
    """Remove the Fast DDS files created since `before` that nothing alive uses; the
    names removed."""
    new = fast_dds_files(shm_dir) - before
    used = in_use_segments(new, shm_dir)
    removed = []
    for name in sorted(new):
        if segment_of(name) in used:
            continue
        try:
            (shm_dir / name).unlink()
            removed.append(name)
        except FileNotFoundError:
            pass  # its owner's own clean-up was quicker
        except OSError as err:
            print(f'eco_shm: cannot remove {shm_dir / name}: {err.strerror}', file=sys.stderr)
    return removed


def run_and_clean(argv: list[str]) -> int:
    """Run argv, then remove the Fast DDS files it left; its exit code.

    The terminal's Ctrl-C reaches argv's process group by itself; a SIGTERM or SIGHUP to
    this process is passed on, so the clean-up still runs after argv ends.
    """
    before = fast_dds_files()
    try:
        child = subprocess.Popen(argv)
    except OSError as err:
        print(f'eco_shm: cannot run {argv[0]}: {err.strerror}', file=sys.stderr)
        return 127
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda signum, _frame: child.send_signal(signum))
    code = child.wait()
    remove_left_behind(before)
    return 128 - code if code < 0 else code


def main(argv: list[str]) -> int:
    if len(argv) < 3 or argv[:2] != ['run', '--']:
        print('usage: eco_shm.py run -- COMMAND [ARGS...]', file=sys.stderr)
        return 2
    return run_and_clean(argv[2:])


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
