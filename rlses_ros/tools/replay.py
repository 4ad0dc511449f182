"""
``rlses replay``: republish a run, optionally through another estimator into a new record.

``rlses replay RUN.mcap [--rate R] [--topics T ...] [--remap FROM:=TO ...]
[--wait-subscribers N]`` runs ``mcap_player`` (like ``ros2 bag play``).  With
``--estimator rls|demod --params-file SCENARIO.yaml -o OUT.mcap`` it runs, each as its own
process:

1. ``mcap_recorder`` writing OUT.mcap (topics y, theta, dither, gradient, plant_state,
   plant_info, /clock; the estimator's parameters and the scenario go into the metadata);
2. the estimator (``rls_estimator`` / ``demod_estimator``, node ``estimator``) with
   ``--params-file SCENARIO.yaml -p mode:=lockstep -p use_sim_time:=true``;
3. ``mcap_player`` replaying y, theta, dither, plant_state and plant_info of RUN.mcap once
   the recorder and the estimator subscribe y, theta and dither (the estimator takes the
   dither from the record, as from the controller), paced by the estimator: step k+1 is
   published once the gradient of step k is out, as in the closed loop (an estimator may
   skip a step whose next theta is already there, which it takes for a restart catch-up),

so the estimator runs open loop on the recorded y and theta, and OUT.mcap holds its gradient
beside the replayed data.  The replay ends when every replayed y has a recorded gradient
(or no new gradient came for ``--idle-timeout`` s); then every process is stopped.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional, Sequence

from rlses_ros.core.errors import RecordError
from rlses_ros.records.reader import read_run

from .procs import find_executable, NodeGroup, ros_env

__all__ = ['ESTIMATORS', 'player_command', 'replay_main', 'ros_args']

#: --estimator choice -> executable
ESTIMATORS = {'rls': 'rls_estimator', 'demod': 'demod_estimator'}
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
    parser.add_argument('run', metavar='RUN.mcap')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='time factor (0: as fast as possible; default 1)')
    parser.add_argument('--topics', nargs='+', help='topics to replay (default: all)')
    parser.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                        help='remap rules of the player (with --estimator: of every process), '
                             'e.g. y:=y_old or __ns:=/replay')
    parser.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                        help='start once every replayed topic has N subscribers (at most 10 s)')
    parser.add_argument('--estimator', choices=sorted(ESTIMATORS))
    parser.add_argument('--params-file', metavar='SCENARIO.yaml')
    parser.add_argument('-o', '--output', metavar='OUT.mcap')
    parser.add_argument('--idle-timeout', type=float, default=10.0,
                        help='s without a new gradient after the player ended (default 10)')
    parser.add_argument('--log-dir', help='folder for the process logs')
    args = parser.parse_args(argv)
    if args.rate < 0:
        parser.error(f'--rate: {args.rate!r} is out of range: must be >= 0')
    if args.estimator and not (args.params_file and args.output):
        parser.error('--estimator needs --params-file and -o')
    return args


def _play(args: argparse.Namespace, group: NodeGroup) -> int:
    """Run the player alone until it ends; return its exit code."""
    extra = {'wait_subscribers': args.wait_subscribers} if args.wait_subscribers else {}
    player = group.start('player', player_command(args.run, args.rate, args.topics, extra,
                                                  args.remap))
    return player.wait()


def _replay_estimator(args: argparse.Namespace, group: NodeGroup) -> int:
    """Run recorder, estimator and player; return 0 when every step got a gradient."""
    record = read_run(args.run, decode=False)
    if not record.count('dither'):
        raise RecordError(f'{args.run}: has no dither topic, which an estimator needs (the '
                          "controller's dither samples; records made before the dither "
                          'topic cannot drive an estimator)')
    steps = record.count('y')
    remaps = [arg for rule in args.remap for arg in ('-r', rule)]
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
        args.remap))
    from .monitor import RunMonitor
    monitor = RunMonitor(topics=(), recorder_output=args.output, name='rlses_replay')
    try:
        last, idle_since = -1, None
        while True:
            monitor.spin_once(0.1)
            gradients = monitor.recorded.get('gradient', 0)
            if gradients >= steps or recorder.poll() is not None:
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
        player.wait(timeout=PLAYER_EXIT_TIMEOUT)   # it exits once its data is acknowledged
    except subprocess.TimeoutExpired:
        pass
    codes = group.stop([p for p in group.processes if p is not recorder])
    codes.update(group.stop([recorder]))
    gradients = monitor.recorded.get('gradient', 0)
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
        0 on success.

    """
    args = _parse(argv)
    if not os.path.isfile(args.run):
        print(f'rlses replay: {args.run}: no such file', file=sys.stderr)
        return 1
    log_dir = args.log_dir or os.environ.get('ROS_LOG_DIR') or tempfile.mkdtemp(
        prefix='rlses_replay_')
    try:
        with NodeGroup(ros_env(log_dir=log_dir), log_dir=log_dir) as group:
            if args.estimator:
                return _replay_estimator(args, group)
            return _play(args, group)
    except (KeyboardInterrupt, RecordError, FileNotFoundError) as err:
        if not isinstance(err, KeyboardInterrupt):
            print(f'rlses replay: {err}', file=sys.stderr)
        return 1
