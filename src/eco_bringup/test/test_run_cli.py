"""eco-run's command line up to the point where processes would start."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from eco_bringup.outcome import Exit
from eco_bringup.run_cli import network_refusal

DEFAULT = Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml'


def _eco_run(*args, env_extra=None, tmp_path=None):
    import os
    env = {k: v for k, v in os.environ.items() if k != 'ECO_NETNS'}
    env.update(env_extra or {})
    if tmp_path is not None:
        env['ECO_RUNS_DIR'] = str(tmp_path)
    return subprocess.run([sys.executable, '-m', 'eco_bringup.run_cli', *args],
                          capture_output=True, text=True, env=env, timeout=60)


def test_refuses_udp_multicast_outside_an_isolated_namespace(tmp_path):
    result = _eco_run(str(DEFAULT), env_extra={'ECO_CAN_INTERFACE': 'udp_multicast'},
                      tmp_path=tmp_path)
    assert result.returncode == Exit.NETWORK_REFUSED
    assert 'UDP multicast' in result.stderr and 'tools/netns-run' in result.stderr
    assert not any(tmp_path.iterdir())  # nothing was created


def test_network_rules():
    assert network_refusal('udp_multicast', {}, False)
    assert network_refusal('udp_multicast', {'ECO_NETNS': '1'}, False) is None
    assert network_refusal('udp_multicast', {}, True) is None
    assert network_refusal('socketcan', {}, False) is None


def test_bad_card_exits_2_naming_the_key(tmp_path):
    card = tmp_path / 'bad.yaml'
    card.write_text('name: bad\nscenario: {signal: {red_s: -3}}\n')
    result = _eco_run(str(card))
    assert result.returncode == Exit.BAD_CARD
    assert 'scenario.signal.red_s: -3.0 s is below the minimum' in result.stderr
    card.write_text('name: bad\nplanner: {plugin: optimisation}\n')
    result = _eco_run(str(card))
    assert result.returncode == Exit.BAD_CARD
    assert ("planner.plugin: unknown planner 'optimisation' (did you mean optimization?); "
            'available planners:') in result.stderr and 'Traceback' not in result.stderr
    result = _eco_run(str(DEFAULT), '--set', 'run.seed=x')
    assert result.returncode == Exit.BAD_CARD and 'run.seed: must be an integer' in result.stderr


def test_check_and_dry_run_start_nothing(tmp_path):
    result = _eco_run(str(DEFAULT), '--check', '--set', 'planner.plugin=analytical',
                      env_extra={'ECO_CAN_INTERFACE': 'udp_multicast'}, tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    assert 'plugin: analytical' in result.stdout and 'interface: udp_multicast' in result.stdout
    result = _eco_run(str(DEFAULT), '--dry-run', tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    for name in ('recorder', 'ecu', 'bridge', 'spat', 'planner', 'tracker'):
        assert f'# {name} (stop order' in result.stdout
    assert not any(tmp_path.iterdir())


def test_existing_run_directory_is_never_overwritten(tmp_path):
    run_dir = tmp_path / 'taken'
    run_dir.mkdir()
    (run_dir / 'run.mcap').write_text('precious')
    result = _eco_run(str(DEFAULT), '--run-dir', str(run_dir), '--allow-network')
    assert result.returncode == Exit.BAD_CARD and 'never overwrites' in result.stderr
    assert (run_dir / 'run.mcap').read_text() == 'precious'


def test_schema_lists_every_field():
    result = _eco_run('--schema')
    assert result.returncode == 0
    assert 'vehicle.disturbance.actuator_delay_s: float = 0.0 [s]' in result.stdout


def test_monitor_events_and_verdict_need_no_disk():
    """The monitor's stdout is a pipe eco-run reads: with its log on a full disk (/dev/full
    refuses every write) the events and the verdict still arrive, in any chunking."""
    import json
    import textwrap
    import time

    from eco_bringup.monitor import EVENT_PREFIX
    from eco_bringup.run_cli import MonitorPipe
    events = [{'event': 'progress', 's': 1.0}, {'event': 'end', 'outcome': 'PASS',
                                                 'cause': 'passed the exit point'}]
    script = textwrap.dedent(f'''
        import sys, time
        for line in {[EVENT_PREFIX + json.dumps(e) for e in events]!r}:
            half = len(line) // 2
            sys.stdout.write(line[:half]); sys.stdout.flush(); time.sleep(0.05)
            sys.stdout.write(line[half:] + "\\n"); sys.stdout.flush()
    ''')
    proc = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE)
    pipe = MonitorPipe(proc, Path('/dev/full'))
    seen = []
    while proc.poll() is None:
        seen += pipe.poll()
        time.sleep(0.01)
    seen += pipe.drain()
    pipe.close()
    assert [e['event'] for e in seen] == ['progress', 'end']
    assert pipe.verdict == {'outcome': 'PASS', 'cause': 'passed the exit point'}
