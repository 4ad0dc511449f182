"""
Lockstep steps per second through the node processes against the DDS ping-pong floor.

One run measures, on this machine, side by side (so that the load of the machine cancels
out as far as possible):

1. the ping-pong round-trip rate between two processes (this one and a ``--pong`` child
   that echoes a JointState), reliable QoS, for each executor compared;
2. right after it, the lockstep rate of a scalar scenario (plant, estimator and
   controller as processes, started with the commands of ``rlses run``, without recording)
   as steps per second of wall time between step ``--skip`` and the last step (start-up
   excluded), observed on ``plant_state`` by this process, for each estimator compared
   (``rls``: the default local quadratic RLS, ``demod``: the classical estimator, whose
   core costs a tenth), with the CPU time each node process spent per step over the same
   span (from /proc: every thread, DDS included).

A lockstep step needs three one-way hops in sequence (theta -> plant, y -> estimator,
gradient -> controller); a round trip is two.  So a loop whose nodes cost nothing beyond a
bare echo reaches 2/3 of the round-trip rate: the printed ``floor fraction`` is
steps/s divided by round trips/s (target 0.67).  The CPU time per step of the three node
processes bounds the rate from above on a machine of C cores (C / CPU per step), whatever
the latency.  ``--hops`` adds an observer of theta, y
and gradient that splits the step into its three hops (medians, as this process sees the
messages); ``--profile DIR`` runs every node under cProfile and prints where its time
goes.

    .venv/bin/python benchmarks/lockstep_benchmark.py [--steps 5000] [--repeat 3]
        [--estimators rls demod] [--executors events single_threaded] [--hops]
        [--profile DIR] [--set NAME=VALUE ...] [--baseline DIR] [--json]

``--baseline DIR`` runs every loop a second time, right after or before (alternating by
trial) the one of this tree, with the nodes importing the package from the source tree DIR
(``PYTHONPATH=DIR``, e.g. ``git archive main | tar -x -C DIR``), and prints the ratios.

``--set NAME=VALUE`` sets an environment variable of the node processes (and the pong),
e.g. ``RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS``, to compare DDS settings.  The nodes run
as ``rlses run`` starts them (no ``use_sim_time`` in lockstep, the Fast DDS profile of
:mod:`rlses_ros.tools.dds`).
"""

import argparse
import json
import os
import pstats
import random
import statistics
import sys
import tempfile
import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.nodes.main import make_executor
from rlses_ros.nodes.qos import es_qos
from rlses_ros.nodes.seal import frame_of
from rlses_ros.tools.dds import discovery_env
from rlses_ros.tools.plan import node_commands
from rlses_ros.tools.procs import NodeGroup, ros_env, spawn, stop_all
from sensor_msgs.msg import JointState
import yaml

EXECUTORS = ('single_threaded', 'events')
ESTIMATORS = {
    'rls': ('rls_estimator', {'model': 'quadratic', 'output': 'gradient', 'forgetting': 5.0,
                              'initial_covariance': 1000.0, 'distance_forgetting': 0.0}),
    'demod': ('demod_estimator', {'highpass_frequency': 5.0, 'lowpass_frequency': 5.0}),
}
NODES = ('plant', 'estimator', 'controller')
PING_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

SCENARIO = {
    '/**': {'sample_time': 0.01, 'theta0': [0.0], 'dither_amplitude': [0.05],
            'dither_frequency': [30.0]},
    'plant': {'map': 'quadratic', 'u_star': [0.5], 'curvature': [2.0], 'noise_sigma': 0.01,
              'seed': 1},
    'controller': {'gain': 2.0},
}


def pong_main(executor_name):
    """Echo every ``ping`` JointState on ``pong`` until SIGINT/SIGTERM (child process)."""
    import signal
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *a: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('pong')
    pub = node.create_publisher(JointState, 'pong', PING_QOS)
    node.create_subscription(JointState, 'ping', pub.publish, PING_QOS)
    executor = make_executor(executor_name)
    executor.add_node(node)
    while not stop and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


def ping_pong(env, executor_name, count, warmup=200):
    """Return round trips per second between this process and a pong child."""
    child = spawn('pong', [sys.executable, os.path.abspath(__file__), '--pong', executor_name],
                  env, os.path.join(env['ROS_LOG_DIR'], f'pong_{executor_name}.log'))
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']),
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node('ping', context=context)
        pub = node.create_publisher(JointState, 'ping', PING_QOS)
        got = []
        msg = JointState(name=['y'], position=[0.0])
        marks = {}

        def echo(reply):
            got.append(1)
            n = len(got)
            if n == warmup:
                marks['start'] = time.perf_counter()
            if n == warmup + count:
                marks['end'] = time.perf_counter()
                return
            pub.publish(msg)

        node.create_subscription(JointState, 'pong', echo, PING_QOS)
        executor = make_executor(executor_name, context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 60.0
        while pub.get_subscription_count() < 1 or node.count_publishers('pong') < 1:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError('pong did not match within 60 s')
        while not got and time.monotonic() < deadline:     # the first may precede the match
            pub.publish(msg)
            executor.spin_once(timeout_sec=0.2)
        while 'end' not in marks and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=1.0)
        if 'end' not in marks:
            raise RuntimeError('ping-pong did not finish within 60 s')
        node.destroy_node()
        return count / (marks['end'] - marks['start'])
    finally:
        rclpy.try_shutdown(context=context)
        stop_all([child])


def cpu_seconds(pid):
    """Return the CPU time (user + system, every thread) of process ``pid`` in s."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _stamp_step(msg):
    return (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) // 10_000_000


def bench_env(prefix, extra=()):
    """
    Return (workdir, env): a new folder and a localhost-only ROS environment for the loops.

    The domain is ``ROS_DOMAIN_ID`` or a random one; ``extra`` (key, value) pairs go into the
    environment before the Fast DDS profile is written; this process joins the same domain.
    """
    workdir = tempfile.mkdtemp(prefix=prefix)
    env = ros_env(domain_id=int(os.environ.get('ROS_DOMAIN_ID') or random.randint(101, 200)),
                  log_dir=os.path.join(workdir, 'ros_log'))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.update(extra)
    discovery_env(env, workdir)
    for key in ('ROS_DOMAIN_ID', 'ROS_LOG_DIR', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                'FASTRTPS_DEFAULT_PROFILES_FILE'):
        if key in env:
            os.environ[key] = env[key]
    return workdir, env


def write_scenario(workdir, estimator, name, duration, **common):
    """Write the scalar loop with ``estimator`` (``common``: into ``/**``); return its path."""
    kind, params = ESTIMATORS[estimator]
    sections = dict(SCENARIO)
    sections['/**'] = dict(SCENARIO['/**'], **common)
    sections['plant'] = dict(SCENARIO['plant'], duration=duration)
    sections['rlses_run'] = {'plant': 'static_map_plant', 'estimator': kind}
    sections['estimator'] = params
    path = os.path.join(workdir, f'{name}_{estimator}.yaml')
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump({k: {'ros__parameters': v} for k, v in sections.items()}, f)
    return path


def lockstep(env, executor_name, estimator, args, workdir):
    """
    Run one lockstep loop; return its measurements.

    {'steps_per_s', 'cpu_us_per_step': {node: us}, 'hops_us': {hop: median us}}
    (``hops_us`` with ``--hops``).
    """
    path = write_scenario(workdir, estimator, f'bench_{executor_name}', args.steps * 0.01,
                          executor=executor_name)
    cmds, _, _ = node_commands(load_scenario(path), 'lockstep', workdir=workdir)
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']),
               signal_handler_options=SignalHandlerOptions.NO)
    arrival = {topic: {} for topic in ('plant_state', 'theta', 'y', 'gradient')}
    done = threading.Event()
    procs = {}
    cpu = {}

    def keeper(topic):
        def seen(msg):
            k = _stamp_step(msg)
            arrival[topic].setdefault(k, time.perf_counter())
            if topic != 'plant_state':
                return
            if k == args.skip:
                cpu['start'] = {n: cpu_seconds(p.pid) for n, p in procs.items()}
            if frame_of(msg.header.frame_id) == FINAL_FRAME:
                cpu['end'] = {n: cpu_seconds(p.pid) for n, p in procs.items()}
                done.set()
        return seen

    node = rclpy.create_node('bench_observer', context=context)
    for topic in ('plant_state',) + (('theta', 'y', 'gradient') if args.hops else ()):
        node.create_subscription(JointState, topic, keeper(topic), es_qos('lockstep'))
    executor = make_executor('events', context=context)     # the lightest observer
    executor.add_node(node)
    tag = f'{executor_name}_{estimator}'
    try:
        with NodeGroup(env=env, log_dir=os.path.join(workdir, f'logs_{tag}')) as g:
            for name in NODES:
                cmd = cmds[name]
                if args.profile:
                    cmd = [sys.executable, '-m', 'cProfile', '-o',
                           os.path.join(args.profile, f'{tag}_{name}.prof')] + cmd
                procs[name] = g.start(name, cmd)
            deadline = time.monotonic() + 600.0
            while not done.is_set() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
                if any(p.poll() is not None for p in g.processes):
                    raise RuntimeError(f'a node exited: see {g.log_dir}')
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    seen = arrival['plant_state']
    last = max(seen)
    span = seen[last] - seen[args.skip]
    out = {'steps_per_s': (last - args.skip) / span,
           'cpu_us_per_step': {n: 1e6 * (cpu['end'][n] - cpu['start'][n]) / (last - args.skip)
                               for n in NODES}}
    if args.hops:
        out['hops_us'] = _hops(arrival, args.skip, last)
    return out


def _hops(arrival, first, last):
    """Median of each hop of a step (us): theta_k -> y_k -> gradient_k -> theta_k+1."""
    hops = {'plant (theta->y)': [], 'estimator (y->gradient)': [],
            'controller (gradient->theta)': []}
    th, y, g = arrival['theta'], arrival['y'], arrival['gradient']
    for k in range(first, last):
        if all(k in d for d in (th, y, g)) and k + 1 in th:
            hops['plant (theta->y)'].append(y[k] - th[k])
            hops['estimator (y->gradient)'].append(g[k] - y[k])
            hops['controller (gradient->theta)'].append(th[k + 1] - g[k])
    return {name: round(1e6 * statistics.median(v), 1) for name, v in hops.items() if v}


def measure(env, args, workdir, trial=0):
    """Return {label: {'round_trips_per_s', estimator: lockstep()}} of one trial."""
    out = {}
    for name in args.executors:
        rt = ping_pong(env, name, args.round_trips)
        variants = [(name, env)]
        if args.baseline:                 # the same loop with the baseline's code, in turn
            variants.append((f'{name} baseline', dict(env, PYTHONPATH=args.baseline)))
            if trial % 2:
                variants.reverse()
        for label, venv in variants:
            out[label] = {'round_trips_per_s': rt}
        for estimator in args.estimators:
            for label, venv in variants:
                out[label][estimator] = lockstep(venv, name, estimator, args, workdir)
    return out


def _median(values):
    return round(statistics.median(values), 1)


def summarize(trials, args):
    """Return the medians of the trials and the derived ratios, by executor and estimator."""
    results = {}
    for name in args.labels:
        rt = statistics.median(t[name]['round_trips_per_s'] for t in trials)
        entry = {'round_trips_per_s': round(rt, 1), 'one_way_hop_us': round(1e6 / (2 * rt), 1)}
        for est in args.estimators:
            runs = [t[name][est] for t in trials]
            rate = statistics.median(r['steps_per_s'] for r in runs)
            fractions = [r['steps_per_s'] / t[name]['round_trips_per_s']
                         for r, t in zip(runs, trials)]
            cpu = {n: _median([r['cpu_us_per_step'][n] for r in runs]) for n in NODES}
            entry[est] = {
                'lockstep_steps_per_s': round(rate, 1), 'step_us': round(1e6 / rate, 1),
                'cpu_bound_steps_per_s': round(os.cpu_count() * 1e6 / sum(cpu.values()), 1),
                'floor_fraction': round(statistics.median(fractions), 3),
                'hops_per_step': round(2.0 / statistics.median(fractions), 2),
                'cpu_us_per_step': cpu,
                'trials': [{'steps_per_s': round(r['steps_per_s'], 1),
                            'floor_fraction': round(f, 3)} for r, f in zip(runs, fractions)]}
            if args.hops:
                entry[est]['hops_us'] = {h: _median([r['hops_us'][h] for r in runs])
                                         for h in runs[0]['hops_us']}
        results[name] = entry
    return results


def print_profiles(directory, top):
    """Print the ``top`` functions by own time of every node profile in ``directory``."""
    for path in sorted(os.listdir(directory)):
        if path.endswith('.prof'):
            print(f'--- {path}')
            pstats.Stats(os.path.join(directory, path)).sort_stats('tottime').print_stats(top)


def main(argv=None):
    """Run the benchmark and print its numbers (or JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--steps', type=int, default=5000, help='lockstep steps per run')
    ap.add_argument('--skip', type=int, default=500, help='start-up steps not timed')
    ap.add_argument('--round-trips', type=int, default=3000, help='ping-pong round trips')
    ap.add_argument('--repeat', type=int, default=3,
                    help='trials (medians are reported: this machine is noisy)')
    ap.add_argument('--executors', nargs='+', default=['events'], choices=EXECUTORS)
    ap.add_argument('--estimators', nargs='+', default=list(ESTIMATORS),
                    choices=list(ESTIMATORS))
    ap.add_argument('--hops', action='store_true', help='time the three hops of a step')
    ap.add_argument('--profile', metavar='DIR', help='cProfile every node into DIR')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    help='environment variable of the node processes and the pong')
    ap.add_argument('--baseline', metavar='DIR',
                    help='also run each loop with the nodes importing the package from the '
                         'source tree DIR (PYTHONPATH), in turn with this tree')
    ap.add_argument('--json', action='store_true', help='print the numbers as JSON')
    ap.add_argument('--pong', help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.pong:
        pong_main(args.pong)
        return 0
    if args.baseline:
        args.baseline = os.path.abspath(args.baseline)
    workdir, env = bench_env('rlses_bench_', (item.split('=', 1) for item in args.set))
    if args.profile:
        os.makedirs(args.profile, exist_ok=True)
        args.repeat = 1
    args.labels = [label for name in args.executors for label in (
        [f'{name} baseline', name] if args.baseline else [name])]
    trials = [measure(env, args, workdir, trial) for trial in range(args.repeat)]
    results = summarize(trials, args)
    results.update({'steps': args.steps, 'skip': args.skip, 'repeat': args.repeat,
                    'cpus': os.cpu_count(), 'env': args.set})
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f'lockstep benchmark: {args.steps} steps (first {args.skip} not timed), '
          f'{args.round_trips} round trips, median of {args.repeat} trials, '
          f'{os.cpu_count()} CPUs' + (f", env {' '.join(args.set)}" if args.set else ''))
    for name in args.labels:
        r = results[name]
        print(f'  {name}: ping-pong {r["round_trips_per_s"]:.1f} round trips/s '
              f'(one-way hop {r["one_way_hop_us"]:.0f} us)')
        for est in args.estimators:
            e = r[est]
            cpu = ', '.join(f'{n} {v:.0f}' for n, v in e['cpu_us_per_step'].items())
            print(f'    {est:6s} lockstep {e["lockstep_steps_per_s"]:7.1f} steps/s '
                  f'({e["step_us"]:.0f} us/step) | floor fraction {e["floor_fraction"]:.3f} '
                  f'({e["hops_per_step"]:.2f} hops/step) | CPU us/step: {cpu} | the CPUs '
                  f'allow at most {e["cpu_bound_steps_per_s"]:.0f} steps/s')
            if 'hops_us' in e:
                print('           hops (us): ' + ', '.join(
                    f'{h} {v:.0f}' for h, v in e['hops_us'].items()))
    for name in args.executors if args.baseline else ():
        for est in args.estimators:
            new, old = results[name][est], results[f'{name} baseline'][est]
            cpu = ', '.join(f'{n} {new["cpu_us_per_step"][n] / old["cpu_us_per_step"][n]:.2f}'
                            for n in NODES)
            print(f'  {name} {est}: this tree / baseline: steps/s '
                  f'{new["lockstep_steps_per_s"] / old["lockstep_steps_per_s"]:.2f}, '
                  f'CPU per step {cpu}')
    print('  target: floor fraction >= 0.67 (a step costs at most 3 one-way hops)')
    if args.profile:
        print_profiles(args.profile, 12)
    return 0


if __name__ == '__main__':
    sys.exit(main())
