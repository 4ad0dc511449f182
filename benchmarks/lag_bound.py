#!/usr/bin/env python3
"""
How long the dither phase takes to tell two plant lags apart (issue 11, dynamic plant).

Usage::

    .venv/bin/python benchmarks/lag_bound.py [--scenario config/dynamic_rls.yaml]

The plant's response to the dither a sin(w t) is g a |G| sin(w t - phi) with phi = atan(w
tau): its phase is the only place the dither carries the lag.  Fitted by least squares
from n samples of noise sigma (in-phase and quadrature regressors), the phase has the
standard error sigma / (|g| a sqrt(n / 2)); two lags tau_1, tau_2 are told apart at three
standard errors after n = 2 (3 sigma / (|g| a |phi_1 - phi_2|))^2 samples, with theta_hat
held where the gradient is g (a moving theta_hat adds its own response, which the dither
fit cannot separate within a fraction of a dither period).  The table gives that time at
the scenario's start, at 1 dither amplitude and at the +-2 % band's edge from theta*, for
neighbouring lags of the range the issue asks for (0.02 to 1 s); the fit also needs at
least about half a dither period (pi / w) to separate in-phase and quadrature.
"""

import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from plant_sim_nodes.maps import paper_scalar  # noqa: E402
from rlses_ros.core.scenario import load_scenario  # noqa: E402,I100
from tables import text_table  # noqa: E402,I100

PAIRS = ((0.02, 0.0), (0.02, 0.1), (0.1, 0.3), (0.3, 1.0))


def main():
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--scenario', default=os.path.join(ROOT, 'config', 'dynamic_rls.yaml'))
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    shared, plant = sc.params('/**'), sc.params('plant')
    a, w = float(shared['dither_amplitude'][0]), float(shared['dither_frequency'][0])
    T, sigma = float(shared['sample_time']), float(plant['noise_sigma'])
    theta0 = float(shared['theta0'][0])
    p = dict(paper_scalar.defaults)
    star = float(paper_scalar.optimum(p)[0][0])

    def slope(u, h=1e-6):
        f = paper_scalar.value
        return float((f(np.array([u + h]), 0.0, p) - f(np.array([u - h]), 0.0, p)) / (2 * h))

    places = [('start', theta0), ('1 a', star - a), ('band edge', star - 0.02 * star)]
    rows = []
    for t1, t2 in PAIRS:
        dphi = abs(np.arctan(w * t1) - np.arctan(w * t2))
        row = [f'{t1} vs {t2}', f'{np.degrees(dphi):.1f}']
        for _, u in places:
            n = 2.0 * (3.0 * sigma / (abs(slope(u)) * a * dphi)) ** 2
            row.append(f'{n * T:.3g}')
        rows.append(row)
    print(f'{os.path.relpath(args.scenario, ROOT)}: a = {a}, w = {w} rad/s, sigma = {sigma}, '
          f'T = {T} s; half a dither period = {np.pi / w:.2f} s; theta* = {star:.5f}')
    header = ['lags (s)', 'phase diff (deg)'] + [f'time at {name} (s)' for name, _ in places]
    print(text_table(header, rows))


if __name__ == '__main__':
    main()
