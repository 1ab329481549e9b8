"""A planner the bench does not ship, through every front door that names a planner: the
card, eco-campaign --planners, eco-sweep's jobs, the parameter files and the lockstep.
Its parameters come from the card, typed and range-checked by its own declaration."""
from __future__ import annotations

import importlib
from pathlib import Path

import pytest
import yaml
from eco_bringup.card import CardError, parse_card, resolve, select_planner
from eco_bringup.node_params import PLANNER, node_params
from eco_bringup.nodeset import write_ros_params
from eco_bringup.testing import DEFAULT_CARD, TEST_ENV, card_problems, default_card
from eco_planner_pkg.testing import write_plugin_distribution

PKG = Path(__file__).resolve().parents[1]

GLIDE = '''
from eco_common.params import ParamSpec
from eco_planner_pkg.plugins.analytical import AnalyticalPlanner

SEEN = {}

class Glide(AnalyticalPlanner):
    name = "glide"
    parameters = AnalyticalPlanner.parameters + (
        ParamSpec("decel_limit", 1.0, "deceleration it plans with (m/s^2)", 0.2, 3.0,
                  read_only=True),
        ParamSpec("label", "plain", "a free text", read_only=True),
    )

    def configure(self, params):
        super().configure(params)
        SEEN.update(self.params)
'''


@pytest.fixture
def glide(tmp_path, monkeypatch):
    write_plugin_distribution(tmp_path / 'site', 'eco_glide_planner', GLIDE,
                              {'glide': 'eco_glide_planner:Glide'})
    monkeypatch.syspath_prepend(str(tmp_path / 'site'))
    return tmp_path


def test_the_card_takes_an_installed_plugin_and_its_parameters(glide):
    card = default_card(glide, 'planner.plugin=glide', 'planner.plugin_params.decel_limit=2',
                 'planner.plugin_params.label=nan')
    params = node_params(card, glide / 'run')[PLANNER]
    assert params['planner'] == 'glide'
    assert params['glide.decel_limit'] == 2.0 and isinstance(params['glide.decel_limit'], float)
    # a string 'nan' stays a string in the file the node reads (ROS would read plain nan
    # as a double and refuse it for a string parameter)
    path = glide / 'planner.yaml'
    write_ros_params(path, params)
    assert "label: 'nan'" in path.read_text()
    assert yaml.safe_load(path.read_text())['/**']['ros__parameters']['glide']['label'] == 'nan'


def test_a_typo_or_a_bad_value_is_one_line_with_a_suggestion(glide):
    typo, = card_problems(glide, 'planner.plugin=glid')
    assert typo.startswith("planner.plugin: unknown planner 'glid' (did you mean glide?); "
                           'available planners: ')
    # every installed planner is listed (a user's own plugins too), in order
    listed = typo.split('available planners: ')[1].split(', ')
    assert {'analytical', 'glide', 'optimization', 'stop_and_go'} <= set(listed)
    assert listed == sorted(listed)
    problems = card_problems(glide, 'planner.plugin=glide', 'planner.plugin_params.decel=2',
                         'planner.plugin_params.decel_limit=9',
                         'planner.plugin_params.label=3')
    assert problems[0].startswith("planner.plugin_params.decel: not a parameter of planner "
                                  "'glide' (did you mean decel_limit?)")
    assert problems[1:] == ['planner.plugin_params.decel_limit: 9.0 is above the maximum 3.0',
                            "planner.plugin_params.label: must be a string, like its default "
                            "'plain'"]


def test_each_planner_of_a_campaign_or_sweep_gets_its_own_parameters(glide):
    base = yaml.safe_load(DEFAULT_CARD.read_text())
    base.setdefault('planner', {})['plugin_params'] = {'deadline_ms': 30.0}  # optimization's
    base['planner']['plugins'] = {'glide': {'decel_limit': 1.5}}
    runs = {}
    for planner in ('glide', 'optimization', 'analytical'):
        data = select_planner(base, planner)
        card = resolve(parse_card(data, planner), env={**TEST_ENV, 'ECO_RUNS_DIR': str(glide)})
        runs[planner] = node_params(card, glide / planner)[PLANNER]
    assert runs['glide']['glide.decel_limit'] == 1.5
    assert runs['optimization']['optimization.deadline_ms'] == 30.0
    assert not any(k.startswith('glide.') for k in runs['optimization'])
    with pytest.raises(CardError, match=r"planner\.plugins\.glyde: unknown planner 'glyde' "
                                        r"\(did you mean glide\?\)"):
        parse_card({**base, 'planner': {'plugins': {'glyde': {}}}}, 'typo')


def test_eco_campaign_runs_the_planners_it_is_given(glide, capsys):
    from eco_bringup.campaign import main
    assert main(['paper-resilience', '--planners', 'glide', 'optimization', '--dry-run',
                 '--output-dir', str(glide / 'runs')]) == 0
    out = capsys.readouterr().out
    assert 'paper-resilience+glide+optimization' in out
    assert ', glide, seed' in out and ', optimization, seed' in out and 'analytical' not in out
    assert main(['paper-resilience', '--planners', 'glyde', '--dry-run']) != 0
    assert "--planners[0]: unknown planner 'glyde' (did you mean glide?)" in \
        capsys.readouterr().err


def test_eco_sweep_builds_its_jobs_through_the_registry(glide):
    from eco_bringup.sim import sweep as S
    from eco_bringup.sim.sweep_cli import check_cells
    base = yaml.safe_load(DEFAULT_CARD.read_text())
    jobs = S.build_jobs(base, ['glide', 'optimization'], None, [1])
    check_cells(jobs)
    assert [job.card['planner']['plugin'] for job in jobs] == ['glide', 'optimization']
    with pytest.raises(ValueError, match='did you mean glide'):
        check_cells(S.build_jobs(base, ['glid'], None, [1]))


def test_the_lockstep_runs_it_with_the_cards_parameters(glide):
    glide_module = importlib.import_module('eco_glide_planner')  # installed by the fixture
    from eco_bringup.sim.lockstep import LockstepConfig, run_lockstep
    card = default_card(glide, 'planner.plugin=glide', 'planner.plugin_params.decel_limit=2.5')
    result = run_lockstep(LockstepConfig.from_card(card.to_dict()))
    assert glide_module.SEEN['decel_limit'] == 2.5
    assert result.crossing.state == 'green'
