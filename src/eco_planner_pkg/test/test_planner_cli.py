"""eco-planner: a new plugin package from the template, installed with pip as a plugin
author would, passes the bench's checks; a broken plugin and bad names get one line."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from eco_planner_pkg.checks import check_plugin
from eco_planner_pkg.planner_cli import main
from eco_planner_pkg.testing import write_plugin_distribution


def _run(args, site: Path | None = None, cwd: Path | None = None):
    env = dict(os.environ)
    if site is not None:
        env['PYTHONPATH'] = f'{site}{os.pathsep}{env.get("PYTHONPATH", "")}'
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=240)


@pytest.mark.slow
def test_a_new_plugin_installs_and_passes_the_bench_checks(tmp_path):
    assert main(['new', 'template_probe', '--dir', str(tmp_path / 'pkg')]) == 0
    site = tmp_path / 'site'
    pip = _run(['-m', 'pip', 'install', '--quiet', '--no-build-isolation', '--no-deps',
                '--no-index', '--target', str(site), str(tmp_path / 'pkg')])
    assert pip.returncode == 0, pip.stderr
    check = _run(['-m', 'eco_planner_pkg.planner_cli', 'check', 'template_probe'], site)
    assert check.returncode == 0, check.stdout + check.stderr
    lines = check.stdout.splitlines()
    assert [line.split()[:2] for line in lines[:-1]] == [
        ['PASS', 'loads'], ['PASS', 'configures'], ['PASS', 'plans'], ['PASS', 'contract'],
        ['INFO', 'lead'], ['PASS', 'repeatable'], ['INFO', 'time']]   # the template: no lead
    assert lines[-1] == 'template_probe: all checks passed'
    listed = _run(['-m', 'eco_planner_pkg.planner_cli', 'list'], site)
    assert 'template_probe: API 3, without the lead; parameters: horizon=30.0' in listed.stdout
    # the package's own test is the same check, as pytest runs it in the author's CI
    own = _run(['-m', 'pytest', '-q', '-p', 'no:cacheprovider', 'tests'], site,
               cwd=tmp_path / 'pkg')
    assert own.returncode == 0, own.stdout + own.stderr


def test_new_refuses_bad_and_taken_names_in_one_line(tmp_path, capsys):
    assert main(['new', 'Bad-Name', '--dir', str(tmp_path / 'a')]) == 2
    assert main(['new', 'stop_and_go', '--dir', str(tmp_path / 'b')]) == 2
    (tmp_path / 'c').mkdir()
    assert main(['new', 'fresh', '--dir', str(tmp_path / 'c')]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3
    assert 'not a plugin name' in err[0] and 'installed already' in err[1]
    assert 'exists already' in err[2]
    assert not (tmp_path / 'a').exists() and not (tmp_path / 'b').exists()


BROKEN = '''
import numpy as np
from eco_common.trajectory import Trajectory
from eco_planner_pkg.plugin_api import PlannerPlugin

class Reckless(PlannerPlugin):
    name = "reckless"

    def configure(self, params):
        self._apply_params(params)

    def reset(self):
        pass

    def plan(self, ego, signal, now):  # cruises through whatever the light shows
        t = now + self.limits.dt * np.arange(200)
        v = np.full(200, min(ego.v, self.limits.v_exp))
        return Trajectory.from_arrays(t, ego.s + v * (t - now), v, np.zeros(200), now,
                                      self.name, case="cruise", t_arrival=None,
                                      v_arrival=None, fallback=False, status="ok")
'''


def test_check_names_the_first_situation_that_breaks_the_contract(tmp_path, monkeypatch,
                                                                  capsys):
    write_plugin_distribution(tmp_path, 'eco_reckless_planner', BROKEN,
                              {'reckless': 'eco_reckless_planner:Reckless'})
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(['check', 'reckless', '--situations', '60']) == 1
    out = capsys.readouterr().out
    assert 'FAIL  contract' in out and 'crosses_on_stop(' in out
    assert out.splitlines()[-1] == 'reckless: FAILED (contract)'


def test_check_of_an_unknown_name_suggests_one(capsys):
    assert main(['check', 'stop_and_gp']) == 1
    assert "did you mean stop_and_go?" in capsys.readouterr().out


@pytest.mark.parametrize('name', ['stop_and_go', 'analytical', 'optimization'])
def test_the_shipped_planners_pass_the_checks_they_set(name):
    failed = [str(r) for r in check_plugin(name) if r.ok is False]
    assert failed == []
