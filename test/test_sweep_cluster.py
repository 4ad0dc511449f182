"""
``rlses sweep`` on a real local Ray cluster and through the node processes.

The Ray cluster is started once for this module (``ray start --head`` on a free port of
127.0.0.2, a token of its own, its own temporary folder, in a process group of its own:
:class:`rlses_ros.tools.raycluster.LocalRayCluster`) and stopped afterwards, also when a
test fails: SIGINT to its group, then SIGKILL, and the test checks that no process of the
group is left.  Every connection stays on loopback
(``--node-ip-address=127.0.0.2``, the driver bound to the same address).

The acceptance sweep (6 seeds x 2 gains) must give the same results.csv on Ray as on the
local engine; a failing run must be reported in its row; Ctrl-C must keep what finished.
The ``--nodes`` sweep must give the metrics of the offline sweep (the node runs equal the
offline simulator bit for bit) and keep a record of every run with ``--records``.
"""

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from rlses_ros.records.reader import read_run
from rlses_ros.tools.raycluster import free_port, HOST, LocalRayCluster
from sweep_helpers import BLOCKING, interrupt_after_rows, read_csv
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCALAR = os.path.join(ROOT, 'config', 'scalar_classical.yaml')
ACCEPTANCE = ['--seeds', '1-6', '--grid', 'controller.gain=[0.004, 0.008]', '--duration', '3']
#: bound of the cluster's start and of each sweep (a healthy one takes seconds)
TIMEOUT = 180


@pytest.fixture(scope='module')
def ray_cluster():
    """Start a Ray head on 127.0.0.2 for the module; yield (address, env); stop all of it."""
    import ray  # noqa: F401 (installed by make venv: requirements-dev.txt)
    cluster = LocalRayCluster(cpus=2)
    try:
        cluster.start()
        yield cluster.address, dict(os.environ, **cluster.env)
    finally:
        cluster.stop()
        assert not cluster.alive_after_stop, 'processes of the Ray cluster survived SIGKILL'


def sweep(*argv, env=None, timeout=TIMEOUT):
    """Run ``rlses sweep`` as a process; return the CompletedProcess."""
    return subprocess.run([sys.executable, '-m', 'rlses_ros.tools.cli', 'sweep', *argv],
                          capture_output=True, text=True, env=env, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def test_ray_gives_the_results_of_the_local_engine(ray_cluster, tmp_path):
    address, env = ray_cluster
    local = sweep(SCALAR, *ACCEPTANCE, '--workers', '2', '-o', str(tmp_path / 'local'))
    assert local.returncode == 0, local.stderr
    on_ray = sweep(SCALAR, *ACCEPTANCE, '--engine', 'ray', '--address', address, '-o',
                   str(tmp_path / 'ray'), env=env)
    assert on_ray.returncode == 0, on_ray.stderr
    assert (tmp_path / 'ray' / 'results.csv').read_text() == \
        (tmp_path / 'local' / 'results.csv').read_text()
    rows = read_csv(tmp_path / 'ray' / 'results.csv')
    assert len(rows) == 12 and all(r['error'] == '' and r['final_error'] for r in rows)
    assert (tmp_path / 'ray' / 'summary.csv').read_text() == \
        (tmp_path / 'local' / 'summary.csv').read_text()
    meta = yaml.safe_load((tmp_path / 'ray' / 'sweep.yaml').read_text())
    assert meta['engine']['engine'] == 'ray' and meta['engine']['address'] == address
    assert meta['engine']['cluster_cpus'] == 2.0


def test_a_failing_run_on_ray_is_reported_in_its_row(ray_cluster, tmp_path):
    address, env = ray_cluster
    done = sweep(os.path.join(ROOT, 'config', 'scalar_rls.yaml'), '--seeds', '1',
                 '--duration', '1', '--grid', 'estimator.forgetting=[-1.0, 0.05]',
                 '--engine', 'ray', '--address', address, '-o', str(tmp_path / 'r'), env=env)
    assert done.returncode == 1, done.stderr
    rows = read_csv(tmp_path / 'r' / 'results.csv')
    assert 'forgetting' in rows[0]['error'] and rows[1]['error'] == ''
    assert float(rows[1]['final_error']) < 0.05


def test_a_wrong_address_is_one_line(ray_cluster, tmp_path):
    _, env = ray_cluster
    done = sweep(SCALAR, '--duration', '1', '--engine', 'ray', '--address',
                 f'{HOST}:{free_port()}', '-o', str(tmp_path / 'x'), env=env, timeout=120)
    assert done.returncode == 2 and 'cannot connect to the Ray cluster' in done.stderr
    assert len([line for line in done.stderr.splitlines() if 'rlses sweep' in line]) == 1


def test_ctrl_c_on_ray_keeps_what_finished(ray_cluster, tmp_path):
    """Last in the module: the blocked tasks may hold the cluster's CPUs until it stops."""
    address, env = ray_cluster
    script = tmp_path / 'blocking_ray.py'
    script.write_text(BLOCKING)
    out = tmp_path / 'sweep'
    assert interrupt_after_rows([str(script), SCALAR, str(out), 'block', 'ray', address],
                                out / 'results.csv', env=env) == 130
    assert [r['seed'] for r in read_csv(out / 'results.csv')] == ['1', '2']


# -- through the node processes ---------------------------------------------------------------
def test_a_nodes_sweep_gives_the_offline_metrics_and_keeps_records(tmp_path):
    argv = [SCALAR, '--seeds', '3', '--grid', 'controller.gain=[0.004, 0.008]',
            '--duration', '1']
    offline = sweep(*argv, '-o', str(tmp_path / 'offline'))
    assert offline.returncode == 0, offline.stderr
    nodes = sweep(*argv, '--nodes', '--records', '--workers', '2', '-o',
                  str(tmp_path / 'nodes'))
    assert nodes.returncode == 0, nodes.stderr
    off = read_csv(tmp_path / 'offline' / 'results.csv')
    on = read_csv(tmp_path / 'nodes' / 'results.csv')
    assert len(on) == 2
    for a, b in zip(off, on):
        assert b['error'] == ''
        for key in ('steps', 'settle_time', 'final_error', 'y_loss', 'iae'):
            assert a[key] == b[key], key
        record = tmp_path / 'nodes' / b['record']
        assert record.exists() and read_run(str(record)).count('theta_hat') == int(b['steps'])
    assert off[0]['final_error'] != off[1]['final_error']
    assert yaml.safe_load((tmp_path / 'nodes' / 'sweep.yaml').read_text())['mode'] == 'nodes'


MARK = 'RLSES_TEST_RAY_MARK'


def _ray_heads(mark):
    """
    Return the temporary folders of the Ray heads on this host started under ``mark``.

    A head is a process with ``--temp-dir=/tmp/rlses_ray_*`` on its command line (found in
    /proc); it inherits its starter's environment, so the mark (``MARK=<mark>`` in the
    environment of the sweep under test) tells this test's heads from those of another suite
    that runs on the same host at the same time.
    """
    found = set()
    tag = f'{MARK}={mark}'.encode()
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                args = f.read().decode(errors='replace').split('\0')
            heads = [a.split('=', 1)[1] for a in args
                     if a.startswith('--temp-dir=/tmp/rlses_ray_')]
            if heads:
                with open(f'/proc/{pid}/environ', 'rb') as f:
                    if tag in f.read().split(b'\0'):
                        found.update(heads)
        except OSError:
            continue
    return found


def test_ray_without_address_runs_on_a_private_cluster_and_stops_it(tmp_path):
    env = dict(os.environ, **{MARK: str(tmp_path)})
    done = sweep(SCALAR, '--seeds', '1-2', '--duration', '1', '--engine', 'ray', '--workers',
                 '1', '-o', str(tmp_path / 'own'), env=env)
    assert done.returncode == 0, done.stderr
    assert [r['error'] for r in read_csv(tmp_path / 'own' / 'results.csv')] == ['', '']
    assert _ray_heads(str(tmp_path)) == set()


def test_a_private_cluster_dies_with_the_process_that_started_it():
    code = ('from rlses_ros.tools.raycluster import LocalRayCluster\n'
            'import threading\n'
            'c = LocalRayCluster(1).start()\n'
            'print(c.process.pid, c.folder, flush=True)\n'
            'threading.Event().wait()\n')
    mark = f'dies-with-parent-{os.getpid()}'
    owner = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True,
                             env=dict(os.environ, **{MARK: mark}))
    try:
        pgid, folder = owner.stdout.readline().split()
        assert _ray_heads(mark) == {folder}          # the mark finds a head that runs
    finally:
        owner.kill()                                  # no chance to stop its cluster
        owner.wait()
    deadline = time.monotonic() + 60
    alive = True
    while alive and time.monotonic() < deadline:
        try:
            os.killpg(int(pgid), 0)
        except ProcessLookupError:
            alive = False
        time.sleep(0.2)                       # polling the process group, not synchronising
    if alive:
        os.killpg(int(pgid), signal.SIGKILL)
    shutil.rmtree(folder, ignore_errors=True)
    assert not alive, 'the Ray cluster outlived the process that started it'
