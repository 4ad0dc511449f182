"""
``rlses sweep`` on the local engine: the definition, results, resume, failures, Ctrl-C.

Results are checked against ``simulate`` + ``compute_metrics`` of each run (the ground
truth), and against each other for 1 and 2 workers (the files must be identical); a resumed
sweep must keep the rows it had (a sentinel value survives) and redo failed ones; a failing
run must be reported in its row while every other run finishes; Ctrl-C (SIGINT) must keep
the rows that finished, and a rerun must complete the sweep.
"""

import contextlib
import csv
import io
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rlses_ros.analysis.metrics import compute_metrics
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate
from rlses_ros.tools.engines import LocalEngine
from rlses_ros.tools.sweep import execute, sweep_main
from rlses_ros.tools.sweep_plan import (chunks, parse_grid, parse_seeds, SweepDefinition,
                                        SweepError)
from sweep_helpers import alive, BLOCKING, children_of, interrupt_after_rows, read_csv
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCALAR = os.path.join(ROOT, 'config', 'scalar_classical.yaml')
#: the acceptance sweep: 6 seeds x 2 gains of the scalar study, short runs
ACCEPTANCE = ['--seeds', '1-6', '--grid', 'controller.gain=[0.004, 0.008]', '--duration', '3']


def run_cli(*argv):
    """Run ``rlses sweep`` in this process; return (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = sweep_main(list(argv))
    return code, out.getvalue(), err.getvalue()


def number(cell):
    return None if cell == '' else float(cell)


# -- the definition ---------------------------------------------------------------------------
def test_seeds_take_ranges_and_lists_and_reject_the_rest():
    assert parse_seeds('1-5') == [1, 2, 3, 4, 5]
    assert parse_seeds('1,3,7-9') == [1, 3, 7, 8, 9]
    assert parse_seeds('12') == [12]
    for bad, word in (('5-1', 'count up'), ('1,1', 'twice'), ('a', 'not a seed'),
                      ('1,,2', 'empty'), ('-3', 'not a seed')):
        with pytest.raises(SweepError, match=word):
            parse_seeds(bad)


def test_grid_values_are_a_yaml_list():
    assert parse_grid('controller.gain=[1, 2.5]') == ('controller', 'gain', [1, 2.5])
    assert parse_grid('/**.dither_amplitude=[[0.01], [0.02]]')[2] == [[0.01], [0.02]]
    for bad in ('controller.gain=3', 'controller.gain=[]', 'gain=[1]', 'controller.gain=[1,1]'):
        with pytest.raises(Exception, match='--'):
            parse_grid(bad)


def test_runs_and_task_boundaries_are_fixed_by_the_definition_alone():
    sc = load_scenario(SCALAR)
    d = SweepDefinition(sc, [4, 5, 6], [parse_grid('controller.gain=[1, 2]'),
                                        parse_grid('estimator.lowpass_frequency=[3, 4]')])
    runs = d.runs()
    assert len(runs) == 12 and [r.index for r in runs] == list(range(12))
    # grid point major, the last grid parameter fastest, seeds innermost
    assert [(r.values, r.seed) for r in runs[:4]] == [((1, 3), 4), ((1, 3), 5), ((1, 3), 6),
                                                      ((1, 4), 4)]
    assert runs[5].overrides == (('controller', 'gain', 1), ('estimator', 'lowpass_frequency', 4))
    full = chunks(runs)
    resumed = chunks([r for r in runs if r.index not in (0, 1, 7)], total=len(runs))
    # the same cut points: a resumed sweep's tasks are the first sweep's, less what is done
    assert [[r.index for r in c] for c in resumed] == [
        [i for i in (r.index for r in c) if i not in (0, 1, 7)] for c in full
        if any(r.index not in (0, 1, 7) for r in c)]
    assert SweepDefinition(sc).runs()[0].seed == 1        # no --seeds: the scenario's own


# -- results --------------------------------------------------------------------------------
def test_results_equal_each_run_simulated_alone_and_do_not_depend_on_the_workers(tmp_path):
    codes = [run_cli('--workers', str(w), SCALAR, *ACCEPTANCE, '-o', str(tmp_path / f'w{w}'))
             for w in (1, 2)]
    assert [c[0] for c in codes] == [0, 0], codes
    one = (tmp_path / 'w1' / 'results.csv').read_text()
    two = (tmp_path / 'w2' / 'results.csv').read_text()
    assert one == two
    rows = read_csv(tmp_path / 'w1' / 'results.csv')
    assert [(r['seed'], r['controller.gain']) for r in rows] == [
        (str(s), g) for g in ('0.004', '0.008') for s in range(1, 7)]
    base = load_scenario(SCALAR)
    for row in rows:
        run = simulate(base.with_overrides([f"controller.gain={row['controller.gain']}"]),
                       seed=int(row['seed']), duration=3.0)
        truth = compute_metrics(run)
        assert row['error'] == ''
        for key in ('steps', 'settle_time', 'final_error', 'y_loss', 'iae'):
            assert number(row[key]) == truth[key], key
    assert number(rows[0]['final_error']) != number(rows[6]['final_error'])
    # the summary: median and worst over the seeds of each grid point, ranked
    summary = read_csv(tmp_path / 'w1' / 'summary.csv')
    assert len(summary) == 2 and [s['rank'] for s in summary] == ['1', '2']
    for s in summary:
        errors = [float(r['final_error']) for r in rows
                  if r['controller.gain'] == s['controller.gain']]
        assert float(s['final_error_median']) == pytest.approx(np.median(errors), abs=1e-15)
        assert float(s['final_error_worst']) == max(errors)
        assert s['runs'] == '6' and s['failed'] == '0'
    meta = yaml.safe_load((tmp_path / 'w1' / 'sweep.yaml').read_text())
    assert meta['runs'] == 12 and meta['completed'] == 12 and meta['seeds'] == list(range(1, 7))
    assert meta['grid'] == {'controller.gain': [0.004, 0.008]}
    assert meta['scenario']['text'] == base.text and meta['versions']['numpy'] == np.__version__


def test_a_resumed_sweep_keeps_its_rows_and_reruns_only_missing_and_failed_ones(tmp_path):
    out = str(tmp_path / 'sweep')
    assert run_cli(SCALAR, '--seeds', '1-3', '--grid', 'controller.gain=[0.004]',
                   '--duration', '2', '-o', out)[0] == 0
    path = os.path.join(out, 'results.csv')
    rows = read_csv(path)
    rows[0]['final_error'] = '123.0'               # a sentinel: kept if the run is skipped
    first_seed2 = rows[1]['final_error']
    rows[1]['error'] = 'RuntimeError: earlier failure'      # a failed run: rerun
    with open(path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    code, _, err = run_cli(SCALAR, '--seeds', '1-5', '--grid', 'controller.gain=[0.004]',
                           '--duration', '2', '-o', out)
    assert code == 0
    rows = read_csv(path)
    assert [r['seed'] for r in rows] == ['1', '2', '3', '4', '5']
    assert rows[0]['final_error'] == '123.0'
    assert rows[1]['error'] == '' and rows[1]['final_error'] == first_seed2
    assert 'sweep: 2/5 runs' in err or 'sweep: 3/5' in err     # started with 2 of 5 done
    # another sweep in the same folder is refused, naming what differs
    code, _, err = run_cli(SCALAR, '--seeds', '1-5', '--grid', 'controller.gain=[0.004]',
                           '--duration', '3', '-o', out)
    assert code == 2 and 'another sweep (duration differs' in err and len(err.splitlines()) == 1


def test_a_failing_run_is_reported_in_its_row_and_the_others_finish(tmp_path):
    out = str(tmp_path / 'sweep')
    # forgetting < 0 is out of range (fails at build); dither amplitude 0 fails at step 0
    code, stdout, _ = run_cli(
        os.path.join(ROOT, 'config', 'scalar_rls.yaml'), '--seeds', '1-2', '--duration', '1',
        '--grid', 'estimator.forgetting=[0.05, -1.0]', '-o', out)
    assert code == 1 and '2 failed' in stdout
    rows = read_csv(os.path.join(out, 'results.csv'))
    assert [r['error'] == '' for r in rows] == [True, True, False, False]
    assert all('forgetting' in r['error'] and '\n' not in r['error'] for r in rows[2:])
    assert all(number(r['final_error']) is not None for r in rows[:2])
    code, _, _ = run_cli(SCALAR, '--seeds', '1-3', '--duration', '1',
                         '--grid', '/**.dither_amplitude=[[0.02], [0.0]]', '-o',
                         str(tmp_path / 'amp'))
    rows = read_csv(tmp_path / 'amp' / 'results.csv')
    assert code == 1 and [bool(r['error']) for r in rows] == [False] * 3 + [True] * 3
    assert 'dither_amplitude' in rows[3]['error']
    summary = read_csv(tmp_path / 'amp' / 'summary.csv')
    assert [(s['runs'], s['failed']) for s in summary] == [('3', '0'), ('3', '3')]


@pytest.mark.parametrize('argv, word', [
    (['--grid', 'controller.gian=[1, 2]'], "did you mean 'gain'"),
    (['--seeds', '3-1'], 'count up'),
    (['--records'], 'needs --nodes'),
    (['--grid', 'controller.gain=[1]', '--set', 'controller.gain=2'], 'also a --grid'),
    (['--engine', 'local', '--address', 'auto'], '--engine ray'),
    (['--workers', '0'], 'must be >= 1'),
    (['--rank', 'no_such_metric', '--duration', '0.5'], 'not a metric'),
])
def test_bad_definitions_exit_2_with_one_line(tmp_path, argv, word):
    code, out, err = run_cli(SCALAR, '-o', str(tmp_path / 'x'), *argv)
    assert code == 2 and word in err and len(err.strip().splitlines()) == 1, err


def test_ctrl_c_keeps_what_finished_and_a_rerun_completes_the_sweep(tmp_path):
    script = tmp_path / 'blocking_sweep.py'
    script.write_text(BLOCKING)
    out = tmp_path / 'sweep'
    assert interrupt_after_rows([str(script), SCALAR, str(out), 'block', 'local'],
                                out / 'results.csv') == 130
    rows = read_csv(out / 'results.csv')
    assert [r['seed'] for r in rows] == ['1', '2'] and all(r['error'] == '' for r in rows)
    assert yaml.safe_load((out / 'sweep.yaml').read_text())['interrupted'] is True
    done = subprocess.run([sys.executable, str(script), SCALAR, str(out), 'finish', 'local'],
                          capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr.decode()
    assert [r['seed'] for r in read_csv(out / 'results.csv')] == ['1', '2', '3', '4']


def test_the_workers_of_a_killed_sweep_end_with_it(tmp_path):
    """SIGKILL of a sweep (no chance to stop its pool): its workers get SIGTERM and end."""
    script = tmp_path / 'blocking_sweep.py'
    script.write_text(BLOCKING)
    workers = []
    code = interrupt_after_rows([str(script), SCALAR, str(tmp_path / 'sweep'), 'block',
                                 'local'], tmp_path / 'sweep' / 'results.csv',
                                sig=signal.SIGKILL,
                                before=lambda proc: workers.extend(children_of(proc.pid)))
    assert code == -signal.SIGKILL
    # the child.py wrapper execs the sweep (same pid); its pool: 2 workers + resource tracker
    assert len(workers) >= 2, workers
    deadline = time.monotonic() + 60
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)                   # polling the workers' ends, not synchronising
    left = [pid for pid in workers if alive(pid)]
    for pid in left:                      # (clean up before failing)
        os.kill(pid, signal.SIGKILL)
    assert not left, f'workers still running after their sweep was killed: {left}'


def test_execute_returns_the_rows_and_the_printed_table(tmp_path):
    d = SweepDefinition(load_scenario(SCALAR), [1, 2], [parse_grid('controller.gain=[0.004]')],
                        duration=1.0)
    result = execute(d, LocalEngine(1), str(tmp_path / 's'), progress=False)
    assert result.done == 2 and result.failed == 0 and not result.interrupted
    assert 'settle_time (median / worst)' in result.table and '0.004' in result.table
    assert [r['seed'] for r in result.rows] == ['1', '2']
