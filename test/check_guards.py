"""
Disable each hardening guard in turn and check that its test fails (issue 14's acceptance).

Usage: ``python test/check_guards.py [WORD ...]`` (only the guards whose name contains a
WORD).  It copies HEAD into a temporary git worktree, replaces one line of a guard there,
runs the guard's test against that copy (``PYTHONPATH``; the nodes started by the test
import it too) inside a private network namespace (``unshare -n``, root), restores the
line and prints one row per guard: "FAILS (guard needed)" is the expected result.  Not
collected by pytest (a few minutes a guard on two cores).
"""
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: (guard, file, line with the guard, what replaces it, the test that must then fail)
CASES = [
    ('namespace per run', 'rlses_ros/tools/run.py',
     'namespace = validate_namespace(namespace) if namespace else new_namespace()',
     "namespace = '/'",
     'test/test_isolation.py'
     '::test_two_runs_at_once_in_one_domain_give_what_each_gives_alone'),
    ('run lock', 'rlses_ros/tools/isolation.py',
     'fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)',
     'pass',
     'test/test_isolation.py'
     '::test_a_run_refuses_to_start_while_another_run_holds_its_namespace'),
    ('parent-death signal', 'rlses_ros/tools/child.py',
     'return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) == 0',
     'return True',
     'test/test_isolation.py'
     '::test_the_nodes_of_a_killed_run_end_and_the_record_is_finished'),
    ('exit 128+signal', 'rlses_ros/tools/run.py',
     'return 128 + int(sig)',
     'return 0',
     'test/test_isolation.py'
     '::test_a_signal_ends_a_run_with_128_plus_the_signal_and_a_finished_record'),
    ('default signals in children', 'rlses_ros/tools/child.py',
     'signal.signal(sig, signal.SIG_DFL)',
     'pass',
     'test/test_isolation.py'
     '::test_processes_started_from_a_thread_get_default_signals_too'),
    ('handler swap before fork', 'rlses_ros/tools/procs.py',
     'saved[sig] = signal.signal(sig, _ignore)',
     'pass',
     'test/test_isolation.py'
     '::test_processes_start_with_default_signals_when_sigint_is_ignored'),
    ('stamps far ahead dropped', 'rlses_ros/nodes/estimator.py',
     'if ref is not None and ns > ref + LEAD * self.dt_ns:',
     'if False:',
     'test/test_outsiders.py'
     '::test_stamps_far_ahead_are_dropped_before_they_are_buffered'),
    ('keep-all readers', 'rlses_ros/nodes/qos.py',
     '        qos.history = HistoryPolicy.KEEP_ALL',
     '        pass',
     'test/test_outsiders.py'
     '::test_a_flood_slows_the_loop_but_cannot_freeze_or_bend_it'),
    ('estimator holds last output', 'rlses_ros/nodes/estimator.py',
     'grad = self.core.output                       # held',
     'grad = self.core.gradient  # held',
     'test/test_outsiders.py'
     '::test_the_estimator_holds_its_last_output_on_a_dropped_input'),
    ('stall detector', 'rlses_ros/nodes/stall.py',
     '        if self.done or self.last is None or not self.timeout:',
     '        if True:',
     'test/test_outsiders.py'
     '::test_every_loop_node_reports_its_own_stall_and_its_recovery'),
    ('run-level stall watch', 'rlses_ros/tools/watch.py',
     "raise RunFailure(f'the loop stalled: no new step",
     "return\n        raise RunFailure(f'the loop stalled: no new step",
     'test/test_outsiders.py'
     '::test_a_stalled_loop_ends_the_run_naming_the_stalled_node'),
    ('no second step 0 after a restart', 'rlses_ros/nodes/controller.py',
     '        if self.integrated or self.step:\n',
     '        if False:\n',
     'test/test_hardening.py'
     '::test_a_restarted_controller_whose_readers_match_late_sends_no_second_step_0'),
    ('controller resumes', 'rlses_ros/nodes/controller.py',
     '            self.resume(ns)\n',
     '            pass\n',
     'test/test_outsiders.py'
     '::test_a_controller_restarted_after_the_history_resumes_at_the_loops_step'),
]


def main(only):
    """Check every guard (or those named); return the number that passed without it."""
    tmp = tempfile.mkdtemp(prefix='rlses_guards_')
    tree = os.path.join(tmp, 'tree')
    subprocess.run(['git', '-C', ROOT, 'worktree', 'add', '--detach', '-q', tree, 'HEAD'],
                   check=True)
    env = dict(os.environ, PYTHONPATH=tree, ROS_LOG_DIR=os.path.join(tmp, 'log'))
    isolated = ['unshare', '-n', 'sh', '-c', 'ip link set lo up && exec "$@"', 'isolated']
    missing = 0
    try:
        for case in CASES:
            missing += _check(case, only, tree, env, isolated)
    finally:
        subprocess.run(['git', '-C', ROOT, 'worktree', 'remove', '--force', tree])
        shutil.rmtree(tmp, ignore_errors=True)
    return missing


def _check(case, only, tree, env, isolated):
    """Run one guard's test with the guard replaced; return 1 if it passed all the same."""
    name, path, old, new, test = case
    if only and not any(o in name for o in only):
        return 0
    path = os.path.join(tree, path)
    with open(path, encoding='utf-8') as f:
        text = f.read()
    assert text.count(old) == 1, (name, text.count(old))
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text.replace(old, new))
    try:
        done = subprocess.run(isolated + [sys.executable, '-m', 'pytest', test, '-q', '-x',
                                          '-p', 'no:cacheprovider', '--timeout', '300'],
                              cwd=tree, env=env, capture_output=True, text=True)
    finally:
        with open(path, 'w', encoding='utf-8') as f:
            f.write(text)
    lines = done.stdout.splitlines()
    verdict = 'FAILS (guard needed)' if done.returncode else 'PASSES without its guard!'
    summary = [line for line in lines if line.strip()][-1:]
    print(f'{name:34s} {verdict}  {summary}', flush=True)
    for line in [line for line in lines if line.startswith('E ')][:2]:
        print('    ', line[:160], flush=True)
    return int(done.returncode == 0)


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
