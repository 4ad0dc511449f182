#!/usr/bin/env python3
"""
Monte-Carlo study of RLS-ES against classical ES (issue 5: the key numbers).

Usage::

    .venv/bin/python benchmarks/monte_carlo.py [--seeds 20] [--json out.json]
        [--markdown out.md] [--studies scalar ...] [--processes 2]
        [--rls-set estimator.lag_test=true]               # an override of the rls scheme
        [--engine local|ray] [--address HOST:PORT]      # the engines of `rlses sweep`
    .venv/bin/python benchmarks/monte_carlo.py --generalisation [--gen-seeds 10]
        [--hessian full|diagonal]                    # also the quadratic-map sweep
    .venv/bin/python benchmarks/monte_carlo.py --lag-sensitivity   # also input_lag 0..0.2 s
    .venv/bin/python benchmarks/monte_carlo.py --tune-classical --seeds 6   # classical grid
        [--wide-grid]                                 # its edge pushed out (30-60 rad/s)
        [--abs-criterion slip_estimate_settle_time|slip_settle_time]

For every study (scalar, vector, dynamic, abs) five schemes run offline on the same noise
seeds 1..--seeds: ``paper-rls`` (config/paper/<study>_rls.yaml, the literal paper reading),
``rls`` (config/<study>_rls.yaml, the default design), ``paper-classical``
(config/paper/<study>_classical.yaml), ``classical`` (config/<study>_classical.yaml,
tuned by ``--tune-classical``) and ``newton`` (config/<study>_newton.yaml, the
Newton-based ES of Ghaffari, Krstic & Nesic 2012, tuned by benchmarks/tune_newton.py).
The offline simulator equals the node run bit for bit (benchmarks/node_study.py checks
it).  Metrics are those of :mod:`rlses_ros.analysis.metrics` (``rlses report`` computes the
same from a record):

- settle_time: first time after which every component of theta_hat stays within +-2 % of
  theta* until the end of the run (never: inf);
- final_error: ||theta_hat - theta*|| at the last step;
- y_loss: mean (y* - y_true)/|y*| over the last 25 % of the run;
- ABS: distance_ratio = stop distance / ((v0^2 - v_stop^2) / (2 g mu_max)),
  slip_estimate_settle_time (theta_hat, the paper's "slip ratio estimation", within +-5 % of
  lambda* until the stop) and slip_settle_time (the wheel slip, dither included); and,
  benchmark only, slip_in_band: the fraction of steps from 1.5 s to the stop with the
  wheel slip within +-5 % of lambda* (worst: the smallest).

The table gives median and worst over the seeds and the speed-up classical / rls of the
median settle time (ABS: also of the median slip_estimate_settle_time).

``--generalisation`` runs the declared defaults of the rls_estimator and es_controller
(the default design, unchanged) on quadratic maps y = 5 - sum_i c (u_i - u*_i)^2 / 2 of
dimension 1..5 and curvature c in {1, 10, 100, 1000}, sigma 0.05, 30 s, with u* drawn
uniformly in [-1, 1] and theta0 = u* +- 0.3 per component (seeds 0..--gen-seeds - 1), once
with the default dither amplitude 0.02 and once with the dither scaled to
a = sqrt(2 sigma / c) (the dither's y signal c a^2 / 2 equal to sigma).  Settling there is
absolute: every component within +-0.02 of u* (u* may be near 0).

``--lag-sensitivity`` runs config/dynamic_rls.yaml (plant tau = 0.1 s) with the estimator's
input_lags [0], [0.05], [0.1] (the default) and [0.2] s.

Every part runs on the machinery of ``rlses sweep`` (rlses_ros.tools.sweep.collect): tasks of
40 runs, each simulated as one batch, on local processes or a Ray cluster (``--engine ray``).
"""

import argparse
import itertools
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import compute_metrics, SLIP_TOL  # noqa: E402,I100
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.tools.engines import make_engine  # noqa: E402
from rlses_ros.tools.sweep import collect  # noqa: E402
from rlses_ros.tools.sweep_task import Job  # noqa: E402
from generalisation import gen_amplitude, gen_metrics, gen_text  # noqa: E402,I100
from generalisation import GEN_CURVATURES, GEN_DIMS, GEN_DURATION, GEN_OFFSET  # noqa: E402
from generalisation import GEN_SIGMA, GEN_TOL, GEN_Y_STAR  # noqa: E402
from tables import markdown_table, text_table  # noqa: E402

STUDIES = ('scalar', 'vector', 'dynamic', 'abs')
SCHEMES = ('paper-rls', 'rls', 'paper-classical', 'classical', 'newton')
#: metrics of every study, then those of the ABS study only
KEYS = ('settle_time', 'final_error', 'y_loss')
ABS_KEYS = ('distance_ratio', 'slip_estimate_settle_time', 'slip_settle_time', 'stop_time',
            'slip_in_band')
#: start of the window of ``slip_in_band`` (s)
IN_BAND_FROM = 1.5
#: metrics whose worst value is the smallest
HIGHER_IS_BETTER = ('slip_in_band',)
#: metrics that are times: None (never) counts as inf
TIME_KEYS = ('settle_time', 'slip_estimate_settle_time', 'slip_settle_time', 'stop_time')

#: classical tuning grid (same seeds as the study; see --tune-classical)
CLASSICAL_GRID = {
    'gain_scale': [0.5, 1.0, 2.0, 4.0, 8.0],
    'dither_amplitude': [0.01, 0.02, 0.04],
    'dither_frequency': [3.0, 7.0, 20.0, 30.0],     # (20, 30 added: faster dithers allow
    'highpass_frequency': [0.6, 2.0, 6.0],          # faster filters and larger gains)
    'lowpass_frequency': [0.8, 2.0, 4.0],
}
#: --wide-grid: the edge of CLASSICAL_GRID pushed out (faster dithers and filters); its
#: 6-seed winners are checked on the 20 seeds before they replace a configuration
WIDE_CLASSICAL_GRID = {
    'gain_scale': [0.5, 1.0, 2.0, 4.0, 8.0],
    'dither_amplitude': [0.01, 0.02],
    'dither_frequency': [30.0, 45.0, 60.0],
    'highpass_frequency': [6.0, 12.0],
    'lowpass_frequency': [2.0, 4.0, 8.0],
}
#: classical gain of the tuning grid at gain_scale 1 (k of the scheme with M = 2/a)
CLASSICAL_BASE_GAIN = {'scalar': 0.002, 'vector': 0.002, 'dynamic': 0.002, 'abs': 0.02}


def scheme_path(study, scheme):
    """Return the scenario file of ``scheme`` in ``study``."""
    kind = scheme.split('-')[-1]
    sub = 'paper' if scheme.startswith('paper') else ''
    return os.path.join(ROOT, 'config', sub, f'{study}_{kind}.yaml')


# -- one run ------------------------------------------------------------------------------------
def evaluate(r):
    """
    Return the metrics of one run (rlses_ros.analysis.metrics), None replaced by inf / nan.

    A time that never happens (None) is inf; a run whose theta_hat is not finite is marked
    ``diverged`` and never settles.
    """
    m = compute_metrics(r)
    if 'distance_ratio' in m:
        m['slip_in_band'] = slip_in_band(r, m['stop_time'])
    out = {}
    for key in KEYS + (ABS_KEYS if 'distance_ratio' in m else ()):
        v = m.get(key)
        if v is None:
            v = np.inf if key in TIME_KEYS or key == 'distance_ratio' else np.nan
        out[key] = float(v)
    out['diverged'] = float(not np.all(np.isfinite(r.theta_hat)))
    if out['diverged']:
        out['settle_time'] = np.inf
    return out


def slip_in_band(r, stop):
    """
    Return the fraction of steps from 1.5 s to the stop with the wheel slip within +-5 %.

    A benchmark-only statistic (not in rlses_ros.analysis.metrics): the wheel slip carries the
    dither and the slip controller's noise, so it rarely stays in the band without a break
    and slip_settle_time is then the last step or never.
    """
    t, slip = np.asarray(r.t), np.asarray(r.plant['slip'])
    lam = float(r.plant_info['lambda_star'])
    end = t[-1] if stop is None else stop
    window = (t >= IN_BAND_FROM) & (t <= end)
    if not np.any(window):
        return float('nan')
    return float(np.mean(np.abs(slip[window] - lam) <= SLIP_TOL * lam))


def summarise(results):
    """Return {metric: {'median', 'worst'}} over seeds (diverged: 'worst' is the count)."""
    out = {}
    for key in results[0]:
        v = np.array([r[key] for r in results], dtype=float)
        if key == 'diverged':
            out[key] = {'median': float(np.median(v)), 'worst': float(np.sum(v))}
            continue
        finite = v[~np.isnan(v)]
        if finite.size == 0:
            out[key] = {'median': float('nan'), 'worst': float('nan')}
        else:
            worst = np.min(finite) if key in HIGHER_IS_BETTER else np.max(finite)
            out[key] = {'median': float(np.median(finite)), 'worst': float(worst)}
    return out


#: CPU seconds of the simulations run so far (summed over worker processes)
CPU_SECONDS = [0.0]
#: runs per task (simulated as one batch by a worker): two schemes of 20 seeds
CHUNK = 40


def _text(path):
    return open(path, encoding='utf-8').read()


def run_jobs(engine, jobs, metrics=evaluate):
    """Run jobs ((scenario text, seed, overrides) each) on the engine; return their metrics."""
    out = collect(engine, [Job(i, text, tuple(ov), seed) for i, (text, seed, ov) in
                           enumerate(jobs)], metrics, CHUNK, sys.stderr.isatty())
    for job, outcome in zip(jobs, out):
        if outcome.error:
            raise RuntimeError(f'run seed {job[1]} {list(job[2])}: {outcome.error}')
        CPU_SECONDS[0] += outcome.cpu
    return [outcome.metrics for outcome in out]


# -- studies --------------------------------------------------------------------------------------
def study_table(engine, seeds, studies=STUDIES, schemes=SCHEMES, rls_set=()):
    """Run every scheme of every study; return {study: {scheme: summary}}."""
    jobs, keys = [], []
    for study in studies:
        for scheme in schemes:
            text = _text(scheme_path(study, scheme))
            for s in seeds:
                jobs.append((text, s, tuple(rls_set) if scheme == 'rls' else ()))
                keys.append((study, scheme))
    res = run_jobs(engine, jobs)
    table = {}
    for study in studies:
        table[study] = {}
        for scheme in schemes:
            rs = [m for k, m in zip(keys, res) if k == (study, scheme)]
            table[study][scheme] = summarise(rs)
    return table


def speedups(table, baseline='classical'):
    """Return {study: {metric: baseline / rls of the medians}} (inf: baseline never)."""
    out = {}
    for study, rows in table.items():
        if 'rls' not in rows or baseline not in rows:
            continue
        keys = ('settle_time', 'slip_estimate_settle_time') if study == 'abs' else (
            'settle_time',)
        out[study] = {key: (lambda c, r: float(c / r) if r > 0 else float('inf'))(
            rows[baseline][key]['median'], rows['rls'][key]['median']) for key in keys}
    return out


# -- generalisation ----------------------------------------------------------------------------
def generalisation(engine, seeds, hessian='full', dithers=('scaled', 'default')):
    """Run the default design on quadratic maps; return {dither: {'n=.. c=..': summary}}."""
    jobs = [(n, c, s, d, hessian) for d in dithers for n in GEN_DIMS for c in GEN_CURVATURES
            for s in seeds]
    res = run_jobs(engine, [(gen_text(*job), job[2], ()) for job in jobs], gen_metrics)
    out = {}
    for d in dithers:
        out[d] = {}
        for n in GEN_DIMS:
            for c in GEN_CURVATURES:
                rs = [m for j, m in zip(jobs, res) if j[:2] == (n, c) and j[3] == d]
                out[d][f'n={n} c={c:g}'] = summarise(rs)
    return out


# -- input-lag sensitivity -----------------------------------------------------------------------
LAGS = (0.0, 0.05, 0.1, 0.2)


def lag_sensitivity(engine, seeds, lags=LAGS):
    """Run config/dynamic_rls.yaml (plant tau 0.1 s) with input_lag in ``lags``."""
    text = _text(scheme_path('dynamic', 'rls'))
    jobs = [(text, s, (f'estimator.input_lags={[lag]}',)) for lag in lags for s in seeds]
    res = run_jobs(engine, jobs)
    out = {}
    for lag in lags:
        rs = [m for j, m in zip(jobs, res) if j[2] == (f'estimator.input_lags={[lag]}',)]
        out[f'input_lag={lag:g}'] = summarise(rs)
    return out


# -- classical tuning ---------------------------------------------------------------------------
def tune_classical(engine, seeds, studies=STUDIES, abs_criterion='slip_estimate_settle_time',
                   grid=None):
    """
    Grid search of classical ES (M = 2/a) per study; print and return the best.

    Criterion: the median settle_time (ABS: ``abs_criterion``, by default the slip
    estimate's settle time, the paper's claim and the one config/abs_classical.yaml was
    tuned on; the wheel's slip_settle_time is mostly the stop time); ties: final_error.
    """
    best = {}
    for study in studies:
        base = _text(scheme_path(study, 'paper-classical'))
        sc = load_scenario(base, text=True)
        n = len(sc.params('controller').get('theta0', [0.0]))
        combos = list(itertools.product(*(grid or CLASSICAL_GRID).values()))
        jobs, keys = [], []
        for combo in combos:
            g, a, w, wh, wl = combo
            freqs = [w * (1.0 + 0.37 * i) for i in range(n)]
            ov = (f'controller.gain={[CLASSICAL_BASE_GAIN[study] * g] * n}',
                  f'/**.dither_amplitude={[a] * n}', f'/**.dither_frequency={freqs}',
                  'estimator.demod_amplitude=[]', 'estimator.demod_frequency=[]',
                  f'estimator.highpass_frequency={wh}', f'estimator.lowpass_frequency={wl}')
            for s in seeds:
                jobs.append((base, s, ov))
                keys.append(combo)
        res = run_jobs(engine, jobs)
        crit = abs_criterion if study == 'abs' else 'settle_time'
        scored = []
        for combo in combos:
            rs = [m for k, m in zip(keys, res) if k == combo]
            med = float(np.median([m[crit] for m in rs]))
            fe = float(np.median([m['final_error'] for m in rs]))
            scored.append((med, fe, combo))
        scored.sort(key=lambda x: (x[0], x[1]))
        best[study] = scored[0]
        print(f'{study:8s} best classical: {crit} median {scored[0][0]:.2f} s, final_error '
              f'{scored[0][1]:.4f}, (gain_scale, a, w, wh, wl) = {scored[0][2]} '
              f'(k = {CLASSICAL_BASE_GAIN[study] * scored[0][2][0]:g})', flush=True)
    return best


# -- output -----------------------------------------------------------------------------------
def _num(v, key):
    if np.isnan(v):
        return '-'
    if np.isinf(v):
        return 'never' if key in TIME_KEYS else 'inf'
    if key in ('y_loss', 'slip_in_band'):
        return f'{100.0 * v:.3g} %'
    if key in TIME_KEYS:
        return f'{v:.2f}'
    if key == 'distance_ratio':
        return f'{v:.4g}'
    return f'{v:.3g}' if key != 'final_error' else f'{v:.2g}'


def fmt(s, key):
    """Return the 'median / worst' text of a metric summary."""
    if key not in s:
        return '-'
    return f"{_num(s[key]['median'], key)} / {_num(s[key]['worst'], key)}"


def _ratio(v):
    return 'inf (classical never)' if np.isinf(v) else f'{v:.1f}x'


def study_rows(table):
    """Return (header, rows) of the study table: one row per study and scheme."""
    header = ['study', 'scheme', 'settle_time s', 'final_error', 'y_loss',
              'distance_ratio', 'slip_estimate_settle s', 'slip_settle s', 'slip_in_band']
    rows = []
    for study, schemes in table.items():
        for scheme, s in schemes.items():
            rows.append([study, scheme] + [fmt(s, k) for k in (
                'settle_time', 'final_error', 'y_loss', 'distance_ratio',
                'slip_estimate_settle_time', 'slip_settle_time', 'slip_in_band')])
    return header, rows


def gen_rows(gen):
    """Return (header, rows) of the generalisation table."""
    header = ['N', 'c', 'dither', 'settle s', 'final_error', 'y_loss']
    rows = []
    for dither, cases in gen.items():
        for case, s in cases.items():
            n, c = (part.split('=')[1] for part in case.split())
            a = gen_amplitude(float(c), dither)
            rows.append([n, c, f'{dither} {a:g}', fmt(s, 'settle_time'),
                         fmt(s, 'final_error'), fmt(s, 'y_loss')])
    return header, rows


def speedup_lines(table):
    """Return the speed-up lines (classical / rls and newton / rls of the median)."""
    lines = []
    for baseline in ('classical', 'newton'):
        for study, ratios in speedups(table, baseline).items():
            text = ', '.join(f'{k} {_ratio(v).replace("classical", baseline)}'
                             for k, v in ratios.items())
            lines.append(f'{study}: {baseline} / rls median {text}')
    return lines


def main(argv=None):
    """Run the command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--seeds', type=int, default=20, help='noise seeds 1..N (default 20)')
    ap.add_argument('--json', default='', help='write all summaries to this JSON file')
    ap.add_argument('--markdown', default='', help='write the tables as Markdown to this file')
    ap.add_argument('--studies', nargs='*', default=list(STUDIES), choices=STUDIES)
    ap.add_argument('--schemes', nargs='*', default=list(SCHEMES), choices=SCHEMES)
    ap.add_argument('--processes', type=int, default=2, help='worker processes (default 2)')
    ap.add_argument('--engine', default='local', choices=('local', 'ray'),
                    help='where the runs go: local processes (default) or a Ray cluster')
    ap.add_argument('--address', default=None, help='Ray cluster address (--engine ray)')
    ap.add_argument('--tune-classical', action='store_true',
                    help='grid search of the classical scheme instead of the study')
    ap.add_argument('--abs-criterion', default='slip_estimate_settle_time',
                    choices=('slip_settle_time', 'slip_estimate_settle_time'),
                    help='ABS criterion of --tune-classical (default '
                    'slip_estimate_settle_time)')
    ap.add_argument('--wide-grid', action='store_true',
                    help='--tune-classical on WIDE_CLASSICAL_GRID (w 30-60 rad/s, wh 6-12)')
    ap.add_argument('--generalisation', action='store_true',
                    help='also run the quadratic-map sweep (dims 1..5, curvature 1..1000)')
    ap.add_argument('--gen-seeds', type=int, default=10,
                    help='seeds 0..N-1 of the generalisation sweep (default 10)')
    ap.add_argument('--hessian', default='full', choices=('full', 'diagonal'),
                    help='curvature terms of the estimator in the sweep (default full)')
    ap.add_argument('--rls-set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='override of the rls scheme only (e.g. estimator.lag_test=true)')
    ap.add_argument('--lag-sensitivity', action='store_true',
                    help='also run the dynamic study with input_lag 0, 0.05, 0.1, 0.2 s')
    args = ap.parse_args(argv)
    seeds = list(range(1, args.seeds + 1))
    t0 = time.time()
    engine = make_engine(args.engine, args.processes, args.address)
    try:
        if args.tune_classical:
            tune_classical(engine, seeds, args.studies, args.abs_criterion,
                           WIDE_CLASSICAL_GRID if args.wide_grid else None)
            print(f'({time.time() - t0:.1f} s)')
            return 0
        table = study_table(engine, seeds, args.studies, args.schemes, args.rls_set)
        t_study, cpu_study = time.time() - t0, CPU_SECONDS[0]
        gen = {}
        if args.generalisation:
            gen = generalisation(engine, list(range(args.gen_seeds)), args.hessian)
        t_gen, cpu_gen = time.time() - t0 - t_study, CPU_SECONDS[0] - cpu_study
        lags = lag_sensitivity(engine, seeds) if args.lag_sensitivity else {}
    finally:
        engine.close()
    header, rows = study_rows(table)
    print(f'Monte Carlo, offline, seeds 1..{len(seeds)}, median / worst '
          f'({t_study:.1f} s wall on {args.processes} processes, {cpu_study:.1f} s CPU)')
    print(text_table(header, rows))
    lines = speedup_lines(table)
    print('\n'.join(['Speed-up:'] + lines))
    md = [markdown_table(header, rows), '', 'Speed-up: ' + '; '.join(lines)]
    if gen:
        gheader, grows = gen_rows(gen)
        title = (f'Generalisation: default design on y = {GEN_Y_STAR:g} - sum c (u - u*)^2 / 2, '
                 f'u* in [-1, 1], theta0 = u* +- {GEN_OFFSET}, sigma {GEN_SIGMA}, '
                 f'{GEN_DURATION:g} s, hessian {args.hessian}, seeds 0..{args.gen_seeds - 1}, '
                 f'settle: every component within +-{GEN_TOL} '
                 f'({t_gen:.1f} s wall, {cpu_gen:.1f} s CPU)')
        print('\n' + title)
        print(text_table(gheader, grows))
        md += ['', title, '', markdown_table(gheader, grows)]
    if lags:
        lheader = ['dynamic rls', 'settle_time s', 'final_error', 'y_loss']
        lrows = [[case] + [fmt(s, k) for k in KEYS] for case, s in lags.items()]
        title = f'Input-lag sensitivity (plant tau 0.1 s), seeds 1..{len(seeds)}'
        print('\n' + title)
        print(text_table(lheader, lrows))
        md += ['', title, '', markdown_table(lheader, lrows)]
    if args.markdown:
        with open(args.markdown, 'w', encoding='utf-8') as f:
            f.write('\n'.join(md) + '\n')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            seconds = {'study': t_study, 'sweep': t_gen, 'study_cpu': cpu_study,
                       'sweep_cpu': cpu_gen}
            json.dump({'seeds': seeds, 'studies': table, 'speedup': speedups(table),
                       'generalisation': gen, 'input_lag': lags, 'seconds': seconds},
                      f, indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
