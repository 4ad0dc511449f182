"""
``rlses replay``: republish a run, optionally through another estimator into a new record.

``rlses replay RUN.mcap [--rate R] [--topics T ...] [--remap FROM:=TO ...]
[--wait-subscribers N]`` runs ``mcap_player`` (like ``ros2 bag play``).  With
``--estimator rls|demod|newton --params-file SCENARIO.yaml -o OUT.mcap`` it runs, each as its own
process:

1. ``mcap_recorder`` writing OUT.mcap (topics y, theta, dither, gradient, plant_state,
   plant_info, /clock; the estimator's parameters and the scenario go into the metadata);
2. the estimator (``rls_estimator`` / ``demod_estimator`` / ``newton_demod_estimator``,
   node ``estimator``) with
   ``--params-file SCENARIO.yaml -p mode:=lockstep -p use_sim_time:=true``;
3. ``mcap_player`` replaying y, theta, dither, plant_state and plant_info of RUN.mcap once
   the recorder and the estimator subscribe y, theta and dither (the estimator takes the
   dither from the record, as from the controller), paced by the estimator: step k+1 is
   published once the gradient of step k is out, as in the closed loop (an estimator may
   skip a step whose next theta is already there, which it takes for a restart catch-up),

so the estimator runs open loop on the recorded y and theta, and OUT.mcap holds its gradient
beside the replayed data.  The replay ends when every replayed y has a recorded gradient
(or no new gradient came for ``--idle-timeout`` s, or a process failed); then every process
is stopped.  A progress line on stderr says what is starting, then how many steps have a
gradient; a process that fails is named with the line of its log that says why (exit 2 if
it refused its parameters, else 1).  The three run in a namespace of their own
(``--namespace``, default a new one) with their /clock and /diagnostics, like a run.  A
record that cannot be replayed (not an MCAP file, empty, without ``y``) or a scenario that
cannot be read ends the replay before anything starts: one line, exit 2.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional, Sequence

from rlses_ros.core.errors import one_line, RecordError, RlsesError
from rlses_ros.nodes.seal import KEY_VARIABLE
from rlses_ros.records.reader import read_run

from .dds import discovery_env
from .isolation import domain_id, new_namespace, RunLock, validate_namespace
from .plan import namespace_remaps
from .procs import find_executable, NodeGroup, ros_env
from .progress import error_line, ProgressLine

__all__ = ['ESTIMATORS', 'player_command', 'replay_main', 'ros_args']

#: --estimator choice -> executable
ESTIMATORS = {'rls': 'rls_estimator', 'demod': 'demod_estimator',
              'newton': 'newton_demod_estimator'}
#: topics replayed into the estimator
REPLAYED = ['y', 'theta', 'dither', 'plant_state', 'plant_info']
#: s the player gets to exit by itself after the last gradient was recorded
PLAYER_EXIT_TIMEOUT = 15.0
#: topics recorded into the new file
RECORDED = ['y', 'theta', 'dither', 'gradient', 'plant_state', 'plant_info', '/clock']


def _yaml_value(value: object) -> str:
    """Return a parameter value as YAML; strings quoted (``y`` alone is a YAML boolean)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_yaml_value(v) for v in value) + ']'
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def ros_args(parameters: Dict[str, object]) -> List[str]:
    """
    Return ``-p name:=value`` arguments for a parameter dict.

    Parameters
    ----------
    parameters : dict
        Name -> bool, int, float, str or list of them.

    Returns
    -------
    list of str
        Arguments to put after ``--ros-args``.

    """
    out = []
    for name, value in parameters.items():
        out += ['-p', f'{name}:={_yaml_value(value)}']
    return out


def player_command(run: str, rate: float, topics: Optional[Sequence[str]] = None,
                   extra: Optional[Dict[str, object]] = None,
                   remaps: Sequence[str] = ()) -> List[str]:
    """Return the argv of an ``mcap_player`` process (remaps as ``FROM:=TO`` rules)."""
    parameters: Dict[str, object] = {'input': run, 'rate': float(rate)}
    if topics:
        parameters['topics'] = list(topics)
    parameters.update(extra or {})
    remap_args = [arg for rule in remaps for arg in ('-r', rule)]
    return find_executable('mcap_player') + ['--ros-args'] + remap_args + ros_args(parameters)


def _parse(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    """Parse and check the ``rlses replay`` arguments."""
    parser = argparse.ArgumentParser(
        prog='rlses replay',
        description='Republish a recorded run; optionally run an estimator on it into a new '
                    'record.')
    parser.add_argument('run', metavar='RUN.mcap', help='the record to republish')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='time factor (0: as fast as possible; default 1)')
    parser.add_argument('--topics', nargs='+', help='topics to replay (default: all)')
    parser.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                        help='remap rules of the player (with --estimator: of every process), '
                             'e.g. y:=y_old or __ns:=/replay')
    parser.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                        help='start once every replayed topic has N subscribers (at most 10 s)')
    parser.add_argument('--estimator', choices=sorted(ESTIMATORS),
                        help='run this estimator open loop on the recorded y and theta')
    parser.add_argument('--params-file', metavar='SCENARIO.yaml',
                        help='scenario whose parameters the estimator gets (with --estimator)')
    parser.add_argument('-o', '--output', metavar='OUT.mcap',
                        help='record of the estimator run (with --estimator)')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    parser.add_argument('--idle-timeout', type=float, default=10.0,
                        help='s without a new gradient after the player ended (default 10)')
    parser.add_argument('--log-dir', help='folder for the process logs')
    parser.add_argument('--namespace', metavar='NS',
                        help='with --estimator: namespace of the three processes (default: a '
                             'new /rlses_<hex>, or the __ns:= of --remap)')
    args = parser.parse_args(argv)
    if args.rate < 0:
        parser.error(f'--rate: {args.rate!r} is out of range: must be >= 0')
    if args.estimator and not (args.params_file and args.output):
        parser.error('--estimator needs --params-file and -o')
    return args


def _check_inputs(args: argparse.Namespace) -> int:
    """Raise RlsesError for a record or scenario that cannot be replayed; return the steps."""
    if not os.path.isfile(args.run):
        raise RlsesError(f'{args.run}: no such file')
    record = read_run(args.run, decode=False)          # RecordError: not an MCAP file
    if not any(record.messages.values()):
        raise RecordError(f'{args.run}: no messages: {record.message}')
    steps = record.count('y')
    if args.estimator:
        if not steps:
            raise RecordError(f'{args.run}: no y recorded: not a record of an rlses_ros run '
                              f'(topics: {sorted(record.messages)})')
        from rlses_ros.core.scenario import load_scenario
        load_scenario(args.params_file)                 # ScenarioError: unreadable
        if not record.count('dither'):
            raise RecordError(f'{args.run}: has no dither topic, which an estimator needs '
                              "(the controller's dither samples; records made before the "
                              'dither topic cannot drive an estimator)')
    return steps


def _namespace(args: argparse.Namespace) -> str:
    """Return the namespace of a replay: --namespace, a ``__ns:=`` remap, else a new one."""
    for rule in args.remap:
        if rule.startswith('__ns:='):
            return validate_namespace(rule[len('__ns:='):], '--remap __ns')
    return validate_namespace(args.namespace) if args.namespace else new_namespace()


def _exit_code(group: NodeGroup) -> int:
    """Return 2 if every failed process refused its parameters (exit 2), else 1."""
    codes = {p.returncode for p in group.processes if p.poll() not in (None, 0)}
    return 2 if codes == {2} else 1


def _failures(group: NodeGroup) -> List[str]:
    """Return 'NAME exited with code C: <its error line>' for every process that failed."""
    return [f'{p.name} exited with code {p.returncode}: {error_line(p.log_path)}'.rstrip(': ')
            for p in group.processes if p.poll() not in (None, 0)]


def _play(args: argparse.Namespace, group: NodeGroup) -> int:
    """Run the player alone until it ends; return its exit code."""
    extra = {'wait_subscribers': args.wait_subscribers} if args.wait_subscribers else {}
    record = read_run(args.run, decode=False)
    total = sum(len(v) for v in record.messages.values())
    print(f'rlses replay: playing {args.run} ({total} messages, rate {args.rate:g}) ...',
          file=sys.stderr, flush=True)
    player = group.start('player', player_command(args.run, args.rate, args.topics, extra,
                                                  args.remap))
    code = player.wait()
    failures = _failures(group)
    for line in failures:
        print(f'rlses replay: error: {line}', file=sys.stderr)
    return _exit_code(group) if failures else code


def _replay_estimator(args: argparse.Namespace, group: NodeGroup, steps: int,
                      namespace: str) -> int:
    """Run recorder, estimator and player; return 0 when every step got a gradient."""
    remaps = [arg for rule in args.remap for arg in ('-r', rule)] + namespace_remaps(namespace)
    recorder = group.start('recorder', find_executable('mcap_recorder') + ['--ros-args'] +
                           remaps + ros_args({'output': args.output, 'mode': 'lockstep',
                                              'scenario_file': args.params_file,
                                              'topics': RECORDED,
                                              'node_names': ['estimator']}))
    group.start('estimator', find_executable(ESTIMATORS[args.estimator]) + [
        '--ros-args', '--params-file', args.params_file, '-r', '__node:=estimator', *remaps,
        '-p', 'mode:=lockstep', '-p', 'use_sim_time:=true'])
    player = group.start('player', player_command(args.run, args.rate, REPLAYED, {
        'wait_subscribers': 2, 'wait_topics': ['y', 'theta', 'dither'],
        'pace_topic': 'gradient'},
        args.remap + namespace_remaps(namespace)[1::2]))
    from .monitor import RunMonitor
    monitor = RunMonitor(topics=(), recorder_output=args.output, name='rlses_replay',
                         namespace=namespace)
    line = ProgressLine(not args.quiet)
    started = time.monotonic()
    try:
        last, idle_since = -1, None
        while True:
            monitor.spin_once(0.1)
            gradients = monitor.recorded.get('gradient', 0)
            with monitor.lock:
                waiting = [f'{name} {values["start_gate"]}'
                           for name, values in sorted(monitor.diagnostics.items())
                           if 'start_gate' in values]
            if gradients == 0:
                line.show(f'starting {len(group.processes)} processes (recorder, estimator, '
                          'player) ...' + ('  waiting: ' + '; '.join(waiting) if waiting
                                           else ''))
            else:
                rate = gradients / max(time.monotonic() - started, 1e-9)
                line.show(f'step {gradients}/{steps} have a gradient  ({rate:.0f} steps/s)')
            fetched = monitor.diagnostic('recorder', 'parameters') in (   # (the estimator's
                'fetched', 'given up')                   # parameters: before it is stopped)
            if (gradients >= steps and fetched) or recorder.poll() is not None \
                    or _failures(group):
                break
            if player.poll() is None:
                continue
            if gradients != last:
                last, idle_since = gradients, time.monotonic()
            elif time.monotonic() - idle_since > args.idle_timeout:
                break
    finally:
        monitor.close()
    try:
        if not _failures(group):
            player.wait(timeout=PLAYER_EXIT_TIMEOUT)   # it exits once its data is acked
    except subprocess.TimeoutExpired:
        pass
    failures = _failures(group)          # before stop: SIGINT exits are no failures
    failed_code = _exit_code(group)
    codes = group.stop([p for p in group.processes if p is not recorder])
    codes.update(group.stop([recorder]))
    try:
        gradients = read_run(args.output, decode=False).count('gradient')
    except (OSError, RecordError):
        gradients = 0
    line.show(f'step {gradients}/{steps} have a gradient', final=True)
    for failure in failures:
        print(f'rlses replay: error: {failure}', file=sys.stderr)
    if failures:
        return failed_code
    print(f'{args.output}: {gradients} of {steps} steps have a gradient '
          f"(exit codes: {', '.join(f'{k} {v}' for k, v in codes.items())})")
    return 0 if gradients >= steps and codes.get('recorder') == 0 else 1


def replay_main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run ``rlses replay``.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments after ``replay``.

    Returns
    -------
    int
        0 on success; 2 (one line) for bad input; 1 if the replay failed; 130 on SIGINT.

    """
    args = _parse(argv)
    work = tempfile.mkdtemp(prefix='rlses_replay_')
    log_dir = args.log_dir or os.environ.get('ROS_LOG_DIR') or os.path.join(work, 'log')
    lock = None
    try:
        steps = _check_inputs(args)
        env = discovery_env(ros_env(log_dir=log_dir), work)
        env.pop(KEY_VARIABLE, None)    # the record's tags are another run's: accept them
        with NodeGroup(env, log_dir=log_dir) as group:
            if not args.estimator:
                return _play(args, group)
            namespace = _namespace(args)
            domain = domain_id(env.get('ROS_DOMAIN_ID') or 0, 'ROS_DOMAIN_ID')
            lock = RunLock(domain, namespace).acquire()
            group.pass_fds = (lock.fd,)
            return _replay_estimator(args, group, steps, namespace)
    except KeyboardInterrupt:
        return 130
    except (RlsesError, OSError) as err:
        print(f'rlses replay: error: {one_line(err)}', file=sys.stderr)
        return 2
    finally:
        if lock is not None:
            lock.release()
        shutil.rmtree(work, ignore_errors=True)
