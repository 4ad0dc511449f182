#!/usr/bin/env python3
"""
The tracking targets on a seeded random family of plants nobody tuned for (issue 11).

Usage::

    .venv/bin/python benchmarks/tracking_family.py [--seeds 10] [--half tuning|check|all]
        [--schemes rls classical newton] [--processes 1] [--family-seed 2614] [--size 24]
        [--rls-set NODE.PARAM=VALUE ...] [--list] [--json out.json] [--report out.json]

The family (``family()``, a fixed family seed) holds ``--size`` plants of the kinds of
issue 11's targets (a) and (b), in the case format of benchmarks/tracking_cases.py and run
through benchmarks/tracking.py's ``run``, ``evaluate`` and ``target`` (every scheme's study
scenario untouched except the plant; N = 1 runs the scalar study, N >= 2 the vector study):

- kind ``step``: started at theta*, the optimum steps by 1-10 dither amplitudes (0.02) in
  a random direction at a random time 5-15 s after the start, 10 s more; target (a): median
  ``resettle_time`` <= 1.5 x the median fresh-start settle over the same distance;
- kind ``offset``: started 5 dither amplitudes from theta* in a random direction, y steps by
  +-(0.1-10) x the map's curvature scale at 5-15 s; kind ``drift``: the same start, y
  drifts by +-(0.01-1) x the curvature scale per s from 1-5 s; target (b): theta_hat within
  +-2 % of theta* for >= 95 % of the steps after 1 s (median).  Each offset or drift plant
  also runs without its output change ('no change: in band'): the share of the band that
  plant allows at all, so that a miss of the change is told from a band the plant's noise
  and curvature never let theta_hat hold (an information limit, not the change).

The curvature scale of a map is the fall of y over 0.1 from its optimum along a direction of
the geometric-mean curvature: c_g 0.1^2 / 2 (c_g the geometric mean of |H|'s eigenvalues).
The family's draws (log-uniform where a range spans decades): map quadratic (N 1-4),
rotated_quadratic (N 2-4, angle -1.5..1.5 rad), paper_scalar (N 1: k3 and the gain set so
that theta* and |h''| are the drawn ones) or paper_vector (N 2-4: m*_i = c_i u*_i^2, so that
|h_i''| = c_i at u*_i); curvatures 10-1000 per component; y* 0 (one in four) or 1-1e6
(quadratic maps; the paper maps keep their own level); noise sigma 0 (one in four) or
0-0.1.  Plant i has kind i mod 3 and map (i // 3) mod 4, so each half below holds every map
with every kind.

Rule against the information limit: every component of theta* (before and after a step) is
at least 2 dither amplitudes (0.04) away from 0, because the +-2 % band of a component near
0 is below what the dither can resolve (tracking.py's held-out rotated step: theta*_1 =
-0.05 has a band of 1/20 dither amplitude and no scheme settles there even from a fresh
start).  Plants whose narrowest band is under 1/10 dither amplitude (|theta*_i| < 0.1) are
still counted apart in the pass counts ('narrow band'; for a step, the band after it).

Two halves by family index: ``tuning`` (the first half) for every decision, ``check`` (the
second half) evaluated, never tuned on.
"""

import argparse
import json
import multiprocessing
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import tracking  # noqa: E402,I100
from tracking_cases import case  # noqa: E402

FAMILY_SEED = 2614
SIZE = 24
AMPLITUDE = 0.02                                  # the studies' dither amplitude
MIN_COMPONENT = 2 * AMPLITUDE                     # |theta*_i| >= 2 dither amplitudes
NARROW = 0.1                                      # |theta*_i| below: band < a / 10
KINDS = ('step', 'offset', 'drift')
MAPS = ('quadratic', 'rotated_quadratic', 'paper_scalar', 'paper_vector')


def _log_uniform(rng, low, high, size=None):
    return np.exp(rng.uniform(np.log(low), np.log(high), size))


def _unit(rng, n):
    d = rng.normal(size=n)
    return d / np.linalg.norm(d)


def _fmt(values):
    return '[' + ', '.join(f'{float(v):.6g}' for v in np.atleast_1d(values)) + ']'


def _draw_optimum(rng, n, positive):
    mag = rng.uniform(MIN_COMPONENT, 0.5, n)
    return mag if positive else mag * rng.choice([-1.0, 1.0], n)


def _map_args(rng, kind_map, n, u_star, curv):
    """Return the plant overrides of one map with optimum u_star and curvatures curv."""
    if kind_map == 'paper_scalar':
        k1, k2 = 1.05, 23.0
        k3 = k1 * k2 * np.exp(-k2 * u_star[0])                      # theta* = ln(k1 k2/k3)/k2
        gain = curv[0] / (k2 * k3)                                  # |h''(theta*)| = g k2 k3
        return ['plant.map=paper_scalar', f'plant.k3={k3:.8g}', f'plant.gain={gain:.8g}']
    if kind_map == 'paper_vector':
        return ['plant.map=paper_vector', f'plant.u_star={_fmt(u_star)}',
                f'plant.m_star={_fmt(curv * u_star ** 2)}']
    y_star = 0.0 if rng.uniform() < 0.25 else float(_log_uniform(rng, 1.0, 1e6))
    out = [f'plant.map={kind_map}', f'plant.u_star={_fmt(u_star)}',
           f'plant.curvature={_fmt(curv)}', f'plant.y_star={y_star:.6g}']
    if kind_map == 'rotated_quadratic':
        out.append(f'plant.rotation={rng.uniform(-1.5, 1.5):.4f}')
    return out


def _plant(i, rng, half):
    kind, kind_map = KINDS[i % 3], MAPS[(i // 3) % 4]
    n = {'quadratic': int(rng.integers(1, 5)), 'rotated_quadratic': int(rng.integers(2, 5)),
         'paper_scalar': 1, 'paper_vector': int(rng.integers(2, 5))}[kind_map]
    positive = kind_map.startswith('paper')
    u_star = _draw_optimum(rng, n, positive)
    if kind_map == 'paper_scalar':
        u_star = rng.uniform(0.06, 0.4, 1)                          # positive, k3 stays sane
    curv = _log_uniform(rng, 10.0, 1000.0, n)
    plant = _map_args(rng, kind_map, n, u_star, curv)
    sigma = 0.0 if rng.uniform() < 0.25 else float(rng.uniform(0.0, 0.1))
    plant.append(f'plant.noise_sigma={sigma:.4g}')
    scale = float(np.exp(np.mean(np.log(curv)))) * 0.1 ** 2 / 2
    study = 'scalar' if n == 1 else 'vector'
    info = {'map': kind_map, 'n': n, 'sigma': sigma, 'curvature': curv.round(3).tolist(),
            'theta_star': u_star.round(5).tolist()}
    if kind == 'step':
        while True:                                                  # keep the rule after it
            shift = rng.uniform(1.0, 10.0) * AMPLITUDE * _unit(rng, n)
            after = u_star + shift
            if np.all(np.abs(after) >= MIN_COMPONENT) and (not positive or np.all(after > 0)):
                break
        t_step = float(rng.uniform(5.0, 15.0))
        plant += ['plant.optimum_shift_kind=step', f'plant.optimum_shift={_fmt(shift)}',
                  f'plant.optimum_shift_time={t_step:.3f}']
        theta0, duration, shift_time = u_star, round(t_step + 10.0, 3), round(t_step, 3)
        info.update(step_a=round(float(np.linalg.norm(shift)) / AMPLITUDE, 2),
                    t_change=round(t_step, 2), theta_star_after=after.round(5).tolist())
        narrow = bool(np.min(np.abs(after)) < NARROW)               # the band re-settled into
    else:
        theta0 = u_star + 5 * AMPLITUDE * _unit(rng, n)
        sign = float(rng.choice([-1.0, 1.0]))
        if kind == 'offset':
            size = sign * float(_log_uniform(rng, 0.1, 10.0)) * scale
            t_change = float(rng.uniform(5.0, 15.0))
            plant += [f'plant.output_offset={size:.6g}',
                      f'plant.output_offset_time={t_change:.3f}']
        else:
            size = sign * float(_log_uniform(rng, 0.01, 1.0)) * scale
            t_change = float(rng.uniform(1.0, 5.0))
            plant += [f'plant.output_drift={size:.6g}',
                      f'plant.output_offset_time={t_change:.3f}']
        duration, shift_time = 20.0, None
        info.update(size=round(size, 6), scale=round(scale, 4), t_change=round(t_change, 2))
        narrow = bool(np.min(np.abs(u_star)) < NARROW)
    info['narrow'] = narrow
    name = f'F{i:02d}_{kind}_{kind_map}_n{n}'
    c = case(name, study, kind, plant, theta0=[round(float(v), 6) for v in theta0],
             duration=duration, shift_time=shift_time, note=json.dumps(info))
    c['half'] = 'tuning' if i < half else 'check'
    c['info'] = info
    return c


def family(seed=FAMILY_SEED, size=SIZE):
    """Return the family's cases; the first half is 'tuning', the second 'check'."""
    rng = np.random.default_rng(seed)
    return [_plant(i, rng, size // 2) for i in range(size)]


def control(c):
    """Return the offset/drift plant ``c`` without its output change (the band it can hold)."""
    plant = [o for o in c['plant'] if not o.startswith(('plant.output_offset=',
                                                        'plant.output_drift='))]
    return dict(c, name=c['name'] + '~nochange', plant=plant)


def _row(c, s, table, scheme):
    info = c['info']
    if c['kind'] == 'step':
        what = f"step {info['step_a']} a at {info['t_change']} s"
        m1 = tracking.fmt('resettle_time', s['resettle_time'])
        m2 = tracking.fmt('fresh_settle_time', s['fresh_settle_time'])
    else:
        what = f"{c['kind']} {info['size']:.3g} from {info['t_change']} s"
        m1 = tracking.fmt('time_in_band', s['time_in_band'])
        m2 = tracking.fmt('final_error', s['final_error'])
    band = min(abs(v) for v in info.get('theta_star_after', info['theta_star']))
    ctl = '-'
    if c['kind'] != 'step':
        ctl = tracking.fmt('time_in_band', table[control(c)['name']][scheme]['time_in_band'])
    return [c['name'], f"{info['sigma']:.3g}", f'{0.02 * band / AMPLITUDE:.2f}', what, m1, m2,
            ctl]


def report(cases, table, schemes):
    """Print the per-plant tables and the pass counts per half; return the counts."""
    counts = {}
    header = ['plant', 'sigma', 'band/a', 'change', 'metric 1 (med / worst)',
              'metric 2 (med / worst)', 'no change: in band', 'target']
    for half in ('tuning', 'check'):
        group = [c for c in cases if c['half'] == half]
        if not group:
            continue
        for scheme in schemes:
            rows = []
            for c in group:
                s = table[c['name']][scheme]
                verdict = tracking.target(c, s)
                rows.append(_row(c, s, table, scheme) + [verdict])
                keys = ['all', 'narrow band' if c['info']['narrow'] else 'wide band']
                if c['kind'] != 'step':                              # the band the plant holds
                    held = tracking.target(c, table[control(c)['name']][scheme]) == 'met'
                    keys.append('held without change' if held else 'not held without change')
                for key in keys:
                    k = (half, scheme, c['kind'] if c['kind'] == 'step' else 'offset/drift', key)
                    hit = counts.setdefault(k, [0, 0])
                    hit[0] += verdict == 'met'
                    hit[1] += 1
            print(f'Family, {half} half, {scheme} '
                  '(metric 1: resettle / fresh settle for steps, '
                  'time in band after 1 s / final error for offset and drift)')
            print(tracking.text_table(header, rows))
            print()
    print('Pass counts (target met / plants)')
    rows = [[h, sch, kind, key, f'{a} of {b}'] for (h, sch, kind, key), (a, b) in
            sorted(counts.items())]
    print(tracking.text_table(['half', 'scheme', 'target', 'plants', 'met'], rows))
    return counts


def main(argv=None):
    """Run the command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--seeds', type=int, default=10, help='noise seeds 1..N (default 10)')
    ap.add_argument('--half', default='tuning', choices=('tuning', 'check', 'all'))
    ap.add_argument('--cases', nargs='*', default=None, help='plant names (default: the half)')
    ap.add_argument('--schemes', nargs='*', default=['rls'], choices=tracking.SCHEMES)
    ap.add_argument('--processes', type=int, default=1)
    ap.add_argument('--family-seed', type=int, default=FAMILY_SEED)
    ap.add_argument('--size', type=int, default=SIZE)
    ap.add_argument('--rls-set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    ap.add_argument('--list', action='store_true', help='print the plants and exit')
    ap.add_argument('--json', default='')
    ap.add_argument('--report', default='', metavar='JSON',
                    help='print the tables of an earlier --json output and exit')
    args = ap.parse_args(argv)
    if args.report:
        with open(args.report, encoding='utf-8') as f:
            old = json.load(f)
        cases = list(old['cases'].values())
        report(cases, old['table'], list(old['table'][cases[0]['name']]))
        return 0
    cases = family(args.family_seed, args.size)
    tracking.CASE_BY_NAME.update({c['name']: c for c in cases})     # the workers see them
    if args.list:
        for c in cases:
            print(c['name'], c['half'], c['note'])
            print('   ', ' '.join(c['plant']), 'theta0', c['theta0'])
        return 0
    cases = [c for c in cases if args.half in ('all', c['half'])]
    if args.cases:
        cases = [c for c in cases if c['name'] in args.cases]
    controls = [control(c) for c in cases if c['kind'] != 'step']
    tracking.CASE_BY_NAME.update({c['name']: c for c in controls})
    multiprocessing.set_start_method('fork', force=True)
    t0 = time.time()
    table, cpu = tracking.run(cases + controls, args.schemes, list(range(1, args.seeds + 1)),
                              args.processes, args.rls_set)
    print(f'Family seed {args.family_seed}, seeds 1..{args.seeds}, '
          f'{time.time() - t0:.0f} s wall, {cpu:.0f} s CPU')
    counts = report(cases, table, args.schemes)
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump({'cases': {c['name']: c for c in cases}, 'table': table,
                       'counts': {' | '.join(k): v for k, v in counts.items()}}, f, indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
