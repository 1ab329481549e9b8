"""eco-bench, the one front door to the benchmarks: registry, help, unknown names, summary."""
from __future__ import annotations

import argparse
import math

import pytest
from eco_bringup.benchmarks import cli
from eco_common.bench_figures import (
    Headline,
    Stat,
    headline_from_dict,
    headline_to_dict,
    summary_table,
)

NAMES = [b.name for b in cli.BENCHMARKS]


def test_the_registry_names_every_benchmark_once():
    assert NAMES == ['planner', 'recorder', 'eval', 'tracker', 'lockstep', 'dbw']
    assert len(set(NAMES)) == len(NAMES)


@pytest.mark.parametrize('name', NAMES)
def test_every_registered_name_resolves_to_importable_functions(name):
    bench = cli.BY_NAME[name]
    add_arguments, run = bench.functions()
    assert callable(run)
    parser = add_arguments(argparse.ArgumentParser(prog=f'eco-bench {name}'))
    # the documented size (the defaults) and the quick size both parse
    parser.parse_args([])
    parser.parse_args(list(bench.quick))
    cli.parse_benchmark_args(bench, ['--quick'])


def test_list_names_every_benchmark_one_a_line(capsys):
    assert cli.main(['--list']) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert names == [*NAMES, 'all']


def test_an_unknown_name_gives_one_line_listing_the_names(capsys):
    assert cli.main(['plannr']) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    err = captured.err.strip().splitlines()
    assert len(err) == 1
    assert "unknown benchmark 'plannr'" in err[0]
    assert err[0].endswith('available: ' + ', '.join([*NAMES, 'all']) + ' (eco-bench --list)')


@pytest.mark.parametrize('option, value', [('--paced-period-ms', '-5'), ('--paced-period-ms', 'inf'),
                                           ('--paced-period-ms', 'nan'), ('--paced-states', 'x'),
                                           ('--paced-states', '-1')])
def test_a_bad_pace_is_one_line_before_anything_runs(capsys, option, value):
    bench = cli.BY_NAME['planner']
    with pytest.raises(SystemExit) as stop:
        cli.parse_benchmark_args(bench, [option, value])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (f"eco-bench planner: error: argument {option}: {value!r}: a finite "
                       f"{'float' if option.endswith('ms') else 'int'} of at least "
                       f"{0.0 if option.endswith('ms') else 0} is expected")
    paced = cli.parse_benchmark_args(bench, ['--quick'])
    assert (paced.paced_states, paced.paced_period_ms) == (40, 100.0)


def test_quick_puts_the_quick_size_under_the_options_given():
    bench = cli.BY_NAME['eval']
    assert bench.quick == ('--seconds', '10', '--repeats', '1')
    assert cli.parse_benchmark_args(bench, []).seconds == 60.0
    quick = cli.parse_benchmark_args(bench, ['--quick'])
    assert (quick.seconds, quick.repeats) == (10.0, 1)
    assert cli.parse_benchmark_args(bench, ['--quick', '--seconds', '5']).seconds == 5.0


def test_a_benchmark_that_starts_dds_refuses_to_run_outside_netns_run(monkeypatch, capsys):
    monkeypatch.delenv('ECO_NETNS', raising=False)
    assert cli.main(['recorder']) == 2
    assert 'tools/netns-run eco-bench recorder' in capsys.readouterr().err


def test_headlines_cross_the_process_boundary_and_make_one_summary_row_each():
    rows = [Headline('planner', 'QP replan', Stat.median_p99([1.0, 2.0, 3.0], 'ms',
                                                               n_of='replans'),
                     Stat.median_p99([100.0, 200.0], 'ms', label='seed', n_of='calls')),
            Headline('eval', 'wall', Stat.mean_std([1.0, 1.2, 1.4], 's'),
                     note='3 PNG plots'),
            Headline('tracker', 'RMSE', Stat.value(0.024, 'm', digits=3))]
    assert [headline_from_dict(headline_to_dict(r)) for r in rows] == rows
    table = summary_table(rows, {'recorder': 'skipped: run inside tools/netns-run'})
    lines = table.splitlines()
    assert len(lines) == 2 + len(rows) + 1
    assert '| planner | QP replan | median 2.00, p99 2.98 ms | seed: median 150.00, ' \
           'p99 199.00 ms | 3 replans; baseline 2 calls |' in lines
    assert '1.20 ± 0.20 s (3 PNG plots)' in table
    assert '| recorder | not run | skipped: run inside tools/netns-run | | |' in lines


def test_one_repeat_has_no_spread_and_no_samples_give_nan():
    assert Stat.mean_std([2.0], 's').text() == '2.00 s'
    assert Stat.mean_std([2.0], 's').n_text() == '1 repeat'
    assert Stat.mean_std([2.0, 3.0], 's').n_text() == '2 repeats'
    assert math.isnan(Stat.median_p99([], 'ms').center)


@pytest.mark.multiprocess
def test_all_quick_runs_every_benchmark_and_prints_one_summary_row_set_each(isolated_net):
    """`eco-bench all --quick` for real, in an isolated network (the recorder and the bridge
    latency start DDS processes): every benchmark ran and has its rows in the one summary."""
    done = isolated_net.run(isolated_net.python('-m', 'eco_bringup.benchmarks.cli', 'all',
                                                '--quick'), timeout=240)
    assert done.returncode == 0, (done.stdout[-3000:], done.stderr[-3000:])
    summary = done.stdout.split('## eco-bench all: summary', 1)[1]
    lines = [line for line in summary.splitlines() if line.startswith('| ')]
    rows = [line.split(' | ') for line in lines[1:]]  # after the header
    assert {row[0].lstrip('| ') for row in rows} == set(NAMES)
    assert not [row for row in rows if row[1] == 'not run']
    # every benchmark compares with its baseline in at least one row
    for name in NAMES:
        assert any(row[3] != '—' for row in rows if row[0] == f'| {name}'), name
