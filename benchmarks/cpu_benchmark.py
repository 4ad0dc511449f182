"""
CPU per node at a real-time rate, from /proc, for the code of this tree against a baseline.

Runs the scalar scenario of ``lockstep_benchmark.py`` in real time (plant, estimator and
controller as processes, started with the commands of ``rlses run``, no recorder) for
``--duration`` s at ``--rate`` Hz, and reads the CPU time of each node process (user +
system, every thread, DDS included: ``/proc/PID/stat``) when this process sees the plant's
step at ``--skip`` s and at its last step; CPU % is that CPU time over the wall time between
the two, in % of one core (goal: 5 % each at 100 Hz), and per plant step seen (which does not
depend on the rate the plant achieved).

``--baseline DIR`` runs every case a second time with the nodes importing the package from
the source tree DIR instead (``PYTHONPATH=DIR``, e.g. the main branch:
``git archive main | tar -x -C DIR``), alternating baseline and this tree trial by trial so
that the load of the machine falls on both alike, and prints both with their ratio.  Each
side runs with the Fast DDS profile of its own tree (``rlses_ros.tools.dds``), so a change
of the DDS settings is measured like one of the code.

    .venv/bin/python benchmarks/cpu_benchmark.py [--baseline DIR] [--duration 10]
        [--rate 100] [--repeat 2] [--estimators rls demod] [--floor] [--floor-best-effort] [--json]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time

from lockstep_benchmark import bench_env, cpu_seconds, ESTIMATORS, NODES, write_scenario
import rclpy
from rclpy.context import Context
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.nodes.main import make_executor
from rlses_ros.nodes.qos import es_qos
from rlses_ros.nodes.seal import frame_of
from rlses_ros.tools.plan import node_commands
from rlses_ros.tools.procs import NodeGroup
from sensor_msgs.msg import JointState


_PROFILE_OF_TREE = """
from rlses_ros.tools.dds import DISCOVERY_PROFILE
print(DISCOVERY_PROFILE, end='')
"""


FLOOR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'cpu_floor.py')


def with_profile(env, workdir, tag):
    """Return ``env`` with the Fast DDS profile of the tree it imports from."""
    xml = subprocess.run([sys.executable, '-c', _PROFILE_OF_TREE], env=env, check=True,
                         cwd=workdir, capture_output=True, text=True).stdout
    path = os.path.join(workdir, f'fastdds_profile_{tag}.xml')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(xml)
    return dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=path)


def realtime_cpu(env, estimator, args, workdir, tag, floor=None):
    """
    Run one real-time loop; return {'cpu_percent': {node: %}, 'rate_hz': achieved}.

    ``floor``: the processes of ``cpu_floor.py`` instead of the nodes ('reliable' or
    'best_effort').
    """
    path = write_scenario(workdir, estimator, f'cpu_{tag}', args.duration, rate=args.rate)
    cmds, _, _ = node_commands(load_scenario(path), 'realtime', workdir=workdir)
    if floor:
        cmds = {name: [sys.executable, FLOOR, name, str(args.rate), str(args.duration), floor]
                for name in NODES}
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']),
               signal_handler_options=SignalHandlerOptions.NO)
    done = threading.Event()
    procs, marks = {}, {}
    seen = []

    def plant_state(msg):
        now = time.monotonic()
        seen.append(now)
        if 'start' not in marks and now - seen[0] >= args.skip:
            marks['start'] = (now, len(seen), {n: cpu_seconds(p.pid) for n, p in procs.items()})
        if frame_of(msg.header.frame_id) == FINAL_FRAME and 'start' in marks:
            marks['end'] = (now, len(seen), {n: cpu_seconds(p.pid) for n, p in procs.items()})
            done.set()

    node = rclpy.create_node('cpu_observer', context=context)
    qos = es_qos('realtime')
    if args.floor_best_effort:                          # (it must match best-effort writers)
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    node.create_subscription(JointState, 'plant_state', plant_state, qos)
    executor = make_executor('events', context=context)
    executor.add_node(node)
    try:
        with NodeGroup(env=env, log_dir=os.path.join(workdir, f'logs_{tag}_{estimator}')) as g:
            for name in NODES:
                procs[name] = g.start(name, cmds[name])
            deadline = time.monotonic() + args.duration + 120.0
            while not done.is_set() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
                if any(p.poll() is not None for p in g.processes):
                    raise RuntimeError(f'a node exited: see {g.log_dir}')
            if not done.is_set():
                raise RuntimeError(f'the run did not end: see {g.log_dir}')
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    (t0, k0, c0), (t1, k1, c1) = marks['start'], marks['end']
    return {'cpu_percent': {n: 100.0 * (c1[n] - c0[n]) / (t1 - t0) for n in NODES},
            'cpu_us_per_step': {n: 1e6 * (c1[n] - c0[n]) / (k1 - k0) for n in NODES},
            'rate_hz': (k1 - k0) / (t1 - t0)}


def main(argv=None):
    """Run the benchmark and print its numbers (or JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=10.0, help='s of real time per run')
    ap.add_argument('--skip', type=float, default=1.0, help='start-up s not measured')
    ap.add_argument('--rate', type=float, default=100.0, help='Hz')
    ap.add_argument('--repeat', type=int, default=2, help='trials (medians are reported)')
    ap.add_argument('--estimators', nargs='+', default=list(ESTIMATORS),
                    choices=list(ESTIMATORS))
    ap.add_argument('--baseline', metavar='DIR',
                    help='source tree whose package the nodes import for the baseline runs')
    ap.add_argument('--floor', action='store_true',
                    help='also run the loop of cpu_floor.py (its messages, no ES work)')
    ap.add_argument('--floor-best-effort', action='store_true',
                    help='also run cpu_floor.py with best-effort QoS (this process then reads '
                         'plant_state best effort in every variant)')
    ap.add_argument('--json', action='store_true', help='print the numbers as JSON')
    args = ap.parse_args(argv)
    workdir, env = bench_env('rlses_cpu_')
    variants = {'this tree': with_profile(env, workdir, 'this')}
    if args.baseline:
        base = dict(env, PYTHONPATH=os.path.abspath(args.baseline))
        variants = {'baseline': with_profile(base, workdir, 'base'),
                    'this tree': variants['this tree']}
    floors = {'floor': 'reliable'} if args.floor else {}
    if args.floor_best_effort:
        floors['floor best effort'] = 'best_effort'
    variants.update({name: variants['this tree'] for name in floors})
    runs = {(v, e): [] for v in variants for e in args.estimators}
    for trial in range(args.repeat):
        order = list(variants.items())
        if trial % 2:                                   # alternate which goes first
            order.reverse()
        for est in args.estimators:
            for variant, venv in order:
                tag = f"{trial}_{variant.replace(' ', '_')}"
                runs[variant, est].append(realtime_cpu(venv, est, args, workdir, tag,
                                                       floors.get(variant)))
    results = {}
    for (variant, est), trials in runs.items():
        results.setdefault(est, {})[variant] = {
            'cpu_percent': {n: round(statistics.median(t['cpu_percent'][n] for t in trials), 2)
                            for n in NODES},
            'cpu_us_per_step': {n: round(statistics.median(
                t['cpu_us_per_step'][n] for t in trials), 1) for n in NODES},
            'rate_hz': round(statistics.median(t['rate_hz'] for t in trials), 1),
            'trials': trials}
    results.update({'duration': args.duration, 'skip': args.skip, 'rate': args.rate,
                    'repeat': args.repeat, 'baseline': args.baseline})
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f'real-time CPU per node: {args.rate:g} Hz, {args.duration:g} s runs (first '
          f'{args.skip:g} s not measured), median of {args.repeat} trials, {os.cpu_count()} CPUs'
          + (f', baseline {args.baseline}' if args.baseline else ''))
    for est in args.estimators:
        r = results[est]
        for variant in variants:
            cpu = ', '.join(f'{n} {v:.1f}' for n, v in r[variant]['cpu_percent'].items())
            per_step = ', '.join(f'{v:.0f}' for v in r[variant]['cpu_us_per_step'].values())
            print(f'  {est:6s} {variant:17s} CPU % of a core: {cpu} | us a plant step: '
                  f'{per_step} | plant at {r[variant]["rate_hz"]:.1f} Hz')
        if args.baseline:
            ratio = ', '.join(
                f'{n} {r["this tree"]["cpu_percent"][n] / r["baseline"]["cpu_percent"][n]:.2f}'
                for n in NODES)
            print(f'  {est:6s} ratio this tree / baseline: {ratio}')
        for floor in floors:
            ratio = ', '.join(
                f'{n} {r[floor]["cpu_percent"][n] / r["this tree"]["cpu_percent"][n]:.2f}'
                for n in NODES)
            print(f'  {est:6s} ratio {floor} / this tree: {ratio}')
    print('  goal: at most 5 % of a core per node at 100 Hz')
    return 0


if __name__ == '__main__':
    sys.exit(main())
