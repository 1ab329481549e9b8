"""Fast DDS shared-memory files: an isolated run removes what its dead processes left, and
never what a live process uses (tools/eco_shm.py, IsolatedNetwork.close, tools/netns-run)."""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import eco_shm
import pytest
from eco_isolation import IsolatedNetwork

pytestmark = pytest.mark.multiprocess
ROOT = Path(__file__).resolve().parents[1]

NODE = textwrap.dedent('''
    import rclpy, sys
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node(sys.argv[1])
    node.create_publisher(String, 'shm_chatter', 10)
    node.create_subscription(String, 'shm_chatter', lambda m: None, 10)
    print('up', flush=True)
    rclpy.spin(node)
''')


def _start_node(popen, name: str) -> subprocess.Popen:
    proc = popen([sys.executable, '-c', NODE, name], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'up'
    return proc


def _files_of(proc: subprocess.Popen, before: set[str], timeout: float = 20.0) -> set[str]:
    """The Fast DDS files that appeared since `before` and that proc maps (its segments)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        mine = {eco_shm.segment_of(n) for n in _mapped_by(proc.pid)}
        files = {n for n in eco_shm.fast_dds_files() - before if eco_shm.segment_of(n) in mine}
        if any(n.startswith('fastrtps_') and not n.startswith('fastrtps_port') for n in files):
            return files
        time.sleep(0.1)
    pytest.fail(f'process {proc.pid} created no Fast DDS segment (is SHM transport off?)')


def _mapped_by(pid: int) -> set[str]:
    out = set()
    for line in Path(f'/proc/{pid}/maps').read_text().splitlines():
        if '/dev/shm/' in line:
            out.add(line.split('/dev/shm/', 1)[1])
    return out


def test_segment_names_map_to_their_segment():
    assert eco_shm.segment_of('fastrtps_0123abcd') == 'fastrtps_0123abcd'
    assert eco_shm.segment_of('fastrtps_0123abcd_el') == 'fastrtps_0123abcd'
    assert eco_shm.segment_of('fastrtps_port7411_sl') == 'fastrtps_port7411'
    assert eco_shm.segment_of('sem.fastrtps_port7411_mutex') == 'fastrtps_port7411'
    assert eco_shm.FAST_DDS_NAME.match('fast_datasharing_01.0f.aa_0.0.1.3')
    assert not eco_shm.FAST_DDS_NAME.match('lttng-ust-wait-6')


def test_a_held_lock_and_a_mapping_keep_a_file_the_rest_goes(tmp_path):
    before = eco_shm.fast_dds_files(tmp_path)
    for name in ('fastrtps_aa', 'fastrtps_aa_el', 'fastrtps_bb', 'fastrtps_bb_el',
                 'fastrtps_port9', 'sem.fastrtps_port9_mutex'):
        (tmp_path / name).write_bytes(b'\0' * 16)
    (tmp_path / 'unrelated').write_text('x')
    holder = subprocess.Popen([sys.executable, '-c', textwrap.dedent(f'''
        import fcntl, mmap, os, sys
        fd = os.open({str(tmp_path / 'fastrtps_aa_el')!r}, os.O_RDONLY)
        fcntl.flock(fd, fcntl.LOCK_EX)            # the owner of segment aa is alive
        port = open({str(tmp_path / 'fastrtps_port9')!r}, 'r+b')
        view = mmap.mmap(port.fileno(), 16)       # and port 9 is mapped by it
        print('held', flush=True)
        sys.stdin.read()
    ''')], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        fd = os.open(tmp_path / 'fastrtps_bb_el', os.O_RDONLY)
        fcntl.flock(fd, fcntl.LOCK_SH)
        fcntl.flock(fd, fcntl.LOCK_UN)  # taken and given back: not held
        os.close(fd)
        removed = eco_shm.remove_left_behind(before, tmp_path)
        assert removed == ['fastrtps_bb', 'fastrtps_bb_el']
        assert sorted(os.listdir(tmp_path)) == ['fastrtps_aa', 'fastrtps_aa_el',
                                                'fastrtps_port9', 'sem.fastrtps_port9_mutex',
                                                'unrelated']
    finally:
        holder.stdin.close()
        holder.wait(10)
    # the holder is gone: now they go too, and what existed before never does
    assert eco_shm.remove_left_behind({'fastrtps_port9', 'sem.fastrtps_port9_mutex'},
                                      tmp_path) == ['fastrtps_aa', 'fastrtps_aa_el']


def test_isolated_network_removes_a_killed_node_s_segments_and_keeps_a_live_one(tmp_path):
    """A SIGKILLed participant leaves its segment, lock and port files; close() removes
    them. A participant outside the run, started after its snapshot and still alive, keeps
    every one of its files."""
    net = IsolatedNetwork()
    concurrent = None  # another isolated run, begun after this one's snapshot
    try:
        before = eco_shm.fast_dds_files()
        victim = _start_node(net.popen, 'shm_victim')
        victim_files = _files_of(victim, before)
        net.stop(victim, signal.SIGKILL)  # no Fast DDS clean-up runs
        left = victim_files & eco_shm.fast_dds_files()
        own = {n for n in left if n.startswith('fastrtps_') and 'port' not in n}
        assert own, 'a SIGKILLed participant left no segment: nothing to test'
        before_bystander = eco_shm.fast_dds_files()
        concurrent = IsolatedNetwork()
        bystander = _start_node(concurrent.popen, 'shm_bystander')
        bystander_files = _files_of(bystander, before_bystander)
    finally:
        removed = set(net.close())
    try:
        assert own <= removed, f'left behind: {sorted(own - removed)}'
        # a port file the killed node shared with a live one (the bystander's) stays
        kept = left - removed
        assert eco_shm.in_use_segments(kept) == {eco_shm.segment_of(n) for n in kept}
        assert not (bystander_files & removed), 'removed a live process\'s file'
        assert bystander_files <= eco_shm.fast_dds_files()
    finally:
        if concurrent is not None:
            concurrent.close()  # stops the bystander and removes what it leaves


def test_netns_run_cleans_after_its_command():
    """tools/netns-run: a participant SIGKILLed inside leaves nothing once it returns."""
    before = eco_shm.fast_dds_files()
    script = NODE.replace("print('up', flush=True)",
                          "print('up', flush=True); import os; os.kill(os.getpid(), 9)")
    env = dict(os.environ, ECO_NETNS_NEW='1')  # a fresh namespace even inside one
    result = subprocess.run([str(ROOT / 'tools' / 'netns-run'), sys.executable, '-c', script,
                             'shm_netns_run'], capture_output=True, text=True, timeout=60,
                            env=env)
    assert result.returncode == 128 + signal.SIGKILL, result.stderr
    assert result.stdout.strip() == 'up'
    new = eco_shm.fast_dds_files() - before
    in_use = eco_shm.in_use_segments(new)  # e.g. another job's live participants
    assert not [n for n in new if eco_shm.segment_of(n) not in in_use], sorted(new)
