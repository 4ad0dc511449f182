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
import yaml

from .errors import RlsesError
from .scenario import load_scenario
from .simulator import build_run

__all__ = ['run_main', 'run_scenario', 'RunResult', 'node_commands', 'start_gates',
           'discovery_env', 'DISCOVERY_PROFILE']

#: Fast DDS profile of the processes of a run (unless the user gives one): participants
#: announce themselves every 0.25 s instead of every 3 s.  With discovery on localhost only
#: (unicast), a participant that starts before another learns of it at its next periodic
#: announcement: 1 to 3.5 s by default, 0.1 s with this profile (the in-process monitor
#: starts before the nodes, and the controller waits for it).  Reliable writers send a
#: heartbeat every 50 ms instead of every 3 s: a reliable reader delivers in order, so one
#: sample lost in transit (a full shared-memory segment under load) holds back everything
#: after it until a heartbeat lets the reader ask for it again; with the default that is
#: up to 3 s, longer than a short or interrupted run (found: a monitor stuck at step 7 of a
#: running loop in a full test run on this machine).
DISCOVERY_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rlses_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>10</sec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="rlses_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""
_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def discovery_env(env, directory):
    """Add :data:`DISCOVERY_PROFILE` (written to ``directory``) to ``env`` unless it has one."""
    if not any(env.get(v) for v in _PROFILE_VARS):
        path = os.path.join(directory, 'fastdds_profile.xml')
        with open(path, 'w', encoding='utf-8') as f:
            f.write(DISCOVERY_PROFILE)
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    return env


#: s to wait after the last step for the monitor's topics to be complete (a late DDS match
#: gets them from the transient-local history)
_GRACE = 10.0

_EXECUTABLES = ('static_map_plant', 'dynamic_plant', 'abs_wheel_plant', 'rls_estimator',
                'demod_estimator')


class RunResult:
    """What a run produced: the record path, per-step arrays seen live, exit codes."""

    def __init__(self, record, arrays, exit_codes, steps, wall_time, info):
        self.record = record
        self.arrays = arrays
        self.exit_codes = exit_codes
        self.steps = steps
        self.wall_time = wall_time
        self.info = info


def _write_overrides(path, node, params):
    """Write ``params`` as the ``node`` section of a ROS 2 parameter file at ``path``."""
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump({node: {'ros__parameters': params}}, f, default_flow_style=None)
    return path


#: ES topics -> (publishing node, its readers inside the loop)
_LOOP_TOPICS = {'theta': ('controller', 2), 'theta_hat': ('controller', 0),
                'y': ('plant', 1), 'plant_state': ('plant', 0), '/clock': ('plant', 0),
                'gradient': ('estimator', 1)}


def reader_counts(recorded=(), recorder_clock=False, watch=()):
    """
    Return {topic: N}: the readers each publisher of the loop must have matched at the start.

    The nodes of the loop, the recorder (``recorded``: its topics; ``recorder_clock``: it
    also reads /clock as its time source) and an in-process monitor (``watch``: its topics).
    """
    recorded = {t.lstrip('/') for t in recorded}
    watch = {t.lstrip('/') for t in watch}
    counts = {}
    for topic, (_, readers) in _LOOP_TOPICS.items():
        name = topic.lstrip('/')
        counts[topic] = readers + (name in recorded) + (name in watch) + (
            name == 'clock' and name in recorded and recorder_clock)
    return counts


def start_gates(recorded=(), recorder_clock=False, watch=()):
    """
    Return {node: ['TOPIC:N', ...]}: the ``start_gate`` of each node of a run.

    N from :func:`reader_counts`.  The controller's ``theta`` is gated by its
    ``wait_for_subscribers`` instead.
    """
    return _gates_of(reader_counts(recorded, recorder_clock, watch))


def _gates_of(counts):
    gates = {'plant': [], 'estimator': [], 'controller': []}
    for topic, n in counts.items():
        if n and topic != 'theta':
            gates[_LOOP_TOPICS[topic][0]].append(f'{topic}:{n}')
    return gates


def merge_gates(node, *gate_lists):
    """Merge ``start_gate`` lists of ``node``: one 'TOPIC:N' per topic, the largest N."""
    from .node_base import parse_start_gate
    merged = {}
    for gates in gate_lists:
        for topic, n in parse_start_gate(gates, node):
            merged[topic] = max(n, merged.get(topic, 0))
    return [f'{topic}:{n}' for topic, n in merged.items()]


def node_commands(scenario, mode, seed=None, duration=None, record=None, workdir=None,
                  watch=()):
    """
    Return ({node name: argv}, kinds, params) for the run of ``scenario``.

    Every node gets the scenario file, then a second parameter file (in ``workdir``, default
    a new temporary folder) with a section for the node that holds what the run sets on
    top: mode, seed, duration, ``--set`` overrides, and every parameter the scenario gives
    the node, as resolved for the offline simulator.  A node-specific section of a later
    file wins over ``/**`` and over the scenario's own section (a ``-p`` argument would
    not beat a node section of the file), so the nodes run with exactly the values of
    :func:`rlses_ros.simulator.simulate`.  The run starts (theta_0) once every publisher
    of the loop has matched its readers (:func:`start_gates`): the nodes, the recorder
    (with ``record``) and an in-process monitor that subscribes to the topics ``watch``
    (that of :func:`run_scenario`), so none of them misses a step.
    """
    from .procs import find_executable
    from .recorder_node import DEFAULT_TOPICS
    kinds, params = build_run(scenario, seed, duration)     # validates before any start
    for node in ('plant', 'estimator'):
        if kinds[node] not in _EXECUTABLES:
            raise RlsesError(f'rlses_run.{node}: {kinds[node]!r} is not allowed: must be one '
                             f'of {list(_EXECUTABLES)}')
    workdir = workdir or tempfile.mkdtemp(prefix='rlses_params_')
    os.makedirs(workdir, exist_ok=True)
    scenario_path = scenario.path
    if not scenario_path:
        scenario_path = os.path.join(workdir, f'{scenario.name}.yaml')
        with open(scenario_path, 'w', encoding='utf-8') as f:
            f.write(scenario.text)
    # The lockstep nodes work on the step stamps of the messages and stamp /diagnostics with
    # their step, so they do not need the ROS clock: without use_sim_time they do not each
    # take every /clock message (about half the CPU of a step).  The recorder keeps it.
    common = {'mode': mode, 'use_sim_time': False}
    recorded = ()
    if record:
        recorded = scenario.params('recorder').get('topics', DEFAULT_TOPICS)
    counts = reader_counts(recorded, recorder_clock=mode == 'lockstep', watch=watch)
    gates = _gates_of(counts)
    cmds = {}
    for node in ('plant', 'estimator', 'controller') + (('recorder',) if record else ()):
        exe = kinds.get(node, 'es_controller' if node == 'controller' else 'mcap_recorder')
        over = {p: v for (n, p, v) in scenario.overrides if n in ('/**', node)}
        resolved = params.get(node, {})
        over.update({k: resolved[k] for k in scenario.params(node) if k in resolved})
        over.update(common)
        if node == 'plant':
            over['seed'] = params['plant']['seed']
            over['duration'] = params['plant']['duration']
        if node == 'controller':
            over['wait_for_subscribers'] = counts['theta']
        if node in gates:       # a gate of the scenario's own (its observers) is kept
            over['start_gate'] = merge_gates(node, scenario.params(node).get('start_gate', []),
                                             gates[node])
        if node == 'recorder':
            over['use_sim_time'] = mode == 'lockstep'
            over.update({'output': os.path.abspath(record), 'scenario_file': scenario.path,
                         'seed': params['plant']['seed']})
        extra = _write_overrides(os.path.join(workdir, f'{node}.params.yaml'), node, over)
        cmds[node] = find_executable(exe) + ['--ros-args', '--params-file', scenario_path,
                                             '--params-file', extra, '-r', f'__node:={node}']
    return cmds, kinds, params


class _Monitor:
    """
    In-process rclpy node that follows the run (progress, completion, recorder counts).

    It keeps, by stamp, the first message of ``plant_state``, ``theta_hat`` and of the
    ``extra`` topics (e.g. ``y``, ``theta``, ``gradient``), and the latest key/values of
    every /diagnostics status (by status name).
    """

    def __init__(self, mode, extra=()):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from .qos import es_qos
        from .timebase import FINAL_FRAME, stamp_ns
        self.rclpy = rclpy
        self.node = rclpy.create_node('rlses_run', enable_rosout=False)
        self.final_frame, self.stamp_ns = FINAL_FRAME, stamp_ns
        self.live = {t: {} for t in self.topics(extra)}
        self.state, self.theta_hat = self.live['plant_state'], self.live['theta_hat']
        self.recorded, self.diagnostics = {}, {}
        self.final_stamp = None
        qos = es_qos(mode)
        for topic, store in self.live.items():
            self.node.create_subscription(JointState, topic, self._keeper(topic, store), qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._diag, 50)

    @staticmethod
    def topics(extra=()):
        """Return the JointState topics a monitor with ``extra`` topics subscribes to."""
        return tuple(dict.fromkeys(('plant_state', 'theta_hat', 'theta') + tuple(extra)))

    def _keeper(self, topic, store):
        def keep(msg):
            ns = self.stamp_ns(msg.header.stamp)
            store.setdefault(ns, list(msg.position))
            if topic == 'plant_state' and msg.header.frame_id == self.final_frame:
                self.final_stamp = ns
        return keep

    def _diag(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.diagnostics[status.name.split(':')[0]] = values
            if status.name.startswith('recorder'):
                for key, value in values.items():
                    if key.startswith('count/'):
                        self.recorded[key[6:]] = int(value)

    def start(self):
        """
        Spin the monitor in a background thread (the main thread watches the run).

        The EventsExecutor: it costs a third of the CPU per message of the
        SingleThreadedExecutor, CPU that the nodes of the run need on a small machine.
        """
        import threading
        from .node_base import make_executor, SPIN_PERIOD
        self.executor = make_executor('events')
        self.executor.add_node(self.node)
        self._stop = False
        self._period = SPIN_PERIOD
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            while not self._stop and self.rclpy.ok():
                self.executor.spin_once(timeout_sec=self._period)
        except Exception:   # noqa: BLE001 (shutdown races end the thread quietly)
            pass

    def close(self):
        """Stop spinning and destroy the node."""
        self._stop = True
        self.thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()


def run_scenario(scenario, output=None, seed=None, duration=None, realtime=False,
                 record=True, progress=True, domain_id=None, log_dir=None, timeout=None,
                 live_topics=()):
    """
    Run ``scenario`` through the node processes; return a :class:`RunResult`.

    ``live_topics``: further JointState topics (``y``, ``theta``, ``gradient``) that the
    in-process monitor keeps; they appear in ``RunResult.arrays`` beside ``t``,
    ``theta_hat`` and ``plant_state``.
    """
    import rclpy
    from .procs import NodeGroup, ros_env
    mode = 'realtime' if realtime else 'lockstep'
    if record and output is None:
        os.makedirs('runs', exist_ok=True)
        output = os.path.join('runs', f'{scenario.name}_{time.strftime("%Y%m%d_%H%M%S")}.mcap')
    log_dir = log_dir or tempfile.mkdtemp(prefix='rlses_run_')
    cmds, kinds, params = node_commands(scenario, mode, seed, duration,
                                        output if record else None, log_dir,
                                        watch=_Monitor.topics(live_topics))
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
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)   # ours stop the run
    monitor = _Monitor(mode, live_topics)
    monitor.start()
    try:
        with NodeGroup(env=env, log_dir=log_dir) as group:
            procs = {node: group.start(node, cmds[node])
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
                done = monitor.final_stamp is not None or (realtime and monitor.diagnostics.get(
                    'plant', {}).get('finished') == 'true')     # (volatile: may be missed)
                if done and not realtime:                 # the monitor's topics complete
                    if final_seen is None:
                        final_seen = now
                    steps = len(monitor.state)
                    done = now - final_seen > _GRACE or all(
                        len(store) >= steps for store in monitor.live.values())
                if done and record:
                    # lockstep: every topic has one sample per step; real time: only the
                    # plant's topics do (the other nodes publish at their own timer rates)
                    if final_seen is None:
                        final_seen = now
                    steps = len(monitor.state)
                    topics = ('y', 'plant_state') if realtime else (
                        'y', 'theta', 'theta_hat', 'gradient', 'plant_state')
                    done = all(monitor.recorded.get(t, 0) >= steps for t in topics)
                    if not done and now - final_seen > 2 * _GRACE:
                        sys.stderr.write('rlses run: the recorder did not report every step '
                                         f'within {2 * _GRACE:.0f} s; stopping anyway\n')
                        done = True
                if done:
                    break
                if now - t_start > limit:
                    raise RlsesError(f'run did not finish within {limit:.0f} s '
                                     f'(steps so far: {len(monitor.state)})')
            nodes = [p for n, p in procs.items() if n != 'recorder']
            group.stop(nodes)                                 # the recorder finishes last
            codes = group.stop([procs['recorder']] if 'recorder' in procs else [])
    finally:
        monitor.close()
        rclpy.try_shutdown()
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
    arrays = _live_arrays(monitor, dt)
    return RunResult(output if record else None, arrays, codes, len(monitor.state), wall,
                     {'kinds': kinds, 'params': params, 'interrupted': bool(interrupted),
                      'diagnostics': dict(monitor.diagnostics)})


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


def _live_arrays(monitor, dt):
    """
    Return what the monitor saw as arrays (None if nothing).

    Every live topic as ``<topic>`` (values by stamp) and ``<topic>_t`` (its stamps in s).
    ``t``: the steps that have both ``plant_state`` and ``theta_hat`` (lockstep: every
    step), to which ``theta_hat`` and ``plant_state`` are then aligned; in real-time mode
    the nodes stamp with their own clocks, and ``t`` is ``theta_hat_t``.
    """
    out = {}
    for topic, store in monitor.live.items():
        own = sorted(store)
        if own:
            out[topic] = np.array([store[s] for s in own])
            out[f'{topic}_t'] = np.array(own) / 1e9
    if 'theta_hat' not in out:
        return None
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
    last step seen, and the ``achieved_rate_hz`` that the nodes report on /diagnostics
    (their timer rates in real-time mode).
    """
    out = {'steps': result.steps, 'wall_time_s': round(result.wall_time, 3),
           'steps_per_s': round(result.steps / result.wall_time, 1) if result.wall_time else None,
           'record': result.record, 'exit_codes': result.exit_codes}
    theta_hat = (result.arrays or {}).get('theta_hat')
    if isinstance(theta_hat, np.ndarray) and len(theta_hat):
        out['theta_hat_first'] = theta_hat[0].tolist()
        out['theta_hat_final'] = theta_hat[-1].tolist()
    rates = {name: float(values['achieved_rate_hz'])
             for name, values in result.info.get('diagnostics', {}).items()
             if 'achieved_rate_hz' in values}
    if rates:
        out['achieved_rate_hz'] = rates
    if result.record and os.path.exists(result.record):
        from .record import read_run, run_arrays
        from .metrics import compute_metrics
        out['metrics'] = compute_metrics(run_arrays(read_run(result.record)))
    return out


def format_summary(summary):
    """Human-readable summary lines."""
    lines = [f"steps: {summary['steps']}  wall time: {summary['wall_time_s']} s  "
             f"({summary['steps_per_s']} steps/s)"]
    if summary.get('achieved_rate_hz'):
        lines.append('  achieved rate (Hz): ' + ', '.join(
            f'{name} {rate:.1f}' for name, rate in sorted(summary['achieved_rate_hz'].items())))
    if 'theta_hat_final' in summary:
        lines.append(f"  theta_hat: {summary['theta_hat_first']} -> {summary['theta_hat_final']}")
    for key, value in (summary.get('metrics') or {}).items():
        lines.append(f'  {key}: {value}')
    if summary.get('record'):
        lines.append(f"record: {summary['record']}")
    return '\n'.join(lines)
