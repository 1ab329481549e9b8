"""The real upstream `ros2 launch` on eco_test.launch.py, and what a run leaves when it ends
badly: terminal Ctrl-C, a killed recorder, a full disk. In the isolated namespace.

`ros2 launch` comes from a system ROS 2 (/opt/ros/jazzy, the Docker image and CI) or from
the vendored upstream Jazzy sources installed by `make ros2-tools` into .ros2-tools/;
without either, the launch tests are skipped with that reason. Each full-graph run takes
about 45 s on a loaded 2-core machine, so the runs are shared: one eco-run and one launch
run of the default card serve the pass, parity and report checks.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from eco_bag.bag_recover import TRUNCATED_SUFFIX
from eco_bringup.testing import run_tail
from eco_ros2 import NO_ROS2, ros2_env
from mcap.reader import make_reader

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[3]
DEFAULT = Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml'
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']
ECO_EVAL = [sys.executable, '-m', 'eco_eval.evaluate_cli']
ECO_BAG = [sys.executable, '-m', 'eco_bag.bag_cli']

needs_ros2_launch = pytest.mark.skipif(ros2_env() is None, reason=NO_ROS2)


def launch_argv(run_dir: Path, *extra: str) -> list[str]:
    return ['ros2', 'launch', 'eco_bringup', 'eco_test.launch.py', f'card:={DEFAULT}',
            f'run_dir:={run_dir}', *extra]


def run_files(run_dir: Path) -> set[str]:
    return {str(p.relative_to(run_dir)) for p in run_dir.rglob('*') if p.is_file()}


def indexed_count(path: Path) -> int:
    """Messages as the seeking reader (summary + chunk indexes) sees them, read in full."""
    with open(path, 'rb') as handle:
        reader = make_reader(handle)
        count = reader.get_summary().statistics.message_count
        assert sum(1 for _ in reader.iter_messages()) == count
    return count


def metadata_count(run_dir: Path) -> int:
    return yaml.safe_load((run_dir / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['message_count']


@pytest.fixture(scope='module')
def net():
    from eco_isolation import IsolatedNetwork, IsolationUnavailable
    try:
        network = IsolatedNetwork()
    except IsolationUnavailable as err:
        pytest.fail(str(err), pytrace=False)
    yield network
    network.close()


def _must_pass(run_dir: Path, result) -> None:
    """A shared run that failed fails in its fixture, with the run's own output, so every
    test that shares it says why."""
    if result.returncode != 0:
        pytest.fail(run_tail(run_dir, result.stdout + result.stderr), pytrace=False)


@pytest.fixture(scope='module')
def eco_run_pass(net, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('eco-run') / 'run'
    result = net.run([*ECO_RUN, str(DEFAULT), '--run-dir', str(run_dir)], timeout=400)
    _must_pass(run_dir, result)
    return run_dir, result


@pytest.fixture(scope='module')
def launch_pass(net, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('launch') / 'run'
    started = time.monotonic()
    result = net.run(launch_argv(run_dir), env=ros2_env(), timeout=400)
    _must_pass(run_dir, result)
    return run_dir, result, time.monotonic() - started


@needs_ros2_launch
@pytest.mark.timeout(420)
def test_launch_runs_a_whole_test_and_ends_by_itself(launch_pass):
    run_dir, result, _took = launch_pass
    out = result.stdout + result.stderr
    assert result.returncode == 0, run_tail(run_dir, out)
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert summary['outcome'] == 'PASS' and 'passed the exit point' in summary['cause']
    assert summary['stop_line_crossing_state'] == 'green'
    report = json.loads((run_dir / 'report.json').read_text())
    assert report, 'empty report'
    assert list(run_dir.glob('*.png')), 'no plots'
    # ordered stop, recorder last
    stops = [line.split()[1] for line in out.splitlines() if line.startswith('stopping ')]
    assert stops[-1] == 'recorder' and len(stops) >= 5, out[-3000:]
    assert indexed_count(run_dir / 'run.mcap') == metadata_count(run_dir)


@needs_ros2_launch
@pytest.mark.timeout(820)
def test_same_card_same_files_under_eco_run_and_launch(eco_run_pass, launch_pass):
    run_dir, result = eco_run_pass
    assert result.returncode == 0, run_tail(run_dir, result.stdout + result.stderr)
    launch_dir = launch_pass[0]
    assert launch_pass[1].returncode == 0
    assert run_files(run_dir) == run_files(launch_dir)
    g = [json.loads((d / 'eco-run.json').read_text()) for d in (run_dir, launch_dir)]
    assert g[0]['outcome'] == g[1]['outcome'] == 'PASS'


def _pid_of(executable: str, run_dir: Path) -> int | None:
    """The pid of the run's process that runs `executable` (a basename among the first two
    words of its command line: a console script runs as `python3 SCRIPT`) and names
    run_dir."""
    for entry in Path('/proc').iterdir():
        try:
            argv = (entry / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if any(Path(a.decode(errors='replace')).name == executable for a in argv[:2]) \
                and any(str(run_dir).encode() in a for a in argv):
            return int(entry.name)
    return None


@needs_ros2_launch
@pytest.mark.timeout(200)
@pytest.mark.parametrize('first', ['together', 'ecu_sim_first'])
def test_terminal_ctrl_c_under_launch_leaves_an_indexed_bag(net, tmp_path, first):
    """SIGINT to the whole process group 10 s in, as a terminal's Ctrl-C sends it: launch
    forwards its own SIGINT too, so every node sees two. The run is INTERRUPTED, as under
    eco-run, with no node named a crash. `ecu_sim_first`: the ECU sim (which ends within
    milliseconds of its SIGINT) has ended before launch sees the Ctrl-C, the order a loaded
    host gave in a full suite run, where the ECU sim was named a crash."""
    run_dir = tmp_path / 'ctrl-c'
    proc = net.popen(launch_argv(run_dir), env=ros2_env(), stdout=subprocess.PIPE,
                     stderr=subprocess.STDOUT, text=True)  # its own process group
    time.sleep(10.0)
    if first == 'ecu_sim_first':
        ecu = _pid_of('dbw_ecu_sim', run_dir)
        assert ecu is not None, 'no ECU sim process found'
        os.kill(ecu, signal.SIGINT)
        deadline = time.monotonic() + 2.0
        while Path(f'/proc/{ecu}').exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        # launch handles the end first (within CRASH_CONFIRM_S, the wait for a shutdown)
        time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail('ros2 launch did not end within 120 s of Ctrl-C\n' + run_tail(run_dir, out))
    count = indexed_count(run_dir / 'run.mcap')
    assert count > 0 and metadata_count(run_dir) == count, run_tail(run_dir, out)
    assert 'Traceback' not in (run_dir / 'logs' / 'recorder.log').read_text() \
        if (run_dir / 'logs' / 'recorder.log').exists() else True
    assert json.loads((run_dir / 'monitor.json').read_text())['outcome'] == 'INTERRUPTED'
    # every node ends at launch's own SIGINT before the verdict: the interrupt's ends, not a
    # crash (on the tree before, the first node to end was named a node crash)
    assert 'node crash' not in out, run_tail(run_dir, out)
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert summary['outcome'] == 'INTERRUPTED', summary


@pytest.mark.timeout(420)
def test_killed_recorder_is_recovered_and_evaluated(net, tmp_path):
    """SIGKILL of the recorder late in the run: eco-run names the crash, recovers the bag
    (at most the torn chunk lost), and eco-eval evaluates the recovered file."""
    run_dir = tmp_path / 'killed'
    proc = net.popen([*ECO_RUN, str(DEFAULT), '--run-dir', str(run_dir)],
                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    recorder_pid = None
    deadline = time.monotonic() + 200
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.5)
        meta = run_dir / 'monitor.json'
        log = run_dir / 'logs' / 'monitor.log'
        if log.is_file() and '"event": "testing"' in log.read_text(errors='replace'):
            break
    time.sleep(25.0)  # well into the test: the vehicle is near the stop line
    for pid in os.listdir('/proc'):
        if pid.isdigit():
            try:
                cmd = Path(f'/proc/{pid}/cmdline').read_bytes()
            except OSError:
                continue
            if b'eval_recorder_node' in cmd and str(run_dir).encode() in cmd:
                recorder_pid = int(pid)
    assert recorder_pid, 'recorder process not found'
    os.kill(recorder_pid, signal.SIGKILL)
    out, _ = proc.communicate(timeout=200)
    assert proc.returncode == 3, out[-3000:]  # NODE_CRASH
    assert 'recorder killed by signal SIGKILL' in out
    assert 'eco-bag recover' in out and (run_dir / f'run.mcap{TRUNCATED_SUFFIX}').is_file()
    count = indexed_count(run_dir / 'run.mcap')
    assert metadata_count(run_dir) == count > 1000
    assert f'run.mcap: {count} messages' in out  # the closing note counts the real file
    assert not meta.exists() or json.loads(meta.read_text())['outcome'] == 'NODE_CRASH'
    result = net.run([*ECO_EVAL, str(run_dir), '--no-plots'], timeout=200)
    assert result.returncode == 0, result.stderr[-2000:]
    # a second recover finds nothing to do
    again = net.run([*ECO_BAG, 'recover', str(run_dir)], timeout=60)
    assert again.returncode == 0 and 'left as it is' in again.stdout


def test_card_error_creates_nothing(tmp_path):
    """A typo in a free parameter table: the file, the key path, a suggestion; no run dir."""
    card = tmp_path / 'typo.yaml'
    card.write_text(DEFAULT.read_text() + 'tracker:\n  params:\n    kpp_s: 1.0\n')
    runs = tmp_path / 'runs'
    result = subprocess.run([*ECO_RUN, str(card), '--output-dir', str(runs)],
                            capture_output=True, text=True, timeout=60,
                            env={**os.environ, 'ECO_NETNS': '1'})
    assert result.returncode == 2, result.stderr
    assert str(card) in result.stderr and 'tracker.params.kpp_s' in result.stderr
    assert 'did you mean' in result.stderr
    assert not runs.exists()
    from eco_bringup.card import CardError
    from eco_bringup.launch_support import prepare
    with pytest.raises(CardError, match='tracker.params.kpp_s'):
        prepare(str(card), [], str(tmp_path / 'launch-run'))
    assert not (tmp_path / 'launch-run').exists()


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs (root), else skip."""
    mount = tmp_path / 'small'
    mount.mkdir()
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=2m', 'tmpfs', str(mount)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f'cannot mount a 2 MB tmpfs (needs root): {done.stderr.strip()}')
    yield mount
    subprocess.run(['umount', '-l', str(mount)], capture_output=True)


def test_too_little_space_is_refused_before_the_start(small_disk):
    result = subprocess.run([*ECO_RUN, str(DEFAULT), '--output-dir', str(small_disk)],
                            capture_output=True, text=True, timeout=60,
                            env={**os.environ, 'ECO_NETNS': '1'})
    assert result.returncode == 10, result.stderr  # DISK_FULL
    assert 'ENOSPC' in result.stderr and 'Traceback' not in result.stderr
    assert result.stderr.count('\n') == 1
    assert not any(small_disk.iterdir())


def fill_up(path: Path) -> None:
    """Take every free byte of the file system `path` is on (a file written to ENOSPC)."""
    with open(path, 'wb', buffering=0) as filler:
        with pytest.raises(OSError, match='No space left'):
            while True:
                filler.write(b'\0' * 65536)


def test_a_recorder_failure_whose_log_line_was_lost_is_still_named(small_disk, tmp_path):
    """The recorder's 'recording failed: ENOSPC' line goes to the full disk too; a recorder
    that ended with WRITE_FAILED_EXIT on a disk with no room left is named ENOSPC anyway."""
    from eco_bringup.run_cli import recording_failure
    from eval_recorder.recording import WRITE_FAILED_EXIT
    for run_dir in (small_disk / 'run', tmp_path / 'run'):
        (run_dir / 'logs').mkdir(parents=True)
        (run_dir / 'logs' / 'recorder.log').touch()
    fill_up(small_disk / 'filler')
    assert 'ENOSPC' in recording_failure(small_disk / 'run', WRITE_FAILED_EXIT)
    assert recording_failure(tmp_path / 'run', WRITE_FAILED_EXIT) == \
        f'the recorder exited with code {WRITE_FAILED_EXIT}'
    assert recording_failure(tmp_path / 'run', 0) is None


def summary_on_stderr(stderr: str) -> dict:
    """eco-run.json as eco-run prints it when the disk refuses the file."""
    return json.loads(stderr[stderr.index('{'):stderr.rindex('}') + 1])


@pytest.mark.timeout(200)
def test_disk_filling_up_during_the_run(net, small_disk, tmp_path):
    """The disk fills up mid-run (2 MB tmpfs, space check skipped). Every process keeps
    running and ends cleanly, eco-run still gets the monitor's verdict and progress (a
    pipe), names the drive outcome beside DISK_FULL, and the bag is recovered once space
    is freed. On the tree before, the ECU sim and the monitor died of their last line
    (exit 1) and eco-run said 'the monitor ended without a verdict'.

    The test fills what is left of the disk itself once the drive runs and the bag holds
    some of it: left to the run's own rate, the disk filled about 25 s in, and a drive that
    a loaded host ends earlier (an ECU timeout) never met the full disk."""
    from eco_bag.bag_reader import read_summary
    from eco_bringup.outcome import Exit
    from eval_recorder.recording import WRITE_FAILED_EXIT

    run_dir = small_disk / 'run'
    stdout, stderr = tmp_path / 'eco-run.out', tmp_path / 'eco-run.err'  # not on that disk
    with open(stdout, 'w') as out_file, open(stderr, 'w') as err_file:
        proc = net.popen([*ECO_RUN, str(DEFAULT), '--run-dir', str(run_dir),
                          '--skip-space-check', '--no-eval'], stdout=out_file, stderr=err_file)
    deadline = time.monotonic() + 90
    bag = run_dir / 'run.mcap'
    while 'ECU ACTIVE' not in stdout.read_text() or not bag.exists() \
            or bag.stat().st_size < 200_000:
        assert proc.poll() is None and time.monotonic() < deadline, stdout.read_text()
        time.sleep(0.1)
    fill_up(small_disk / 'filler')
    proc.wait(timeout=180)
    result = subprocess.CompletedProcess(proc.args, proc.returncode, stdout.read_text(),
                                         stderr.read_text())
    out = result.stdout + result.stderr
    assert result.returncode == 10, run_tail(run_dir, out)  # DISK_FULL stays the exit code
    assert 'Traceback' not in out, out[-4000:]
    summary = summary_on_stderr(result.stderr)  # the disk refused eco-run.json
    drive = summary['drive_outcome']
    # a real verdict on the drive, not "no verdict" (ERROR) and not a process that died
    assert drive not in ('ERROR', 'NODE_CRASH'), out[-3000:]
    verdict = next(line for line in result.stdout.splitlines() if line.startswith('eco-run: '
                   'FAIL'))
    assert f'FAIL (DISK_FULL; drive {drive})' in verdict, verdict
    assert f'drive outcome {drive}: {summary["drive_cause"].splitlines()[0]}' in verdict
    assert 'ENOSPC' in verdict and 'eco-bag recover' in verdict, verdict
    # every process ended cleanly at the stop: the recorder with its write-failure code,
    # the monitor with its verdict's, every other with 0
    codes = summary['stop_exit_codes']
    assert codes.pop('recorder') == WRITE_FAILED_EXIT, summary
    assert codes.pop('monitor') == Exit[drive], summary
    assert set(codes.values()) == {0}, summary
    # the live progress (a plain line every 5 s) went on to the monitor's end, after the
    # disk was full: its events reach eco-run on a pipe, not through its log on that
    # disk (before, the progress stopped when the disk filled)
    elapsed = [float(m.group(1)) for m in re.finditer(r'^(?:engaging|testing) +([\d.]+) s ',
                                                       result.stdout, re.MULTILINE)]
    timings = summary['timings_s']
    assert elapsed and max(elapsed) >= timings['ready_s'] + timings['test_s'] - 6.0, \
        (timings, result.stdout[-3000:])

    # the torn bag's note counts what its complete chunks hold (it said 0 messages)
    assert re.search(r'run\.mcap: [1-9]\d* messages on \d+ topics', result.stdout), \
        result.stdout[-2000:]
    # space freed: no traceback was left in any log, and the bag is recovered and read back
    (small_disk / 'filler').unlink()
    assert subprocess.run(['mount', '-o', 'remount,size=32m', str(small_disk)]).returncode == 0
    for log in (run_dir / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(errors='replace'), log
    recovered = net.run([*ECO_BAG, 'recover', str(run_dir)], timeout=60)
    assert recovered.returncode == 0, recovered.stdout + recovered.stderr
    readable = read_summary(bag)
    assert readable.complete, readable
    assert readable.topic_counts.get('/vehicle/odom', 0) > 0, readable.topic_counts
    assert indexed_count(bag) == readable.message_count
