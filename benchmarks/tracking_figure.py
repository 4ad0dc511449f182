#!/usr/bin/env python3
"""
Figure of the tracking benchmark: theta_hat of rls, classical and Newton-ES against theta*(t).

Usage::

    .venv/bin/python benchmarks/tracking_figure.py [--seed 1] [--out docs/figures/tracking.png]

One panel per case of benchmarks/tracking.py named in ``PANELS`` (an optimum step, a sine,
an output offset, a road change, a lag the scenario is not told, a start at the optimum),
each run with the overrides the benchmark gives it, the noise seed ``--seed``; theta* per
step dashed black with its +-2 % band (+-5 % of lambda* for the road change).
"""

import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import optimum_track, SETTLE_TOL, SLIP_TOL  # noqa: E402,I100
from rlses_ros.core.simulator import simulate  # noqa: E402
from tracking import CASE_BY_NAME, overrides, scenario_path, SCHEMES  # noqa: E402,I100

#: the cases drawn (name, component of theta drawn)
PANELS = (('quad_step_0.3', 0), ('quad_sine', 0), ('scalar_offset_+1', 0),
          ('abs_wet_to_dry', 0), ('lag_tau_0.3', 0), ('scalar_at_optimum', 0))
COLOURS = {'rls': 'tab:blue', 'classical': 'tab:orange', 'newton': 'tab:green'}


def draw(out, seed):
    """Draw the panels and save the figure to ``out``."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    fig, axes = pyplot.subplots(len(PANELS), 1, figsize=(11.0, 2.4 * len(PANELS)))
    for ax, (name, i) in zip(axes, PANELS):
        c = CASE_BY_NAME[name]
        star = None
        for scheme in SCHEMES:
            with np.errstate(all='ignore'):
                r = simulate(scenario_path(c['study'], scheme), seed=seed,
                             overrides=overrides(c, scheme))
            ax.plot(r.t, r.theta_hat[:, i], color=COLOURS[scheme], lw=1.2, label=scheme)
            star = optimum_track(r)[:, i], r.t
        values, t = star
        tol = SLIP_TOL if c['study'] == 'abs' else SETTLE_TOL
        band = np.where(values == 0.0, tol, tol * np.abs(values))
        ax.fill_between(t, values - band, values + band, color='0.85', lw=0)
        ax.plot(t, values, 'k--', lw=1.0, label='theta*(t)')
        if c['study'] == 'abs':
            ax.set_xlim(0.0, t[-1])
        ax.set_ylabel(f'theta_hat_{i}')
        ax.set_title(f"{name}: {c['note'] or c['kind']} (seed {seed})", fontsize=9)
        ax.legend(loc='center left', bbox_to_anchor=(1.0, 0.5), fontsize=8)
    axes[-1].set_xlabel('t (s)')
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(f'wrote {out}')


def main(argv=None):
    """Run the command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--out', default=os.path.join(ROOT, 'docs', 'figures', 'tracking.png'))
    args = ap.parse_args(argv)
    draw(args.out, args.seed)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
