"""
What the run's tags cost: lockstep steps per second with and without the run key, side by side.

Every sample of a run carries a keyed tag (:mod:`rlses_ros.nodes.seal`) that its readers
check, and lockstep readers keep all samples (:func:`rlses_ros.nodes.qos.reader_qos`).
This script runs the scalar lockstep scenario of ``lockstep_benchmark.py`` (plant,
estimator, controller as processes, started as ``rlses run`` starts them, no recorder)
alternately with a run key in the nodes' environment and without one, ``--repeat`` times
each, and prints the median steps per second of both and their ratio (load on a shared
machine cancels out as far as alternating trials allow), plus the cost of one tag and one
check in this process.

    .venv/bin/python benchmarks/run_key_cost.py [--steps 3000] [--repeat 3]
"""

import argparse
import os
import random
import statistics
import sys
import tempfile
import timeit

import lockstep_benchmark as bench
from rlses_ros.nodes.seal import KEY_VARIABLE, new_key, RunSeal
from rlses_ros.tools.dds import discovery_env
from rlses_ros.tools.procs import ros_env


def tag_cost():
    """Return (us per tag, us per check) of a 2-vector sample."""
    seal = RunSeal(new_key())
    frame = seal.frame('theta', 123_000_000, '', (0.1, 0.2))
    n = 20000
    tag = timeit.timeit(lambda: seal.frame('theta', 123_000_000, '', (0.1, 0.2)), number=n)
    check = timeit.timeit(lambda: seal.check('theta', 123_000_000, frame, (0.1, 0.2)),
                          number=n)
    return 1e6 * tag / n, 1e6 * check / n


def main(argv=None):
    """Print the steps per second with and without the run key and their ratio."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--steps', type=int, default=3000)
    ap.add_argument('--skip', type=int, default=300)
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args(argv)
    workdir = tempfile.mkdtemp(prefix='rlses_keycost_')
    env = ros_env(domain_id=int(os.environ.get('ROS_DOMAIN_ID') or random.randint(101, 200)),
                  log_dir=os.path.join(workdir, 'ros_log'))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    discovery_env(env, workdir)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_LOG_DIR',
                                           'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'FASTRTPS_DEFAULT_PROFILES_FILE')})
    rates = {'without key': [], 'with key': []}
    for _ in range(args.repeat):
        for name in rates:
            variant = dict(env)
            variant.pop(KEY_VARIABLE, None)
            if name == 'with key':
                variant[KEY_VARIABLE] = new_key()
            rate, _ = bench.lockstep(variant, 'events', args.steps, args.skip, workdir)
            rates[name].append(rate)
    median = {name: statistics.median(values) for name, values in rates.items()}
    tag, check = tag_cost()
    print(f'run key cost: {args.steps} lockstep steps (first {args.skip} not timed), '
          f'median of {args.repeat} alternating trials, {os.cpu_count()} CPUs')
    for name, values in rates.items():
        print(f'  {name:12s} {median[name]:7.1f} steps/s  (trials: '
              f'{", ".join(f"{v:.1f}" for v in values)})')
    print(f'  ratio with / without: {median["with key"] / median["without key"]:.3f}')
    print(f'  one tag {tag:.1f} us, one check {check:.1f} us (this process)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
