"""
``rlses demo`` (the paper's comparisons) and ``rlses simulate`` (one offline run).

The demo runs, for each study of the paper (scalar map, vector map, dynamic plant, ABS
wheel), the RLS-ES scenario and the classical-ES scenario of ``config/`` through the node
processes (``rlses run``, lockstep), records one MCAP per run, prints RLS against
classical side by side and writes one comparison figure per study.
"""

import argparse
import json
import os
import sys

import numpy as np

from rlses_ros.analysis.metrics import compute_metrics
from rlses_ros.core.braking import G, ideal_distance
from rlses_ros.core.errors import one_line, RlsesError
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate

__all__ = ['config_dir', 'demo_main', 'simulate_main', 'STUDIES']

#: (study, RLS scenario, classical scenario)
STUDIES = (('scalar', 'scalar_rls', 'scalar_classical'),
           ('vector', 'vector_rls', 'vector_classical'),
           ('dynamic', 'dynamic_rls', 'dynamic_classical'),
           ('abs', 'abs_rls', 'abs_classical'))


def config_dir():
    """Return the scenario folder: the source tree's ``config/`` or the installed share."""
    here = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__)))), 'config')
    if os.path.isdir(here):
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory('rlses_ros'), 'config')
    except Exception:   # noqa: BLE001 (no ament index: fall back to the prefix layout)
        return os.path.join(sys.prefix, 'share', 'rlses_ros', 'config')


def _fmt(value, unit=''):
    if value is None:
        return 'never'
    if isinstance(value, float):
        return f'{value:.4g}{unit}'
    return str(value)


def _row(metrics, abs_run):
    if abs_run:
        return [_fmt(metrics.get('stop_distance'), ' m'), _fmt(metrics.get('distance_ratio')),
                _fmt(metrics.get('slip_estimate_settle_time'), ' s'),
                _fmt(metrics.get('stop_time'), ' s')]
    loss = metrics.get('y_loss')
    return [_fmt(metrics.get('settle_time'), ' s'), _fmt(metrics.get('final_error')),
            'n/a' if loss is None else f'{100 * loss:.3f} %']


def format_table(results):
    """Side-by-side table: one line per study, RLS then classical."""
    lines = []
    head = f"{'study':8} {'scheme':10} "
    static = head + f"{'settle(2%)':>12} {'final_err':>11} {'y_loss':>10}"
    absh = head + f"{'stop_dist':>12} {'dist/ideal':>11} {'slip_est(5%)':>12} {'stop_time':>10}"
    for study, rows in results:
        abs_run = study == 'abs'
        lines.append(absh if abs_run else static)
        for scheme, metrics in rows:
            cells = _row(metrics, abs_run)
            widths = (12, 11, 12, 10) if abs_run else (12, 11, 10)
            lines.append(f'{study:8} {scheme:10} ' + ' '.join(
                f'{c:>{w}}' for c, w in zip(cells, widths)))
        if abs_run and rows:
            ideal = rows[0][1].get('ideal_distance')
            if ideal:
                lines.append(f'{"":8} ideal stopping distance (v0^2-v_stop^2)/(2 g mu_max) = '
                             f'{ideal:.2f} m')
        speedup = _speedup(rows, 'slip_estimate_settle_time' if abs_run else 'settle_time')
        if speedup:
            lines.append(f'{"":8} {speedup}')
    lines.append('slip_est(5%): theta_hat (the slip reference, the paper\'s "slip ratio '
                 'estimation") within +-5 % of lambda* until the stop.  One seed per run; '
                 'the 20-seed medians: benchmarks/monte_carlo.py (make demo prints them).')
    return '\n'.join(lines)


def _speedup(rows, key):
    """'classical / RLS = ...x' of ``key`` for a study's (RLS, classical) rows, or ''."""
    values = {scheme: metrics.get(key) for scheme, metrics in rows}
    rls, classical = values.get('RLS'), values.get('classical')
    if not rls:
        return ''
    if classical is None:
        return f'{key}: classical never, RLS {rls:.3g} s'
    return f'{key}: classical / RLS = {classical / rls:.2f}x'


def _ideal(info):
    try:
        return ideal_distance(info['v0'], info['v_stop'], info['mu_max'], info.get('g', G))
    except (KeyError, TypeError):
        return None


def demo_main(argv=None):
    """``rlses demo [--out DIR] [--offline] [--seed N] [--studies ...]``."""
    ap = argparse.ArgumentParser(prog='rlses demo', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', default='runs/demo', help='folder for records and figures')
    ap.add_argument('--offline', action='store_true', help='offline simulator, no ROS')
    ap.add_argument('--seed', type=int, default=None, help='noise seed (default: scenario)')
    ap.add_argument('--studies', nargs='*', default=[s[0] for s in STUDIES],
                    metavar='STUDY', help='studies to run (default: all of '
                    f'{[s[0] for s in STUDIES]})')
    ap.add_argument('--config', default=None, help='scenario folder (default: config/)')
    args = ap.parse_args(argv)
    cfg = args.config or config_dir()
    os.makedirs(args.out, exist_ok=True)
    results, figures, records = [], [], []
    for study, rls_name, classical_name in STUDIES:
        if study not in args.studies:
            continue
        rows, paths = [], []
        for scheme, name in (('RLS', rls_name), ('classical', classical_name)):
            scenario = load_scenario(os.path.join(cfg, name + '.yaml'))
            print(f'--- {study}: {scheme} ({name}.yaml)', file=sys.stderr, flush=True)
            if args.offline:
                run = simulate(scenario, seed=args.seed)
                metrics = compute_metrics(run)
                info = run.plant_info
            else:
                from .run import run_scenario
                path = os.path.join(args.out, name + '.mcap')
                res = run_scenario(scenario, path, seed=args.seed, progress=sys.stderr.isatty())
                from rlses_ros.records.arrays import run_data
                from rlses_ros.records.reader import read_run
                arrays = run_data(read_run(path))
                metrics = compute_metrics(arrays)
                info = arrays.plant_info
                paths.append(path)
                records.append(path)
                print(f'    {res.steps} steps in {res.wall_time:.1f} s '
                      f'({res.steps / res.wall_time:.0f} steps/s) -> {path}', file=sys.stderr)
            metrics['ideal_distance'] = _ideal(info)
            rows.append((scheme, metrics))
        results.append((study, rows))
        if paths:
            from rlses_ros.analysis.plot import plot_main
            fig = os.path.join(args.out, f'{study}_comparison.png')
            if plot_main(paths + ['-o', fig]) in (0, None):
                figures.append(fig)
    print(format_table(results))
    if records:
        print('\nrecords:  ' + '\n          '.join(records))
    if figures:
        print('figures:  ' + '\n          '.join(figures))
    return 0


def simulate_main(argv=None):
    """``rlses simulate SCENARIO.yaml [--seed N] [--duration S] [--set ...] [--json]``."""
    ap = argparse.ArgumentParser(prog='rlses simulate',
                                 description='Run a scenario in the offline simulator.')
    ap.add_argument('scenario', help='scenario YAML file (ROS 2 parameter-file format)')
    ap.add_argument('--seed', type=int, help='noise seed of the plant')
    ap.add_argument('--duration', type=float, help='simulated seconds')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='override a parameter (VALUE is YAML), e.g. plant.u_star=[0.5,-1]')
    ap.add_argument('--json', action='store_true', help='print the metrics as JSON')
    args = ap.parse_args(argv)
    try:
        run = simulate(args.scenario, args.seed, args.duration, args.set)
    except (RlsesError, OSError) as exc:
        print(f'rlses simulate: error: {one_line(exc)}', file=sys.stderr)
        return 2
    metrics = compute_metrics(run)
    metrics['theta_hat_final'] = np.asarray(run.theta_hat[-1]).tolist()
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        for k, v in metrics.items():
            print(f'{k}: {v}')
    return 0
