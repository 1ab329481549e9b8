"""A run's node set split across processes that share only the run directory (parts.py):
the form `make container-demo` runs with one container per part, here as host processes in
the isolated namespace, so the suite tests the protocol without an image.

Real eco-run, real eco-run-part agents, real nodes. The faults: a part that dies with its
container (SIGKILL to the agent and its processes), a lead that falls silent, an agent
without a lead, and bad names.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from eco_bag.bag_check import check_mcap
from eco_bringup.card import dump_card, load_card, resolve
from eco_bringup.nodeset import node_set
from eco_bringup.outcome import Exit
from eco_bringup.parts import PARTS, PartError, parse_parts, parts_dir, write_plan
from eco_bringup.run_cli import REQUIRED_TOPICS, missing_card

DEFAULT = Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml'
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']
ECO_RUN_PART = [sys.executable, '-m', 'eco_bringup.part_cli']


def test_parts_parse_in_table_order_and_unknown_names_list_the_parts():
    assert parse_parts('tracker,dbw') == ('dbw', 'tracker')
    assert parse_parts('all') == tuple(PARTS)
    assert parse_parts('') == ()
    with pytest.raises(PartError, match='unknown part brake; the parts are dbw, spat'):
        parse_parts('dbw,brake')


def test_every_node_set_process_but_the_lead_s_own_is_in_one_part(tmp_path):
    card = resolve(load_card(DEFAULT, ['scenario.v2x.transport=etsi_spatem']))
    names = [s.name for s in node_set(card, tmp_path / 'run', write=False)]
    owned = [n for part in PARTS.values() for n in part]
    assert len(owned) == len(set(owned))
    assert sorted(n for n in names if n not in owned) == ['monitor', 'recorder']


def _start_agents(net, run_dir: Path, parts=tuple(PARTS)) -> dict[str, subprocess.Popen]:
    return {part: net.popen([*ECO_RUN_PART, part, '--run-dir', str(run_dir)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for part in parts}


def _lead_argv(run_dir: Path) -> list[str]:
    return [*ECO_RUN, str(DEFAULT), '--run-dir', str(run_dir), '--remote-parts', 'all']


def _tail(run_dir: Path, *texts: str) -> str:
    logs = [f'--- {log.name}\n' + '\n'.join(log.read_text(errors='replace').splitlines()[-6:])
            for log in sorted((run_dir / 'logs').glob('*.log'))] if (run_dir / 'logs').is_dir() \
        else []
    return '\n'.join([*texts, *logs])


@pytest.mark.multiprocess
@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_split_run_passes_and_leaves_what_one_eco_run_leaves(isolated_net, tmp_path):
    run_dir = tmp_path / 'split'
    agents = _start_agents(isolated_net, run_dir)
    lead = isolated_net.run(_lead_argv(run_dir), timeout=280)
    outputs = {part: proc.communicate(timeout=60)[0] for part, proc in agents.items()}
    assert lead.returncode == 0, _tail(run_dir, lead.stdout[-3000:], lead.stderr[-2000:],
                                       *outputs.values())
    assert {part: proc.returncode for part, proc in agents.items()} == dict.fromkeys(PARTS, 0)
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert summary['stop_line_crossing_state'] == 'green', summary
    assert summary['dbw_status_at_end'].get('timeouts') == '0', summary
    bag = check_mcap(run_dir / 'run.mcap', REQUIRED_TOPICS)
    assert bag.ok, bag.problems
    for name in ('card.yaml', 'report.json', 'report.md', 'can.log', 'monitor.json'):
        assert (run_dir / name).is_file(), name
    processes = ('recorder', 'ecu', 'bridge', 'spat', 'planner', 'tracker', 'monitor')
    for name in processes:
        assert (run_dir / 'logs' / f'{name}.log').is_file(), name
    # every process stopped in order with its exit code, the remote ones' CPU reported
    assert set(summary['stop_exit_codes']) >= set(processes) - {'monitor'}, summary['stop_exit_codes']
    assert all(code == 0 for code in summary['stop_exit_codes'].values()), summary['stop_exit_codes']
    assert all(summary['cpu_s'][n] > 0 for n in ('ecu', 'planner', 'tracker')), summary
    for part, names in json.loads((parts_dir(run_dir) / 'plan.json').read_text())['parts'].items():
        for name in names:
            record = json.loads((parts_dir(run_dir) / f'{name}.exit').read_text())
            assert record['code'] == 0, (part, record)
    assert 'eco-run-part tracker: runs tracker for card default' in outputs['tracker'], outputs


def _children_of(pid: int) -> list[int]:
    found = []
    for entry in os.scandir('/proc'):
        if entry.name.isdigit():
            try:
                stat = Path(f'/proc/{entry.name}/stat').read_text()
            except OSError:
                continue
            if int(stat[stat.rfind(')') + 2:].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def _kill_container(proc: subprocess.Popen) -> None:
    """What a container's end does to its part: every process of it gets SIGKILL."""
    # nsenter execs the agent, which leads its own process group; each process it started
    # leads another
    groups = [proc.pid, *_children_of(proc.pid)]
    assert len(groups) > 1, 'the planner agent runs no process'
    for pid in groups:
        try:
            os.killpg(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(10)


@pytest.mark.multiprocess
@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_part_whose_container_dies_is_a_node_crash_and_the_rest_stops(isolated_net, tmp_path):
    run_dir = tmp_path / 'split'
    agents = _start_agents(isolated_net, run_dir)
    lead = isolated_net.popen(_lead_argv(run_dir), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    ecu_started = parts_dir(run_dir) / 'ecu.start'
    deadline = time.monotonic() + 120
    while not ecu_started.exists() and time.monotonic() < deadline and lead.poll() is None:
        time.sleep(0.2)
    assert ecu_started.exists(), lead.communicate(timeout=60)[0]
    time.sleep(5.0)  # the vehicle is under way
    _kill_container(agents['planner'])
    out = lead.communicate(timeout=200)[0]
    assert lead.returncode == Exit.NODE_CRASH, _tail(run_dir, out)
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert 'node crash: planner' in summary['cause'] and 'heartbeat' in summary['cause'], summary
    # the other parts stopped their processes when asked, the bag is whole
    for part in ('dbw', 'spat', 'tracker'):
        agents[part].communicate(timeout=60)
        assert agents[part].returncode == 0, part
    assert check_mcap(run_dir / 'run.mcap', ('/vehicle/odom',)).ok


def _lead_files(tmp_path: Path) -> Path:
    """A run directory as a lead leaves it just before the start: card, parameters, plan."""
    run_dir = tmp_path / 'run'
    card = resolve(load_card(DEFAULT, [f'output.run_dir={run_dir}']))
    specs = node_set(card, run_dir)
    dump_card(card, run_dir / 'card.yaml')
    write_plan(run_dir, ['spat'], specs)
    return run_dir


def _beat_lead(run_dir: Path) -> None:
    (parts_dir(run_dir) / 'lead.alive').write_text('{}')


@pytest.mark.multiprocess
@pytest.mark.timeout(120)
def test_an_agent_whose_lead_falls_silent_stops_its_processes(isolated_net, tmp_path):
    run_dir = _lead_files(tmp_path)
    _beat_lead(run_dir)
    agent = isolated_net.popen([*ECO_RUN_PART, 'spat', '--run-dir', str(run_dir)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    (parts_dir(run_dir) / 'spat.start').write_text('{}')
    alive = parts_dir(run_dir) / 'spat.alive'
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # spat_sim up: the lead keeps beating meanwhile
        _beat_lead(run_dir)
        record = json.loads(alive.read_text()) if alive.exists() else {}
        if record.get('cpu_s', {}).get('spat', 0) > 0.3:
            break
        time.sleep(0.2)
    t_silent = time.monotonic()
    out = agent.communicate(timeout=60)[0]
    assert agent.returncode == 1, out
    assert 'the lead (eco-run) sent no heartbeat for 5 s; stopping spat' in out, out
    assert time.monotonic() - t_silent < 30
    record = json.loads((parts_dir(run_dir) / 'spat.exit').read_text())
    assert record['code'] == 0, record  # an orderly stop, SIGINT first


def test_an_agent_with_no_lead_gives_one_line(tmp_path):
    result = subprocess.run([*ECO_RUN_PART, 'dbw', '--run-dir', str(tmp_path / 'r'),
                             '--wait-s', '0.3'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().count('\n') == 0 and 'no plan from a lead in' in result.stderr
    assert not (tmp_path / 'r').exists()  # nothing written: eco-run needs an empty directory


def test_an_unknown_part_and_a_part_the_lead_kept_give_one_line(tmp_path):
    result = subprocess.run([*ECO_RUN_PART, 'brakes', '--run-dir', str(tmp_path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip() == ('eco-run-part: unknown part brakes; the parts are '
                                     'dbw, spat, planner, tracker')
    run_dir = _lead_files(tmp_path)
    result = subprocess.run([*ECO_RUN_PART, 'tracker', '--run-dir', str(run_dir)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and 'the lead runs this part itself' in result.stderr
    assert result.stderr.strip().count('\n') == 0


def test_eco_run_refuses_unknown_remote_parts_and_missing_cards_in_one_line(tmp_path):
    result = subprocess.run([*ECO_RUN, str(DEFAULT), '--remote-parts', 'ecu'],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == Exit.BAD_CARD
    assert result.stderr.strip() == ('eco-run: --remote-parts: unknown part ecu; the parts '
                                     'are dbw, spat, planner, tracker (or all)')
    env = {**os.environ, 'ECO_CONTAINER': '1'}
    result = subprocess.run([*ECO_RUN, '/cards/mine.yaml'], capture_output=True, text=True,
                            timeout=60, env=env)
    assert result.returncode == Exit.BAD_CARD
    assert result.stderr.strip().count('\n') == 0, result.stderr
    assert result.stderr.startswith('eco-run: no test card at /cards/mine.yaml inside the '
                                    'container'), result.stderr
    assert missing_card('x.yaml', {}) == 'no test card at x.yaml'
