"""
``rlses run``: every node of a scenario as its own OS process, over real DDS.

The orchestrator starts the plant, the estimator, the controller and (by default) the MCAP
recorder, each with the scenario as ``--params-file`` plus a file of overrides, watches the
run through ``plant_state`` / ``theta_hat`` / ``/diagnostics`` (printing a progress line),
stops every node when the plant reports the last step and the recorder has written every
step, and prints a metrics summary.  Lockstep mode (default) steps on simulation time as
fast as the machine allows; ``--realtime`` runs wall-clock timers at the configured rates.
"""

import argparse
import json
import os
import random
import signal
import sys
import tempfile
import time

import numpy as np
from rlses_ros.core.errors import RlsesError
from rlses_ros.core.registry import executable
from rlses_ros.core.scenario import load_scenario
from rlses_ros.records.arrays import hold

from .dds import discovery_env
from .monitor import DEFAULT_WATCH, RunMonitor
from .plan import node_commands
from .procs import NodeGroup, ros_env

__all__ = ['run_main', 'run_scenario', 'RunResult', 'summarize', 'format_summary']

#: s to wait after the last step for the monitor's topics to be complete (a late DDS match
#: gets them from the transient-local history)
_GRACE = 10.0


class RunResult:
    """What a run produced: the record path, per-step arrays seen live, exit codes."""

    def __init__(self, record, arrays, exit_codes, steps, wall_time, info):
        self.record = record
        self.arrays = arrays
        self.exit_codes = exit_codes
        self.steps = steps
        self.wall_time = wall_time
        self.info = info


def run_scenario(scenario, output=None, seed=None, duration=None, realtime=False,
                 record=True, progress=True, domain_id=None, log_dir=None, timeout=None,
                 live_topics=(), prefixes=None):
    """
    Run ``scenario`` through the node processes; return a :class:`RunResult`.

    ``live_topics``: further JointState topics (``y``, ``theta``, ``gradient``) that the
    in-process monitor keeps; they appear in ``RunResult.arrays`` beside ``t``,
    ``theta_hat`` and ``plant_state``.  ``prefixes``: {node: command} that starts that
    node's process, e.g. ``{'plant': ['ip', 'netns', 'exec', 'robot']}`` (another network
    namespace: :mod:`rlses_ros.tools.netns`).
    """
    mode = 'realtime' if realtime else 'lockstep'
    if record and output is None:
        os.makedirs('runs', exist_ok=True)
        output = os.path.join('runs', f'{scenario.name}_{time.strftime("%Y%m%d_%H%M%S")}.mcap')
    log_dir = log_dir or tempfile.mkdtemp(prefix='rlses_run_')
    cmds, kinds, params = node_commands(scenario, mode, seed, duration,
                                        output if record else None, log_dir,
                                        watch=DEFAULT_WATCH + tuple(live_topics))
    pp = params['plant']
    dt = pp['sample_time'] if mode == 'lockstep' else 1.0 / pp['rate']
    total = int(round(pp['duration'] / dt)) if pp['duration'] else None
    if domain_id is None:
        domain_id = os.environ.get('ROS_DOMAIN_ID') or random.randint(100, 199)
    env = discovery_env(ros_env(domain_id=domain_id, log_dir=log_dir), log_dir)
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)      # the in-process monitor joins the same domain
    t_start = time.monotonic()
    codes = {}
    interrupted = []
    old_handlers = {s: signal.signal(s, lambda *a: interrupted.append(a[0]))
                    for s in (signal.SIGINT, signal.SIGTERM)}
    recorded = set()
    if record:
        recorded = {t.lstrip('/') for t in executable('mcap_recorder').resolve(
            scenario.params('recorder'), 'recorder')['topics']}
    monitor = RunMonitor(mode, DEFAULT_WATCH + tuple(live_topics)).start()
    try:
        with NodeGroup(env=env, log_dir=log_dir) as group:
            procs = {node: group.start(node, list((prefixes or {}).get(node, ())) + cmds[node])
                     for node in ('recorder', 'plant', 'estimator', 'controller') if node in cmds}
            last_print = 0.0
            final_seen = None
            limit = timeout if timeout is not None else (
                (pp['duration'] or 1e9) * (1.5 if realtime else 20) + 60)
            while not interrupted:
                time.sleep(0.05)          # polling the monitor's state, not synchronising
                now = time.monotonic()
                dead = {n: p.poll() for n, p in procs.items() if p.poll() is not None}
                if dead:
                    raise RlsesError('node exited early: ' + '; '.join(
                        f'{n} (exit {c}): {_tail(procs[n].log_path)}' for n, c in dead.items()))
                if progress and now - last_print > 0.5:
                    last_print = now
                    _progress(monitor, total, dt, now - t_start)
                if final_seen is None and (monitor.final_stamp is not None or (
                        realtime and _diag(monitor, 'plant', 'finished') == 'true')):
                    final_seen = now                   # (real time, volatile: may be missed)
                if final_seen is not None and _complete(monitor, realtime, recorded,
                                                        now - final_seen):
                    break
                if now - t_start > limit:
                    raise RlsesError(f'run did not finish within {limit:.0f} s '
                                     f'(steps so far: {len(monitor.state)})')
            nodes = [p for n, p in procs.items() if n != 'recorder']
            group.stop(nodes)                                 # the recorder finishes last
            codes = group.stop([procs['recorder']] if 'recorder' in procs else [])
    finally:
        monitor.close()
        for s, h in old_handlers.items():
            signal.signal(s, h)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    if progress:
        _progress(monitor, total, dt, time.monotonic() - t_start, end='\n')
    wall = time.monotonic() - t_start
    arrays = _live_arrays(monitor, realtime)
    return RunResult(output if record else None, arrays, codes, len(monitor.state), wall,
                     {'kinds': kinds, 'params': params, 'interrupted': bool(interrupted),
                      'diagnostics': dict(monitor.diagnostics)})


def _diag(monitor, node, key):
    """Return the latest /diagnostics value ``key`` of ``node`` (None if not seen)."""
    with monitor.lock:
        return monitor.diagnostics.get(node, {}).get(key)


def _complete(monitor, realtime, recorded, since):
    """
    Return True once a run whose plant reported its last step ``since`` s ago is complete.

    Lockstep: the monitor's topics have every step, and the recorder has recorded every
    step of the loop's topics.  Real time: the controller has stopped (its 'final'
    theta_hat, the plant's last step), and the recorder has every plant step and every
    theta_hat the monitor saw (the other nodes publish at their own rates).  A late DDS
    match is given :data:`_GRACE` s (the recorder twice that, then the run stops anyway).
    """
    steps = len(monitor.state)
    if realtime:
        if 'theta_hat' not in monitor.finals and _diag(
                monitor, 'controller', 'finished') != 'true' and since < _GRACE:
            return False
        wanted = {'y': steps, 'plant_state': steps, 'theta_hat': len(monitor.theta_hat)}
    else:
        if since < _GRACE and not all(len(s) >= steps for s in monitor.live.values()):
            return False
        wanted = dict.fromkeys(('y', 'theta', 'theta_hat', 'dither', 'gradient',
                                'plant_state'), steps)
    done = all(monitor.recorded.get(t, 0) >= n for t, n in wanted.items() if t in recorded)
    if not done and since > 2 * _GRACE:
        sys.stderr.write('rlses run: the recorder did not report every step within '
                         f'{2 * _GRACE:.0f} s; stopping anyway\n')
        return True
    return done


def _tail(path, lines=3):
    """Last lines of a log file (for error messages)."""
    try:
        with open(path, encoding='utf-8', errors='replace') as f:
            return ' | '.join(f.read().strip().splitlines()[-lines:])
    except (OSError, TypeError):
        return '(no log)'


def _progress(monitor, total, dt, elapsed, end='\r'):
    steps = len(monitor.state)
    th = monitor.theta_hat[max(monitor.theta_hat)] if monitor.theta_hat else []
    of = f'/{total}' if total else ''
    rate = steps / elapsed if elapsed > 0 else 0.0
    sys.stderr.write(f'step {steps}{of}  t={steps * dt:7.2f} s  theta_hat='
                     f'{np.array2string(np.asarray(th), precision=4)}  '
                     f'({rate:.0f} steps/s)   {end}')
    sys.stderr.flush()


def _live_arrays(monitor, realtime):
    """
    Return what the monitor saw as arrays (None if nothing).

    Every live topic as ``<topic>`` (values by stamp) and ``<topic>_t`` (its stamps in s).
    ``t``: the plant's steps (the stamps of ``plant_state``), with ``theta_hat`` and
    ``plant_state`` at each: lockstep, the samples of the step (the steps that have
    both); real time, where the nodes stamp with their own clocks, the newest theta_hat
    stamped at or before the step (:func:`rlses_ros.records.arrays.hold`, as in a record),
    and ``t`` counts from the first step.
    """
    out = {}
    for topic, store in monitor.live.items():
        own = sorted(store)
        if own:
            out[topic] = np.array([store[s] for s in own])
            out[f'{topic}_t'] = np.array(own) / 1e9
    if 'theta_hat' not in out:
        return None
    if realtime and monitor.state:
        stamps = sorted(monitor.state)
        theta_hat = hold(monitor.theta_hat, stamps)
        rows = [i for i, v in enumerate(theta_hat) if v is not None]
        stamps = [stamps[i] for i in rows]
        out['t'] = (np.array(stamps, dtype=np.int64) - stamps[0]) / 1e9 if stamps else \
            np.zeros(0)
        out['theta_hat'] = np.array([theta_hat[i] for i in rows])
        out['plant_state'] = np.array([monitor.state[s] for s in stamps])
        return out
    stamps = sorted(set(monitor.state) & set(monitor.theta_hat))
    if stamps:
        out['t'] = np.array(stamps) / 1e9
        out['theta_hat'] = np.array([monitor.theta_hat[s] for s in stamps])
        out['plant_state'] = np.array([monitor.state[s] for s in stamps])
    else:
        out['t'] = out['theta_hat_t']
    return out


def run_main(argv=None):
    """``rlses run SCENARIO.yaml [...]``."""
    ap = argparse.ArgumentParser(prog='rlses run', description=__doc__.split('\n\n')[0])
    ap.add_argument('scenario', help='scenario YAML file (ROS 2 parameter-file format)')
    ap.add_argument('-o', '--output', help='MCAP file to record (default runs/<name>_<time>)')
    ap.add_argument('--seed', type=int, help='noise seed of the plant')
    ap.add_argument('--duration', type=float, help='simulated seconds')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='override a parameter (VALUE is YAML), e.g. plant.u_star=[0.5,-1]')
    ap.add_argument('--realtime', action='store_true', help='wall-clock timers at `rate`')
    ap.add_argument('--no-record', action='store_true', help='do not record an MCAP file')
    ap.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: env or random)')
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    ap.add_argument('--json', action='store_true', help='print the metrics as JSON')
    args = ap.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario).with_overrides(args.set)
        result = run_scenario(scenario, args.output, args.seed, args.duration, args.realtime,
                              not args.no_record, not args.quiet, args.domain_id)
    except RlsesError as exc:
        print(f'rlses run: error: {exc}', file=sys.stderr)
        return 2
    summary = summarize(result)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
    return 0


def summarize(result):
    """
    Metrics of a finished run (from its record when there is one).

    Always: steps, wall time, steps per second, exit codes, theta_hat at the first and the
    last plant step, and what the nodes report on /diagnostics in real time: their
    ``achieved_rate_hz`` and ``cpu_percent``.  With a record, theta_hat and the metrics
    are the record's (so what is printed is what was recorded); without one, the monitor's
    live arrays, aligned to the plant's steps the same way.
    """
    out = {'steps': result.steps, 'wall_time_s': round(result.wall_time, 3),
           'steps_per_s': round(result.steps / result.wall_time, 1) if result.wall_time else None,
           'record': result.record, 'exit_codes': result.exit_codes}
    theta_hat = (result.arrays or {}).get('theta_hat')
    data = None
    if result.record and os.path.exists(result.record):
        from rlses_ros.analysis.metrics import compute_metrics
        from rlses_ros.records.arrays import run_data
        from rlses_ros.records.reader import read_run
        data = run_data(read_run(result.record))
        theta_hat = data.theta_hat[~np.isnan(data.theta_hat).any(axis=1)]
    if isinstance(theta_hat, np.ndarray) and len(theta_hat):
        out['theta_hat_first'] = theta_hat[0].tolist()
        out['theta_hat_final'] = theta_hat[-1].tolist()
    for key in ('achieved_rate_hz', 'cpu_percent'):
        values = {name: float(values[key])
                  for name, values in result.info.get('diagnostics', {}).items()
                  if key in values}
        if values:
            out[key] = values
    if data is not None:
        out['metrics'] = compute_metrics(data)
    return out


def format_summary(summary):
    """Human-readable summary lines."""
    lines = [f"steps: {summary['steps']}  wall time: {summary['wall_time_s']} s  "
             f"({summary['steps_per_s']} steps/s)"]
    if summary.get('achieved_rate_hz'):
        lines.append('  achieved rate (Hz): ' + ', '.join(
            f'{name} {rate:.1f}' for name, rate in sorted(summary['achieved_rate_hz'].items())))
    if summary.get('cpu_percent'):
        lines.append('  CPU (% of a core): ' + ', '.join(
            f'{name} {cpu:.1f}' for name, cpu in sorted(summary['cpu_percent'].items())))
    if 'theta_hat_final' in summary:
        lines.append(f"  theta_hat: {summary['theta_hat_first']} -> {summary['theta_hat_final']}")
    for key, value in (summary.get('metrics') or {}).items():
        lines.append(f'  {key}: {value}')
    if summary.get('record'):
        lines.append(f"record: {summary['record']}")
    return '\n'.join(lines)
