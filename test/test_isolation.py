"""
Runs that never mix, processes that die with their run, a suite that works however started.

Every test starts real ``rlses run`` processes (or the process helpers) and fails without the
guard it names: the namespace of a run (two runs in one explicit domain), the sections of a
scenario in a namespace, the lock of a (domain, namespace), the parent-death signal of the
nodes, the stop watchdog of a node whose teardown hangs, the exit codes of an interrupted
run, and the default signal actions of started processes when the suite itself runs with
SIGINT ignored, and the domain leases of the suite itself.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from conftest import (alive, descendants, node_argv, quadratic_scenario, TIMEOUT,
                      write_scenario)
import pytest
from rlses_ros.core.errors import RecordError
from rlses_ros.records.reader import read_run
from rlses_ros.tools.procs import find_executable

pytestmark = pytest.mark.ros

RLSES = find_executable('rlses')


def rlses(spawn_piped, name, *args):
    """Start ``rlses ARGS...`` with pipes (stopped with the test's NodeGroup)."""
    return spawn_piped(name, RLSES + [str(a) for a in args])


def finish(process, timeout=TIMEOUT):
    """Wait for a piped process; return (exit code, stdout, stderr) as text."""
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out.decode(), err.decode()


def recorded(path, topic='theta'):
    """Return the messages of ``topic`` in the (growing) record at ``path`` so far."""
    try:
        return read_run(str(path), decode=False).count(topic)
    except RecordError:                 # not there yet, or its first bytes not yet written
        return 0


def wait_until(condition, what, timeout=TIMEOUT, details=lambda: ''):
    """Poll ``condition`` until it is true (bounded); ``details()`` goes into the failure."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}\n{details()}'
        time.sleep(0.05)


# -- (1) two runs at once in one domain -----------------------------------------------------
def test_two_runs_at_once_in_one_domain_give_what_each_gives_alone(spawn_piped, ros_env,
                                                                   tmp_path):
    """
    Two lockstep runs in the same explicit ROS_DOMAIN_ID: byte-identical exports.

    Without the namespace per run (``--namespace /`` for both) the records hold both runs
    and the recorders' counts are read by the wrong run.
    """
    path = write_scenario(tmp_path / 'quad.yaml', quadratic_scenario(noise_sigma=0.05,
                                                                     duration=2.0))
    domain = ros_env['ROS_DOMAIN_ID']

    def start(name, seed):
        return rlses(spawn_piped, name, 'run', path, '--seed', seed, '--quiet',
                     '--domain-id', domain, '-o', tmp_path / f'{name}.mcap')

    together = [start('together_1', 1), start('together_2', 2)]
    results = [finish(p) for p in together]
    for code, out, err in results:
        assert code == 0, err
    alone = [finish(start('alone_1', 1)), finish(start('alone_2', 2))]
    for code, out, err in alone:
        assert code == 0, err
    for seed in (1, 2):
        for name in (f'together_{seed}', f'alone_{seed}'):
            export = subprocess.run(RLSES + ['export', tmp_path / f'{name}.mcap', '-o',
                                             tmp_path / f'{name}.csv'], capture_output=True)
            assert export.returncode == 0, export.stderr
        together_csv = (tmp_path / f'together_{seed}.csv').read_bytes()
        assert together_csv == (tmp_path / f'alone_{seed}.csv').read_bytes(), seed
        record = read_run(str(tmp_path / f'together_{seed}.mcap'))
        assert record.count('theta') == record.count('y') == 200, seed
        assert record.count('plant_info') == 1
        clock = record.log_times[record.find_topic('clock')].tolist()   # (reliable)
        assert len(clock) == len(set(clock)) == 200        # every step, one run's clock only
        info = record.run_info
        assert info['domain_id'] == domain and info['namespace'].startswith('/rlses_')
        for array in record.messages[record.find_topic('diagnostics')]:
            for status in array.status:                     # only this run's nodes
                assert status.hardware_id.startswith(info['namespace'] + '/'), status
    assert (tmp_path / 'together_1.csv').read_bytes() != (tmp_path / 'together_2.csv'
                                                          ).read_bytes()
    namespaces = {read_run(str(tmp_path / f'together_{s}.mcap')).run_info['namespace']
                  for s in (1, 2)}
    assert len(namespaces) == 2
    for code, out, err in results:
        assert 'namespace /rlses_' in out and f'domain {domain}' in out


def test_a_namespaced_node_keeps_its_scenario_section(nodes, probe, tmp_path):
    """``-r __ns:=/a`` by hand: the section ``controller:`` still reaches /a/controller."""
    sections = quadratic_scenario(controller={'gain': 3.5, 'rate_limit': 0.25})
    path = write_scenario(tmp_path / 'quad.yaml', sections)
    probe.processes = [nodes.start('controller', node_argv(
        'es_controller', 'controller', path, remaps=['__ns:=/a']))]
    assert probe.get_parameters('a/controller', 'gain', 'rate_limit') == [3.5, 0.25]


# -- (4) one run per (domain, namespace); nodes die with their run ---------------------------
def test_a_run_refuses_to_start_while_another_run_holds_its_namespace(spawn_piped, ros_env,
                                                                      tmp_path):
    path = write_scenario(tmp_path / 'endless.yaml', quadratic_scenario(duration=0.0))
    domain = ros_env['ROS_DOMAIN_ID']
    first = rlses(spawn_piped, 'first', 'run', path, '--no-record', '--quiet',
                  '--domain-id', domain, '--namespace', '/shared')
    wait_until(lambda: len(descendants(first.pid)) == 3, 'the first run to start its nodes')
    nodes_of_first = descendants(first.pid)
    code, out, err = finish(rlses(spawn_piped, 'second', 'run', path, '--no-record',
                                  '--quiet', '--domain-id', domain, '--namespace', '/shared'))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert 'still alive in domain' in lines[0] and '/shared' in lines[0], lines
    assert str(nodes_of_first[0]) in lines[0] or str(first.pid) in lines[0], lines
    code, out, err = finish(rlses(spawn_piped, 'elsewhere', 'run', path, '--quiet',
                                  '--no-record', '--domain-id', domain, '--duration', '0.5'))
    assert code == 0, err                          # a run in its own namespace may start
    first.send_signal(signal.SIGINT)
    assert first.wait(timeout=TIMEOUT) == 130


def test_the_nodes_of_a_killed_run_end_and_the_record_is_finished(spawn_piped, ros_env,
                                                                  tmp_path):
    """SIGKILL of ``rlses run``: every node gets SIGTERM (parent-death signal) and ends."""
    path = write_scenario(tmp_path / 'endless.yaml', quadratic_scenario(duration=0.0))
    output = tmp_path / 'killed.mcap'
    run = rlses(spawn_piped, 'run', 'run', path, '--quiet', '-o', output,
                '--domain-id', ros_env['ROS_DOMAIN_ID'])
    wait_until(lambda: len(descendants(run.pid)) == 4, 'the run to start its nodes')
    children = descendants(run.pid)
    wait_until(lambda: recorded(output) > 100, '100 steps recorded')
    os.killpg(run.pid, signal.SIGKILL)                 # the run's whole process group
    run.wait(timeout=TIMEOUT)

    def node_logs():             # where a node hung, if one did (the stop watchdog's stacks)
        return '\n'.join(f'== {p.name}\n{p.read_text()[-4000:]}' for p in
                         sorted(Path(ros_env['ROS_LOG_DIR']).glob('rlses_run_*/*.log')))
    wait_until(lambda: not [pid for pid in children if alive(pid)], 'every node to end',
               details=node_logs)
    record = read_run(str(output))
    assert not record.truncated, (record.message, node_logs())   # the recorder finished it
    assert record.count('theta') > 100


#: a node whose teardown blocks in C holding the GIL, as a deadlock inside rclpy would
STUCK_NODE = """
import ctypes, sys
from rclpy.node import Node
from rlses_ros.nodes import main


class Stuck(Node):
    kind = 'stuck'

    def __init__(self, argv=None):
        super().__init__('stuck')

    def start_line(self):
        return 'stuck: up'

    def shutdown(self):
        pass

    def destroy_node(self):
        ctypes.PyDLL(None).sleep(3600)


main.STOP_TIMEOUT = 1.0
sys.exit(main.run_node(Stuck, []))
"""


def test_a_stop_that_hangs_ends_at_the_bound_with_every_thread_stack(spawn_piped):
    """
    A node whose teardown deadlocks (here: in C with the GIL held) still ends: exit 1.

    The stop watchdog (faulthandler's C thread) dumps the stacks, so the log says where it
    hung.  Without it the process sleeps for an hour and communicate() times out.
    """
    process = spawn_piped('stuck', [sys.executable, '-c', STUCK_NODE])
    seen = b''
    while b'stuck: up' not in seen:
        line = process.stderr.readline()
        assert line, seen.decode(errors='replace')       # (it ended before it was up)
        seen += line
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=TIMEOUT)
    err = err.decode(errors='replace')
    assert process.returncode == 1, err
    assert 'Timeout (0:00:01)!' in err and 'in destroy_node' in err, err
    assert 'in run_node' in err, err                  # the main thread's whole stack


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_a_run_with_128_plus_the_signal_and_a_finished_record(
        sig, spawn_piped, ros_env, tmp_path):
    path = write_scenario(tmp_path / 'endless.yaml', quadratic_scenario(duration=0.0))
    output = tmp_path / 'stopped.mcap'
    run = rlses(spawn_piped, 'run', 'run', path, '--quiet', '--json', '-o', output,
                '--domain-id', ros_env['ROS_DOMAIN_ID'])
    wait_until(lambda: len(descendants(run.pid)) == 4, 'the run to start its nodes')
    children = descendants(run.pid)
    wait_until(lambda: recorded(output) > 100, '100 steps recorded')
    run.send_signal(sig)
    code, out, err = finish(run)
    assert code == 128 + sig, err
    assert not [pid for pid in children if alive(pid)]
    record = read_run(str(output))
    assert not record.truncated and record.count('theta') > 100
    assert f'stopped by {signal.Signals(sig).name}' in err


def test_temporary_folders_are_removed_and_ros_log_dir_is_kept(spawn_piped, ros_env,
                                                               tmp_path, monkeypatch):
    temp, logs = tmp_path / 'tmp', tmp_path / 'user_logs'
    temp.mkdir()
    path = write_scenario(tmp_path / 'quad.yaml', quadratic_scenario(duration=0.3))
    env = dict(ros_env, TMPDIR=str(temp), ROS_LOG_DIR=str(logs))
    process = subprocess.run(RLSES + ['run', path, '--quiet', '-o', str(tmp_path / 'r.mcap'),
                                      '--domain-id', ros_env['ROS_DOMAIN_ID']],
                             env=env, capture_output=True, timeout=TIMEOUT)
    assert process.returncode == 0, process.stderr
    assert [p.name for p in temp.iterdir()] == ['rlses_locks_%d' % os.getuid()]
    assert not list((temp / f'rlses_locks_{os.getuid()}').iterdir())
    runs = list(logs.glob('rlses_run_*'))
    assert len(runs) == 1
    assert {p.name for p in runs[0].iterdir()} == {'plant.log', 'estimator.log',
                                                   'controller.log', 'recorder.log'}
    assert list(logs.glob('*.log'))                 # rclpy's own log files


# -- (6) the suite's process helpers with SIGINT ignored ------------------------------------
IGNORED = """
import signal, sys
signal.signal(signal.SIGINT, signal.SIG_IGN)     # as `make test &` or CI may start us
from rlses_ros.tools.procs import NodeGroup, ros_env
with NodeGroup(ros_env(), log_dir=sys.argv[1], timeout=5.0) as group:
    group.start('sleeper', ['sleep', '600'])
print(group.exit_codes['sleeper'])
"""


IGNORED_IN_A_THREAD = """
import signal, sys, threading, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
from rlses_ros.tools.procs import NodeGroup, ros_env
codes = {}
def work():                       # (only the main thread can swap handlers before a fork)
    with NodeGroup(ros_env(), log_dir=sys.argv[1], timeout=5.0) as group:
        sleeper = group.start('sleeper', ['sleep', '600'])
        deadline = time.monotonic() + 60
        while not open(f'/proc/{sleeper.pid}/cmdline', 'rb').read().startswith(b'sleep'):
            assert time.monotonic() < deadline, 'sleep never started'
            time.sleep(0.01)      # (polls a condition: the exec of sleep)
    codes.update(group.exit_codes)
thread = threading.Thread(target=work)
thread.start()
thread.join()
print(codes['sleeper'])
"""


def test_processes_start_with_default_signals_when_sigint_is_ignored(tmp_path):
    """A process started while SIGINT is ignored still ends on the SIGINT of stop_all."""
    done = subprocess.run([sys.executable, '-c', IGNORED, str(tmp_path)],
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) == -signal.SIGINT
    assert Path(tmp_path, 'sleeper.log').exists()


def test_processes_started_from_a_thread_get_default_signals_too(tmp_path):
    """From a thread the handler swap is impossible: tools/child.py resets them before exec."""
    done = subprocess.run([sys.executable, '-c', IGNORED_IN_A_THREAD, str(tmp_path)],
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) == -signal.SIGINT


# -- (7) the suite's own domains --------------------------------------------------------------
def test_the_suites_domains_are_leased_once_across_processes(tmp_path, monkeypatch):
    """
    A domain another process holds is skipped, a held one is never handed out twice.

    Without the lease two pytest sessions at once met in one domain now and then (a test saw
    the other session's topics).  Three domains in a folder of this test only, so that the
    suites running beside it keep theirs.
    """
    import conftest
    monkeypatch.setattr(conftest, 'DOMAIN_LOCKS', str(tmp_path))
    monkeypatch.setattr(conftest, 'DOMAINS', 3)
    first = conftest.FIRST_DOMAIN
    holder = subprocess.Popen(       # another session: holds the lock of the first domain
        [sys.executable, '-c', 'import fcntl, os, sys; '
         f'fd = os.open({str(tmp_path / f"{first}.lock")!r}, os.O_RDWR | os.O_CREAT); '
         'fcntl.flock(fd, fcntl.LOCK_EX); print("held", flush=True); sys.stdin.read()'],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    leases = []
    try:
        assert holder.stdout.readline() == 'held\n'
        leases = [conftest.lease_domain() for _ in range(2)]
        assert sorted(d for d, _ in leases) == [first + 1, first + 2]
        with pytest.raises(RuntimeError, match=f'{first}..{first + 2}'):
            conftest.lease_domain()
        conftest.release_domain(leases.pop(0)[1])        # freed in this process: leased again
        leases.append(conftest.lease_domain())
        assert sorted(d for d, _ in leases) == [first + 1, first + 2]
    finally:
        holder.communicate('', timeout=TIMEOUT)       # its lock goes with it
        for _, fd in leases:
            conftest.release_domain(fd)
    leases = []
    try:                                    # a holder's exit frees its domain
        leases = [conftest.lease_domain() for _ in range(3)]
        assert sorted(d for d, _ in leases) == [first, first + 1, first + 2]
    finally:
        for _, fd in leases:
            conftest.release_domain(fd)
