"""
Lockstep steps per second through the node processes against the DDS ping-pong floor.

One run measures, on this machine:

1. the ping-pong round-trip rate between two processes (this one and a ``--pong`` child
   that echoes a JointState), reliable QoS, with the SingleThreadedExecutor and with the
   EventsExecutor (the two executors a node can spin in, parameter ``executor``);
2. the lockstep rate of a scalar scenario (plant, estimator and controller as processes,
   started with the commands of ``rlses run``, without recording), as steps per second of
   wall time between step ``--skip`` and the last step (start-up excluded), observed on
   ``plant_state`` by this process, for each executor;

and prints both, their ratio and the "hops per step": a lockstep step costs three one-way
hops (theta -> plant, y -> estimator, gradient -> controller); one hop of the floor is
1 / (2 x round-trip rate).  Goal: at most 3 hops per step.

    .venv/bin/python benchmarks/lockstep_benchmark.py [--steps 5000] [--repeat 3] [--json]

The nodes run as ``rlses run`` starts them (no ``use_sim_time`` in lockstep, Fast DDS
discovery profile of :mod:`rlses_ros.tools.dds`); ``--executors`` picks what to compare.
"""

import argparse
import json
import os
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
PING_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

SCENARIO = {
    '/**': {'sample_time': 0.01, 'theta0': [0.0], 'dither_amplitude': [0.05],
            'dither_frequency': [30.0]},
    'rlses_run': {'plant': 'static_map_plant', 'estimator': 'rls_estimator'},
    'plant': {'map': 'quadratic', 'u_star': [0.5], 'curvature': [2.0], 'noise_sigma': 0.01,
              'seed': 1},
    'estimator': {'model': 'quadratic', 'output': 'gradient', 'forgetting': 5.0,
                  'initial_covariance': 1000.0, 'distance_forgetting': 0.0},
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


def lockstep(env, executor_name, steps, skip, workdir):
    """Return (steps per second after step ``skip``, steps seen) of a lockstep run."""
    sections = dict(SCENARIO)
    sections['/**'] = dict(SCENARIO['/**'], executor=executor_name)
    sections['plant'] = dict(SCENARIO['plant'], duration=steps * 0.01)
    path = os.path.join(workdir, f'bench_{executor_name}.yaml')
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump({k: {'ros__parameters': v} for k, v in sections.items()}, f)
    cmds, _, _ = node_commands(load_scenario(path), 'lockstep', workdir=workdir)
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']),
               signal_handler_options=SignalHandlerOptions.NO)
    arrival = {}
    done = threading.Event()

    def seen(msg):
        k = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) // 10_000_000
        arrival.setdefault(k, time.perf_counter())
        if frame_of(msg.header.frame_id) == FINAL_FRAME:
            done.set()

    node = rclpy.create_node('bench_observer', context=context)
    node.create_subscription(JointState, 'plant_state', seen, es_qos('lockstep'))
    executor = make_executor('events', context=context)     # the lightest observer
    executor.add_node(node)
    try:
        with NodeGroup(env=env, log_dir=os.path.join(workdir, f'logs_{executor_name}')) as g:
            for name in ('plant', 'estimator', 'controller'):
                g.start(name, cmds[name])
            deadline = time.monotonic() + 600.0
            while not done.is_set() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
                if any(p.poll() is not None for p in g.processes):
                    raise RuntimeError(f'a node exited: see {g.log_dir}')
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    last = max(arrival)
    return (last - skip) / (arrival[last] - arrival[skip]), len(arrival)


def measure(env, executors, args, workdir):
    """Return {executor: (round trips/s, lockstep steps/s)} of one trial."""
    out = {}
    for name in executors:
        rt = ping_pong(env, name, args.round_trips)
        rate, _ = lockstep(env, name, args.steps, args.skip, workdir)
        out[name] = (rt, rate)
    return out


def summarize(trials, executors):
    """Return the medians of the trials and the derived ratios, by executor."""
    results = {}
    for name in executors:
        rts = sorted(t[name][0] for t in trials)
        rates = sorted(t[name][1] for t in trials)
        rt, rate = statistics.median(rts), statistics.median(rates)
        results[name] = {
            'round_trips_per_s': round(rt, 1), 'one_way_hop_us': round(1e6 / (2 * rt), 1),
            'lockstep_steps_per_s': round(rate, 1), 'step_us': round(1e6 / rate, 1),
            'ratio_round_trips_to_steps': round(rt / rate, 3),
            'hops_per_step': round(2.0 * rt / rate, 2),
            'trials': [{'round_trips_per_s': round(t[name][0], 1),
                        'lockstep_steps_per_s': round(t[name][1], 1)} for t in trials]}
    floor = results.get('single_threaded', {}).get('round_trips_per_s')
    if floor:
        for name in executors:
            results[name]['hops_per_step_vs_single_threaded_floor'] = round(
                2.0 * floor / results[name]['lockstep_steps_per_s'], 2)
    return results


def main(argv=None):
    """Run the benchmark and print its numbers (or JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--steps', type=int, default=5000, help='lockstep steps per run')
    ap.add_argument('--skip', type=int, default=500, help='start-up steps not timed')
    ap.add_argument('--round-trips', type=int, default=3000, help='ping-pong round trips')
    ap.add_argument('--repeat', type=int, default=3,
                    help='trials (medians are reported: this machine is noisy)')
    ap.add_argument('--executors', nargs='+', default=list(EXECUTORS), choices=EXECUTORS)
    ap.add_argument('--json', action='store_true', help='print the numbers as JSON')
    ap.add_argument('--pong', help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.pong:
        pong_main(args.pong)
        return 0
    workdir = tempfile.mkdtemp(prefix='rlses_bench_')
    env = ros_env(domain_id=int(os.environ.get('ROS_DOMAIN_ID') or random.randint(101, 200)),
                  log_dir=os.path.join(workdir, 'ros_log'))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    discovery_env(env, workdir)
    for key in ('ROS_DOMAIN_ID', 'ROS_LOG_DIR', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                'FASTRTPS_DEFAULT_PROFILES_FILE'):
        if key in env:
            os.environ[key] = env[key]
    trials = [measure(env, args.executors, args, workdir) for _ in range(args.repeat)]
    results = summarize(trials, args.executors)
    results.update({'steps': args.steps, 'skip': args.skip, 'repeat': args.repeat,
                    'cpus': os.cpu_count()})
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f'lockstep benchmark: {args.steps} steps (first {args.skip} not timed), '
          f'{args.round_trips} round trips, median of {args.repeat} trials, '
          f'{os.cpu_count()} CPUs')
    for name in args.executors:
        r = results[name]
        vs = r.get('hops_per_step_vs_single_threaded_floor')
        print(f'  {name:16s} ping-pong {r["round_trips_per_s"]:7.1f} round trips/s '
              f'(one-way hop {r["one_way_hop_us"]:.0f} us) | lockstep '
              f'{r["lockstep_steps_per_s"]:7.1f} steps/s ({r["step_us"]:.0f} us/step) | '
              f'ratio {r["ratio_round_trips_to_steps"]:.2f} | {r["hops_per_step"]:.2f} '
              f'hops/step' + (f' ({vs:.2f} hops of the single-threaded floor)' if vs else ''))
    print('  goal: a step costs at most 3 one-way hops of the ping-pong floor')
    return 0


if __name__ == '__main__':
    sys.exit(main())
