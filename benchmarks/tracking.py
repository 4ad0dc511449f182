#!/usr/bin/env python3
"""
Tracking benchmark: plants that change, lag and flatten (issue 11).

Usage::

    .venv/bin/python benchmarks/tracking.py [--seeds 20] [--set tuning|held_out|all]
        [--cases NAME ...] [--schemes rls classical newton] [--processes 2]
        [--rls-set NODE.PARAM=VALUE ...] [--json out.json] [--markdown out.md]

Every case is a plant of one of the four studies (scalar map, vector map, dynamic plant,
ABS wheel) changed by plant parameters only (SPEC section 11: the optimum steps, ramps or
oscillates, the output level steps or drifts, the road changes, the lag, the map's shape,
the dimension, the level of y*, the start).  Each scheme runs with its study's scenario
untouched except the plant (and theta0, whose length sets N; a scheme's per-component
lists follow the rule it was tuned with): ``rls`` = config/<study>_rls.yaml (the default
design), ``classical`` = config/<study>_classical.yaml (tuned classical ES), ``newton`` =
config/<study>_newton.yaml (tuned Newton-based ES of Ghaffari, Krstic & Nesic 2012).  Seeds
1..--seeds of the measurement noise, offline (the simulator equals the node runs bit for
bit).  Numbers are median / worst over the seeds.

Two sets: ``tuning`` (the cases the design was developed and tuned on) and ``held_out``
(cases of the same kinds with other maps, sizes, directions and times, kept out of every
design decision and reported separately).

Metrics (rlses_ros.analysis.metrics, against the plant's current optimum theta*(t)):

- step: ``resettle_time`` (+-2 %) after the step, and the settle time of a fresh start over
  the same distance (the same plant with the optimum already moved, started at the old
  optimum); target: median re-settle <= 1.5 x median fresh settle;
- ramp, sine: ``time_in_band`` and ``tracking_rmse`` from the start of the motion;
- offset, drift: ``time_in_band`` over the steps after 1 s (target >= 95 %);
- lag (dynamic plant with tau the scenario is not told): ``settle_time`` (target <= 5 s) and
  the peak-to-peak of theta_hat over the last quarter in dither amplitudes (a limit cycle);
- road (ABS preset): ``distance_ratio`` (target <= 1.03) and the slip estimate settle;
- road change: ``distance_ratio`` against the piecewise ideal (target <= 1.05) and the
  share of seeds whose slip estimate is within +-5 % of the new lambda* from at most 1 s
  after the change until the stop (target >= 18 of 20);
- start at the optimum: ``max_excursion`` in dither amplitudes (target <= 1);
- shape (flat top, ill-conditioned, N up to 6, large y*): ``settle_time``, ``final_error``.
"""

import argparse
import json
from multiprocessing import Pool
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import (compute_metrics, max_excursion,  # noqa: E402,I100
                                        optimum_track, resettle_time, settle_time, SLIP_TOL,
                                        time_in_band, tracking_rmse)
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from tables import markdown_table, text_table  # noqa: E402,I100

SCHEMES = ('rls', 'classical', 'newton')
from tracking_cases import CASES  # noqa: E402,I100


# -- scenarios ------------------------------------------------------------------------------
def scenario_path(study, scheme):
    """Return the scenario file of ``scheme`` in ``study``."""
    return os.path.join(ROOT, 'config', f'{study}_{scheme}.yaml')


def _per_component(value, n):
    values = [float(v) for v in np.atleast_1d(value)]
    return values if len(values) == n else [values[0]] * n


def dimension_overrides(study, scheme, theta0):
    """
    Return the overrides that give a study's scenario the dimension len(theta0).

    The dither amplitude and the gain keep their first component; the frequencies follow
    the scheme's own rule (rls: w_0 * 1.3^i, the rule of the declared default 30 * 1.3^i;
    classical and newton: w_0 * (1 + 0.37 i), the rule of their tuning grids).
    """
    sc = load_scenario(scenario_path(study, scheme))
    shared = sc.params('/**')
    n = len(theta0)
    out = [f'/**.theta0={list(theta0)}']
    if len(shared.get('theta0', [0.0])) == n:
        return out
    amp = shared.get('dither_amplitude') or [0.02]
    out.append(f'/**.dither_amplitude={[float(amp[0])] * n}')
    freq = shared.get('dither_frequency') or []
    if scheme == 'rls' and (not freq or float(freq[0]) == 30.0):
        out.append('/**.dither_frequency=[]')                  # the default 30 * 1.3^i
    elif scheme == 'rls':
        freqs = [round(float(freq[0]) * 1.3 ** i, 3) for i in range(n)]
        out.append(f'/**.dither_frequency={freqs}')
    else:
        w0 = float(freq[0]) if freq else 30.0
        out.append(f'/**.dither_frequency={[round(w0 * (1.0 + 0.37 * i), 3) for i in range(n)]}')
    gain = sc.params('controller').get('gain')
    if gain is not None and np.ndim(gain) > 0:
        out.append(f'controller.gain={_per_component(gain, n)}')
    est = sc.params('estimator')
    if 'initial_inverse_hessian' in est:
        out.append(f"estimator.initial_inverse_hessian={[est['initial_inverse_hessian'][0]]}")
    return out


def overrides(c, scheme, fresh=False):
    """Return the --set overrides of case ``c`` for ``scheme`` (fresh: the step's twin)."""
    out = list(c['plant'])
    if c['study'] == 'abs':
        out.append('plant.duration=30.0')            # every road's stop, snow included
    if c['theta0'] is not None:
        out += dimension_overrides(c['study'], scheme, c['theta0'])
    if c['duration'] is not None:
        out.append(f"plant.duration={c['duration']}")
    if fresh:
        # the same plant with the optimum moved from the start, started at the old optimum
        out = [o for o in out if not o.startswith('plant.optimum_shift_time')]
        out.append('plant.optimum_shift_time=0.0')
        if c['theta0'] is None:
            out.append(f'/**.theta0={list(_old_optimum(c, scheme))}')
        out.append(f"plant.duration={(c['duration'] or 20.0) - c['shift_time']}")
    return out


def _old_optimum(c, scheme):
    r = simulate(scenario_path(c['study'], scheme), seed=1, duration=0.02,
                 overrides=[o for o in c['plant'] if not o.startswith('plant.optimum_shift')])
    return np.asarray(r.plant_info['theta_star'], dtype=float).round(6).tolist()


# -- one run ----------------------------------------------------------------------------------
def _num(v):
    return float('inf') if v is None else float(v)


def evaluate(c, scheme, r):
    """Return the metrics of case ``c`` for one run ``r``."""
    t, th = r.t, r.theta_hat
    star = optimum_track(r)
    a = np.asarray(r.params['controller']['dither_amplitude'] or [0.02], dtype=float)
    a = np.broadcast_to(a, (th.shape[1],))
    finite = bool(np.all(np.isfinite(th)))
    m = compute_metrics(r) if finite else {}
    out = {'diverged': float(not finite), 'final_error': _num(m.get('final_error'))}
    kind = c['kind']
    if not finite:
        return out
    if kind == 'step':
        out['resettle_time'] = _num(resettle_time(t, th, star))
    elif kind in ('ramp', 'sine'):
        out['time_in_band'] = time_in_band(t, th, star, start=c['shift_time'])
        out['tracking_rmse'] = tracking_rmse(t, th, star, start=c['shift_time'])
    elif kind in ('offset', 'drift'):
        out['time_in_band'] = time_in_band(t, th, star, start=1.0)
    elif kind == 'lag':
        out['settle_time'] = _num(m['settle_time'])
        last = t >= t[-1] - 0.25 * (t[-1] - t[0])
        out['limit_cycle'] = float(np.max(np.ptp(th[last], axis=0) / a))
        out['y_loss'] = _num(m['y_loss'])
    elif kind == 'road':
        out['distance_ratio'] = _num(m['distance_ratio'])
        out['slip_estimate_settle_time'] = _num(m['slip_estimate_settle_time'])
    elif kind == 'road_change':
        out['distance_ratio'] = _num(m['distance_ratio'])
        stop = m['stop_time'] if m['stop_time'] is not None else t[-1]
        keep = t <= stop
        lam = star[:, 0]
        changed = np.flatnonzero(lam[1:] != lam[:-1])
        if changed.size:
            t_change = t[changed[0] + 1]
            rs = resettle_time(t[keep], th[keep], star[keep], tol=SLIP_TOL)
            out['slip_resettle_time'] = _num(rs)
            out['slip_resettled_1s'] = float(rs is not None and rs <= 1.0)
            out['change_time'] = float(t_change)
        else:
            out['slip_resettle_time'] = float('nan')
            out['slip_resettled_1s'] = float('nan')
    elif kind == 'start':
        exc = max_excursion(t, th, star)
        out['max_excursion_a'] = _num(None if exc is None else
                                      np.max(np.max(np.abs(th - star), axis=0) / a))
    else:
        out['settle_time'] = _num(m['settle_time'])
    return out


def _run(job):
    name, scheme, seed, fresh, extra = job
    c = CASE_BY_NAME[name]
    start = time.process_time()
    extra = list(extra) if scheme == 'rls' else []
    with np.errstate(all='ignore'):
        r = simulate(scenario_path(c['study'], scheme), seed=seed,
                     overrides=overrides(c, scheme, fresh) + extra)
    if fresh:
        st = settle_time(r.t, r.theta_hat, optimum_track(r))
        res = {'fresh_settle_time': _num(st)}
    else:
        res = evaluate(c, scheme, r)
    return res, time.process_time() - start


CASE_BY_NAME = {c['name']: c for c in CASES}

#: the metrics shown per kind, and the target of each (None: reported only)
SHOW = {
    'step': ('resettle_time', 'fresh_settle_time'),
    'ramp': ('time_in_band', 'tracking_rmse'),
    'sine': ('time_in_band', 'tracking_rmse'),
    'offset': ('time_in_band', 'final_error'),
    'drift': ('time_in_band', 'final_error'),
    'lag': ('settle_time', 'limit_cycle'),
    'road': ('distance_ratio', 'slip_estimate_settle_time'),
    'road_change': ('distance_ratio', 'slip_resettle_time'),
    'start': ('max_excursion_a', 'final_error'),
    'shape': ('settle_time', 'final_error'),
}
HIGHER_IS_BETTER = ('time_in_band', 'slip_resettled_1s')


def summarise(rows):
    """Return {metric: (median, worst)} over seeds."""
    out = {}
    for key in rows[0]:
        v = np.array([r.get(key, np.nan) for r in rows], dtype=float)
        v = v[~np.isnan(v)]
        if key == 'diverged':
            out[key] = (float(np.median(v)), float(np.sum(v)))
        elif key == 'slip_resettled_1s':
            out[key] = (float(np.sum(v)), float(v.size))
        elif v.size == 0:
            out[key] = (float('nan'), float('nan'))
        else:
            worst = np.min(v) if key in HIGHER_IS_BETTER else np.max(v)
            out[key] = (float(np.median(v)), float(worst))
    return out


def target(c, s):
    """Return 'met' / 'NOT met' / '' for the rls row ``s`` of case ``c`` (medians)."""
    kind = c['kind']
    get = (lambda k: s.get(k, (np.nan, np.nan))[0])
    if kind == 'step':
        resettle, fresh = get('resettle_time'), get('fresh_settle_time')
        ok = np.isfinite(resettle) and resettle <= 1.5 * fresh    # never <= 1.5 x never: not met
        if ok and not np.isfinite(fresh):                # literal, but it says little
            return 'met (the fresh start never settles)'
        return _verdict(ok)
    if kind in ('offset', 'drift'):
        return _verdict(get('time_in_band') >= 0.95)
    if kind == 'lag':
        return _verdict(get('settle_time') <= 5.0)
    if kind == 'road':
        return _verdict(get('distance_ratio') <= 1.03)
    if kind == 'road_change':
        hits, total = s.get('slip_resettled_1s', (0, 0))
        return _verdict(get('distance_ratio') <= 1.05 and hits >= 0.9 * total)
    if kind == 'start':
        return _verdict(get('max_excursion_a') <= 1.0)
    return ''


def _verdict(ok):
    return 'met' if ok else 'NOT met'


def fmt(key, pair):
    """Return 'median / worst' of a metric."""
    med, worst = pair
    if key == 'slip_resettled_1s':
        return f'{med:.0f} of {worst:.0f}'

    def one(v):
        if np.isnan(v):
            return '-'
        if np.isinf(v):
            return 'never'
        if key == 'time_in_band':
            return f'{100 * v:.1f} %'
        if key in ('distance_ratio',):
            return f'{v:.4f}'
        if key.endswith('_time'):
            return f'{v:.2f}'
        return f'{v:.3g}'
    return f'{one(med)} / {one(worst)}'


def run(cases, schemes, seeds, processes, rls_set=()):
    """Run every case x scheme x seed; return {case: {scheme: summary}} and CPU seconds."""
    jobs = []
    for c in cases:
        for scheme in schemes:
            for s in seeds:
                jobs.append((c['name'], scheme, s, False, tuple(rls_set)))
                if c['kind'] == 'step':
                    jobs.append((c['name'], scheme, s, True, tuple(rls_set)))
    with Pool(processes) as pool:
        out = pool.map(_run, jobs, chunksize=1)
    cpu = sum(sec for _, sec in out)
    table = {}
    for c in cases:
        table[c['name']] = {}
        for scheme in schemes:
            rows = [res for job, (res, _) in zip(jobs, out)
                    if job[0] == c['name'] and job[1] == scheme and not job[3]]
            summary = summarise(rows)
            fresh = [res for job, (res, _) in zip(jobs, out)
                     if job[0] == c['name'] and job[1] == scheme and job[3]]
            if fresh:
                summary.update(summarise(fresh))
            table[c['name']][scheme] = summary
    return table, cpu


def rows_of(cases, table, schemes):
    """Return (header, rows) of the tracking table."""
    header = ['case', 'kind', 'scheme', 'metric 1', 'metric 2', 'target (rls)']
    rows = []
    for c in cases:
        keys = SHOW[c['kind']]
        for scheme in schemes:
            s = table[c['name']][scheme]
            cells = [f'{k} {fmt(k, s[k])}' if k in s else '-' for k in keys]
            if c['kind'] == 'road_change' and 'slip_resettled_1s' in s:
                cells[1] += f" (<= 1 s: {fmt('slip_resettled_1s', s['slip_resettled_1s'])})"
            if s.get('diverged', (0, 0))[1]:
                cells[1] += f" [diverged {s['diverged'][1]:.0f}]"
            rows.append([c['name'], c['kind'], scheme] + cells +
                        [target(c, s) if scheme == 'rls' else ''])
    return header, rows


def main(argv=None):
    """Run the command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--seeds', type=int, default=20, help='noise seeds 1..N (default 20)')
    ap.add_argument('--set', default='all', choices=('tuning', 'held_out', 'all'))
    ap.add_argument('--cases', nargs='*', default=None, help='case names (default: the set)')
    ap.add_argument('--schemes', nargs='*', default=list(SCHEMES), choices=SCHEMES)
    ap.add_argument('--processes', type=int, default=2)
    ap.add_argument('--rls-set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='override of the rls scheme only (an ablation of the design)')
    ap.add_argument('--json', default='')
    ap.add_argument('--markdown', default='')
    args = ap.parse_args(argv)
    cases = [c for c in CASES if args.set == 'all' or c['held_out'] == (args.set == 'held_out')]
    if args.cases:
        cases = [c for c in CASES if c['name'] in args.cases]
    seeds = list(range(1, args.seeds + 1))
    t0 = time.time()
    table, cpu = run(cases, args.schemes, seeds, args.processes, args.rls_set)
    wall = time.time() - t0
    md = []
    for title, group in (('tuning set', [c for c in cases if not c['held_out']]),
                         ('held-out set (never tuned on)', [c for c in cases if c['held_out']])):
        if not group:
            continue
        header, rows = rows_of(group, table, args.schemes)
        line = (f'Tracking, {title}: seeds 1..{len(seeds)}, median / worst '
                f'({wall:.0f} s wall, {cpu:.0f} s CPU for the whole run)')
        print(line)
        print(text_table(header, rows))
        print()
        md += [line, '', markdown_table(header, rows), '']
    if args.markdown:
        with open(args.markdown, 'w', encoding='utf-8') as f:
            f.write('\n'.join(md))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump({'seeds': seeds, 'cases': {c['name']: c for c in cases},
                       'table': table, 'cpu_seconds': cpu, 'wall_seconds': wall}, f, indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
