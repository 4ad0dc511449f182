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
import statistics
import sys
import timeit

import lockstep_benchmark as bench
from rlses_ros.nodes.seal import KEY_VARIABLE, new_key, RunSeal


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
    workdir, env = bench.bench_env('rlses_keycost_')
    loop = argparse.Namespace(steps=args.steps, skip=args.skip, hops=False, profile=None)
    rates = {'without key': [], 'with key': []}
    for _ in range(args.repeat):
        for name in rates:
            variant = dict(env)
            variant.pop(KEY_VARIABLE, None)
            if name == 'with key':
                variant[KEY_VARIABLE] = new_key()
            rates[name].append(bench.lockstep(variant, 'events', 'rls', loop,
                                              workdir)['steps_per_s'])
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
