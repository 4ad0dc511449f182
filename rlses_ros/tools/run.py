"""
``rlses run``: every node of a scenario as its own OS process, over real DDS.

The orchestrator starts the plant, the estimator, the controller and (by default) the MCAP
recorder, each with the scenario as ``--params-file`` plus a file of overrides, watches the
run through ``plant_state`` / ``theta_hat`` / ``/diagnostics`` (printing a progress line),
stops every node when the plant reports the last step and the recorder has written every
step (and fetched the nodes' parameters), and prints a metrics summary.  Lockstep mode
(default) steps on simulation time as fast as the machine allows; ``--realtime`` runs
wall-clock timers at the configured rates.
A scenario with ``rlses_run: plant: none`` runs against your own system instead of a plant
(:mod:`rlses_ros.tools.own_system`): always in real time, in your ROS domain (default 0, not
a random one) with your discovery range, until ``y_from_topic.duration`` or Ctrl-C.

Every run lives in a namespace of its own (``--namespace``, default a new
``/rlses_<hex>``) with its /clock and /diagnostics, holds a lock on its domain and
namespace that its nodes inherit (:mod:`rlses_ros.tools.isolation`), and its nodes end
when it ends, however it ends (:mod:`rlses_ros.tools.child`).  SIGINT / SIGTERM stop the
run: the nodes stop, the recorder finishes its file, and the exit code is 130 / 143.
"""

import argparse
import json
import os
import random
import shutil
import signal
import sys
import tempfile
import time

import numpy as np
from rlses_ros.core.errors import one_line, RlsesError
from rlses_ros.core.registry import executable
from rlses_ros.core.scenario import load_scenario
from rlses_ros.nodes.seal import KEY_VARIABLE, new_key
from rlses_ros.records.arrays import hold

from .dds import discovery_env
from .isolation import (domain_id as checked_domain, new_namespace, output_lock, RunLock,
                        validate_namespace)
from .monitor import DEFAULT_WATCH, PUBLISHERS, RunMonitor
from .own_system import PUBLISHERS as OWN_PUBLISHERS, STEP_NODE
from .plan import node_commands
from .procs import NodeGroup, ros_env
from .progress import ProgressLine
from .watch import RunFailure, RunWatch

__all__ = ['run_main', 'run_scenario', 'RunResult', 'summarize', 'format_summary',
           'RunFailure']

#: s to wait after the last step for the monitor's topics to be complete (a late DDS match
#: gets them from the transient-local history)
_GRACE = 10.0
_STEP_TOPICS = ('y', 'theta', 'theta_hat', 'dither', 'gradient', 'plant_state', 'clock')  #: a step


class RunResult:
    """What a run produced: the record path, per-step arrays seen live, exit codes."""

    def __init__(self, record, arrays, exit_codes, steps, wall_time, info):
        self.record, self.arrays, self.exit_codes = record, arrays, exit_codes
        self.steps, self.wall_time, self.info = steps, wall_time, info


def _default_output(scenario):
    """Return a new record path ``runs/<name>_<time>[_<n>].mcap`` (created empty, exclusive)."""
    os.makedirs('runs', exist_ok=True)
    base = os.path.join('runs', f'{scenario.name}_{time.strftime("%Y%m%d_%H%M%S")}')
    for n in range(1000):
        path = base + (f'_{n}' if n else '') + '.mcap'
        try:
            os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
            return path
        except FileExistsError:
            continue
    raise RlsesError(f'{base}_*.mcap: no free record name: give -o')


def _domain(requested, own=False):
    """
    Return the domain id of a run: ``requested``, else ROS_DOMAIN_ID, else 100..199.

    ``own``: a run against your own system, whose default is ROS's own, 0.
    """
    if requested is not None:
        return checked_domain(requested)
    if os.environ.get('ROS_DOMAIN_ID', '').strip():
        return checked_domain(os.environ['ROS_DOMAIN_ID'], 'ROS_DOMAIN_ID')
    return 0 if own else random.randint(100, 199)


class _Folders:
    """
    The folders of a run: a work folder and where the process logs go.

    The work folder (parameter files, DDS profile) is removed at the end.

    Logs: ``log_dir`` if given (kept); else, when the user set ``ROS_LOG_DIR``, the nodes
    log there as ROS does and the process logs go to ``$ROS_LOG_DIR/rlses_run_<time>_<ns>``
    (kept); else everything goes to the work folder (removed).
    """

    def __init__(self, log_dir, namespace):
        self.work = tempfile.mkdtemp(prefix='rlses_run_')
        user = os.environ.get('ROS_LOG_DIR', '').strip()
        if log_dir:
            self.logs, self.ros_log_dir = str(log_dir), str(log_dir)
        elif user:
            self.ros_log_dir = user
            self.logs = os.path.join(user, f'rlses_run_{time.strftime("%Y%m%d_%H%M%S")}_' + (
                namespace.strip('/').replace('/', '.') or 'root'))
        else:
            self.logs = self.ros_log_dir = os.path.join(self.work, 'log')
        os.makedirs(self.logs, exist_ok=True)

    def remove(self):
        shutil.rmtree(self.work, ignore_errors=True)


def run_scenario(scenario, output=None, seed=None, duration=None, realtime=False,
                 record=True, progress=True, domain_id=None, log_dir=None, timeout=None,
                 live_topics=(), foxglove=None, foxglove_host=None, namespace=None,
                 prefixes=None):
    """
    Run ``scenario`` through the node processes; return a :class:`RunResult`.

    ``live_topics``: further JointState topics (``y``, ``theta``, ``gradient``) that the
    in-process monitor keeps; they appear in ``RunResult.arrays`` beside ``t``,
    ``theta_hat`` and ``plant_state``.  ``foxglove``: a port to serve every topic of the run
    on over the Foxglove WebSocket protocol (:mod:`rlses_ros.tools.foxglove_bridge`; a
    lockstep run starts once a client has subscribed).  ``namespace``: of the run (default:
    a new one; a run against your own system too: its nodes read your topic and set your
    node's parameters by the absolute names the scenario gives).
    Raises :class:`RunFailure` when the run fails (a node exits, the loop stalls) and
    RlsesError for anything that prevents the start.  ``prefixes``: {node: command} that
    starts that node's process, e.g. ``{'plant': ['ip', 'netns', 'exec', 'robot']}``
    (another network namespace: :mod:`rlses_ros.tools.netns`).
    """
    own = scenario.own_system               # no plant: the adapters and your system
    realtime = realtime or own
    mode = 'realtime' if realtime else 'lockstep'
    namespace = validate_namespace(namespace) if namespace else new_namespace()
    domain = _domain(domain_id, own)
    watch = DEFAULT_WATCH + tuple(t for t in live_topics if t not in DEFAULT_WATCH)
    if own and 'y' not in watch:
        watch += ('y',)
    folders = _Folders(log_dir, namespace)
    locks = []
    try:
        locks.append(RunLock(domain, namespace).acquire())
        if record:
            output = output or _default_output(scenario)
            locks.append(output_lock(output).acquire())
        from rlses_ros.nodes.tables import DEFAULT_TOPICS
        cmds, kinds, params = node_commands(scenario, mode, seed, duration,
                                            output if record else None, folders.work,
                                            watch=watch, namespace=namespace,
                                            observers=[DEFAULT_TOPICS] if foxglove is not None
                                            else ())
        env = discovery_env(ros_env(domain_id=domain, log_dir=folders.ros_log_dir),
                            folders.work)
        if own and 'ROS_AUTOMATIC_DISCOVERY_RANGE' not in os.environ:
            del env['ROS_AUTOMATIC_DISCOVERY_RANGE']      # discover your nodes as they do
        env[KEY_VARIABLE] = new_key()         # the nodes' proof that a sample is the run's
        if progress:
            sys.stderr.write(f'rlses run: domain {domain}, namespace {namespace}, '
                             f'logs {folders.logs}\n')
        recorded, fetch_wait = set(), 0.0     # topics the recorder records (relative)
        if record:
            given = executable('mcap_recorder').resolve(scenario.params('recorder'), 'recorder')
            recorded = {t.lstrip('/') for t in given['topics']}
            fetch_wait = given['param_timeout'] + _GRACE
        result = _run(cmds, params, mode, env, folders.logs, [lock.fd for lock in locks],
                      watch, namespace, progress, timeout, recorded,
                      (foxglove, foxglove_host), own, prefixes or {}, fetch_wait)
    finally:
        for lock in reversed(locks):
            lock.release()
        folders.remove()
    result.record = output if record else None
    result.info.update({'kinds': kinds, 'params': params, 'domain_id': domain,
                        'namespace': namespace})
    return result


def _run(cmds, params, mode, env, logs, fds, watch, namespace, progress, timeout, recorded,
         foxglove, own=False, prefixes=None, fetch_wait=0.0):
    """Start the nodes, follow the run until it is complete, stop every node."""
    realtime = mode == 'realtime'
    step_node = STEP_NODE if own else 'plant'
    pp = params[step_node]
    dt = pp['sample_time'] if not realtime else 1.0 / pp['rate']
    total = int(round(pp['duration'] / dt)) if pp['duration'] else None
    if own:
        dt = total = None                   # y comes at your topic's rate: show wall time
    key = env.pop(KEY_VARIABLE)
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)      # the in-process monitor joins the same domain
    env[KEY_VARIABLE] = key
    t_start = time.monotonic()
    codes = {}
    interrupted = []
    old_handlers = {s: signal.signal(s, lambda *a: interrupted.append(a[0]))
                    for s in (signal.SIGINT, signal.SIGTERM)}
    monitor = RunMonitor(mode, watch, namespace=namespace, key=key,
                         publishers=OWN_PUBLISHERS if own else PUBLISHERS,
                         step_topic='y' if own else 'plant_state').start()
    bridge = None
    line = ProgressLine(progress)
    try:
        if foxglove[0] is not None:
            bridge = _serve_foxglove(mode, foxglove[0], foxglove[1], interrupted, namespace)
        with NodeGroup(env=env, log_dir=logs, pass_fds=fds) as group:
            procs = {node: group.start(node, list((prefixes or {}).get(node, ())) + cmds[node])
                     for node in sorted(cmds, key=lambda n: n != 'recorder')}  # recorder first
            t_start = time.monotonic()
            loop = RunWatch(monitor, procs, mode, pp.get('stall_timeout', 0.0), step_node)
            last_print = 0.0
            final_seen = None
            recorder_counts, recorder_moved = None, t_start
            limit = timeout if timeout is not None else (
                (pp['duration'] or 1e9) * (1.5 if realtime else 20) + 60)
            while not interrupted:
                time.sleep(0.05)          # polling the monitor's state, not synchronising
                now = time.monotonic()
                loop.check(now)                           # raises RunFailure
                if progress and now - last_print > 0.5:
                    last_print = now
                    line.show(_progress(monitor, total, dt, now - t_start, procs))
                if final_seen is None and (monitor.final_stamp is not None or (
                        realtime and monitor.diagnostic(step_node, 'finished') == 'true')):
                    final_seen = now                   # (real time, volatile: may be missed)
                counts = monitor.recorder_work(_STEP_TOPICS)   # (/diagnostics always grows)
                if counts != recorder_counts:
                    recorder_counts, recorder_moved = counts, now
                if final_seen is not None and _complete(
                        monitor, realtime, recorded, now - final_seen, own,
                        now - max(final_seen, recorder_moved), fetch_wait):
                    break
                if now - t_start > limit:
                    raise RunFailure(f'run did not finish within {limit:.0f} s '
                                     f'(steps so far: {len(monitor.state)})')
            nodes = [p for n, p in procs.items() if n != 'recorder']
            group.stop(nodes)                                 # the recorder finishes last
            codes = group.stop([procs['recorder']] if 'recorder' in procs else [])
    finally:
        closed = monitor.close()
        if bridge is not None:
            bridge.close()
        for s, h in old_handlers.items():
            signal.signal(s, h)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    if progress:
        line.show(_progress(monitor, total, dt, time.monotonic() - t_start, {}), final=True)
    if not closed:            # the record is complete; only the in-process monitor is stuck
        print(f'rlses run: warning: {one_line(monitor.errors[-1])}', file=sys.stderr)
    wall = time.monotonic() - t_start
    arrays = _live_arrays(monitor, realtime)
    return RunResult(None, arrays, codes, len(monitor.state), wall,
                     {'interrupted': interrupted[0] if interrupted else None,
                      'diagnostics': dict(monitor.diagnostics),
                      'foreign': monitor.foreign_report(), 'monitor_closed': closed})


def _complete(monitor, realtime, recorded, since, own=False, stale=None, fetch_wait=0.0):
    """
    Return True once a run whose plant reported its last step ``since`` s ago is complete.

    Lockstep: the monitor's topics have every step, and the recorder has recorded every
    step of the loop's topics and of /clock (reliable in lockstep).  Real time: the
    controller has stopped (its 'final' theta_hat, the plant's last step), and the recorder
    has every plant step and every theta_hat the monitor saw (the other nodes publish at
    their own rates); against your own system (``own``) the steps are those of ``y``.  A
    late DDS match is given :data:`_GRACE` s.  The recorder may lag behind the loop (a
    flood it reads and drops, a loaded machine): the run waits as long as its counts grow,
    recorded or dropped as foreign (``stale``: s since they last changed), and fails
    (:class:`RunFailure`, exit 1, the record holds what it got) once they stood still for
    twice :data:`_GRACE` s; and, at most
    ``fetch_wait`` s, until its fetch of the nodes' parameters has ended (key ``parameters``).
    """
    steps = len(monitor.state)
    if realtime:
        if 'theta_hat' not in monitor.finals and monitor.diagnostic(
                'controller', 'finished') != 'true' and since < _GRACE:
            return False
        wanted = {'y': steps, 'plant_state': steps, 'theta_hat': len(monitor.theta_hat)}
        if own:
            del wanted['plant_state']
    else:
        if since < _GRACE and not all(len(s) >= steps for s in monitor.live.values()):
            return False
        wanted = dict.fromkeys(_STEP_TOPICS, steps)
    done = all(monitor.recorded.get(t, 0) >= n for t, n in wanted.items() if t in recorded)
    if not done and (since if stale is None else stale) > 2 * _GRACE:
        short = ', '.join(f'{t} {monitor.recorded.get(t, 0)}/{n}' for t, n in wanted.items()
                          if t in recorded and monitor.recorded.get(t, 0) < n)
        raise RunFailure(f'the record is incomplete: the recorder stood still for '
                         f'{2 * _GRACE:.0f} s with {short} (it keeps what it got)')
    if done and since < fetch_wait and monitor.diagnostic('recorder', 'parameters') not in (
            'fetched', 'given up'):
        return False
    return done


def _progress(monitor, total, dt, elapsed, procs):
    """Return the progress text: what the run waits for at start, then its steps."""
    steps = len(monitor.state)
    if steps == 0 and procs:
        with monitor.lock:
            waiting = [f'{name} {values["start_gate"]}'
                       for name, values in sorted(monitor.diagnostics.items())
                       if 'start_gate' in values]
        text = f'starting {len(procs)} nodes ({", ".join(procs)}) ...'
        return text + ('  waiting: ' + '; '.join(waiting) if waiting else '')
    th = monitor.theta_hat[max(monitor.theta_hat)] if monitor.theta_hat else []
    of = f'/{total}' if total else ''
    rate = steps / elapsed if elapsed > 0 else 0.0
    return (f'step {steps}{of}  t={steps * dt if dt else elapsed:7.2f} s  theta_hat='
            f'{np.array2string(np.asarray(th), precision=4)}  ({rate:.0f} steps/s)')


def _serve_foxglove(mode, port, host, interrupted, namespace):
    """Start the Foxglove bridge; in lockstep wait for a client (see foxglove_bridge)."""
    try:
        from .foxglove_bridge import DEFAULT_HOST, FoxgloveBridge
        import foxglove  # noqa: F401 (the optional dependency: say so if it is missing)
    except ImportError:
        raise RlsesError('--foxglove needs the foxglove-sdk package: pip install '
                         'foxglove-sdk') from None
    try:
        bridge = FoxgloveBridge(mode, port=port, host=host or DEFAULT_HOST,
                                namespace=namespace)
    except (OSError, RuntimeError) as exc:
        raise RlsesError(f'--foxglove: cannot serve on {host}:{port}: {exc}') from None
    if mode == 'lockstep':
        sys.stderr.write(f'foxglove: serving on {bridge.url}; the lockstep run starts once a '
                         'client subscribes (Foxglove: Open connection > Foxglove WebSocket)\n')
        sys.stderr.flush()
        bridge.wait_for_client(lambda: bool(interrupted))
    else:
        sys.stderr.write(f'foxglove: serving on {bridge.url}\n')
    return bridge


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
    """``rlses run SCENARIO.yaml [...]``; 0, 1 (the run failed), 2 (bad input), 130, 143."""
    ap = argparse.ArgumentParser(prog='rlses run', description=__doc__.split('\n\n')[0])
    ap.add_argument('scenario', help='scenario YAML file (ROS 2 parameter-file format)')
    ap.add_argument('-o', '--output', help='MCAP file to record (default runs/<name>_<time>)')
    ap.add_argument('--seed', type=int, help='noise seed of the plant')
    ap.add_argument('--duration', type=float, help='simulated seconds')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='override a parameter (VALUE is YAML), e.g. plant.u_star=[0.5,-1]')
    ap.add_argument('--realtime', action='store_true', help='wall-clock timers at `rate`')
    ap.add_argument('--no-record', action='store_true', help='do not record an MCAP file')
    ap.add_argument('--domain-id', help='ROS_DOMAIN_ID, 0..232 (default: env or random)')
    ap.add_argument('--namespace', metavar='NS',
                    help='ROS namespace of the run (default: a new /rlses_<hex>); / for none')
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    ap.add_argument('--json', action='store_true', help='print the metrics as JSON')
    ap.add_argument('--foxglove', nargs='?', type=int, const=8765, metavar='PORT',
                    help='serve every topic live over the Foxglove WebSocket protocol on PORT '
                         '(default 8765; lockstep: the run starts once a client subscribes)')
    ap.add_argument('--foxglove-host', default='127.0.0.1', metavar='HOST',
                    help='address the Foxglove server binds (default 127.0.0.1, this machine '
                         'only)')
    args = ap.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario).with_overrides(args.set)
        result = run_scenario(scenario, args.output, args.seed, args.duration, args.realtime,
                              not args.no_record, not args.quiet, args.domain_id,
                              foxglove=args.foxglove, foxglove_host=args.foxglove_host,
                              namespace=args.namespace)
        summary = summarize(result)
    except RunFailure as exc:
        print(f'rlses run: error: {one_line(exc)}', file=sys.stderr)
        return exc.exit_code
    except (RlsesError, OSError) as exc:
        print(f'rlses run: error: {one_line(exc)}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
    sig = result.info.get('interrupted')
    if sig:
        print(f'rlses run: stopped by {signal.Signals(sig).name} at step {result.steps}',
              file=sys.stderr)
        return 128 + int(sig)
    return 0


def summarize(result):
    """
    Metrics of a finished run (from its record when there is one).

    Always: steps, wall time, steps per second, exit codes, domain and namespace, theta_hat
    at the first and the last plant step, what the nodes report on /diagnostics in real
    time (their ``achieved_rate_hz`` and ``cpu_percent``), and every foreign publisher seen
    on a topic of the loop.  With a record, theta_hat and the metrics are the record's (so
    what is printed is what was recorded); without one, the monitor's live arrays, aligned
    to the plant's steps the same way.
    """
    out = {'steps': result.steps, 'wall_time_s': round(result.wall_time, 3),
           'steps_per_s': round(result.steps / result.wall_time, 1) if result.wall_time else None,
           'record': result.record, 'exit_codes': result.exit_codes,
           'domain_id': result.info.get('domain_id'), 'namespace': result.info.get('namespace')}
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
    if result.info.get('foreign'):
        out['foreign_publishers'] = result.info['foreign']
    if data is not None:
        out['metrics'] = compute_metrics(data)
    return out


def format_summary(summary):
    """Human-readable summary lines."""
    lines = [f"steps: {summary['steps']}  wall time: {summary['wall_time_s']} s  "
             f"({summary['steps_per_s']} steps/s)  domain {summary.get('domain_id')}  "
             f"namespace {summary.get('namespace')}"]
    if summary.get('achieved_rate_hz'):
        lines.append('  achieved rate (Hz): ' + ', '.join(
            f'{name} {rate:.1f}' for name, rate in sorted(summary['achieved_rate_hz'].items())))
    if summary.get('cpu_percent'):
        lines.append('  CPU (% of a core): ' + ', '.join(
            f'{name} {cpu:.1f}' for name, cpu in sorted(summary['cpu_percent'].items())))
    if 'theta_hat_final' in summary:
        lines.append(f"  theta_hat: {summary['theta_hat_first']} -> {summary['theta_hat_final']}")
    for topic, text in sorted((summary.get('foreign_publishers') or {}).items()):
        lines.append(f'  foreign publisher on {topic}: {text}')
    from rlses_ros.analysis.units import format_metric
    for key, value in (summary.get('metrics') or {}).items():
        own = 'path' in summary['metrics']  # no known optimum: `rlses report` prints the path
        if key != 'path' and not (own and value is None):
            lines.append(f'  {key}: {format_metric(key, value)}')
    if summary.get('record'):
        lines.append(f"record: {summary['record']}")
    return '\n'.join(lines)
