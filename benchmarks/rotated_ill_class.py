"""
Rotated ill-conditioned quadratics (a class the held-out H_rotated_ill belongs to), rls only.

Eight noise-free and two noisy (sigma 0.01) rotated quadratics, curvature ratios 100-400,
other rotations and starts than the held-out case, on the vector study's defaults: the
settle time per seed.  Written after the start-up support check (kick12) slowed
H_rotated_ill, to see whether the class is slowed too (docs/paper_reproduction.md,
"Tracking").  Compare two versions of the code by running this file from a worktree of
each (``git worktree add /tmp/old <commit>; cd /tmp && BENCH=/tmp/old/benchmarks python
/tmp/old/benchmarks/rotated_ill_class.py``).

    .venv/bin/python benchmarks/rotated_ill_class.py [--seeds 3]
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import tracking as tb                                            # noqa: E402
from tracking_cases import case                                  # noqa: E402

#: (curvature, rotation, theta0, noise sigma); theta* is [0.3, 0.5] in every case
CLASS = [((1.0, 300.0), 0.3, [0.0, 0.2], 0.0), ((5.0, 2000.0), 1.0, [0.1, 0.1], 0.0),
         ((2.0, 500.0), -0.8, [0.4, 0.4], 0.0), ((1.0, 1000.0), 0.9, [0.0, 0.35], 0.0),
         ((3.0, 800.0), 0.2, [0.2, 0.7], 0.0), ((2.0, 1000.0), -0.4, [0.5, 0.2], 0.0),
         ((1.0, 300.0), 0.3, [0.0, 0.2], 0.01), ((2.0, 500.0), -0.8, [0.4, 0.4], 0.01),
         ((10.0, 1000.0), 0.7, [0.1, 0.3], 0.0), ((1.0, 100.0), 1.2, [0.0, 0.0], 0.0)]


def cases():
    """Return the class in the case format of benchmarks/tracking.py."""
    out = []
    for i, ((c1, c2), rot, theta0, sigma) in enumerate(CLASS):
        out.append(case(f'R{i}_c{c1:g}_{c2:g}_rot{rot:g}_sigma{sigma:g}', 'vector', 'shape', [
            'plant.map=rotated_quadratic', 'plant.u_star=[0.3, 0.5]',
            f'plant.curvature=[{c1}, {c2}]', f'plant.rotation={rot}', 'plant.y_star=1.0',
            f'plant.noise_sigma={sigma}'], theta0=theta0, duration=30.0))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--seeds', type=int, default=3)
    args = parser.parse_args(argv)
    for c in cases():
        tb.CASE_BY_NAME[c['name']] = c
        times = [tb._run((c['name'], 'rls', s, False, ()))[0]['settle_time']
                 for s in range(1, args.seeds + 1)]
        print(f"{c['name']:32s} settle s: {times}", flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
