#!/usr/bin/env python3
"""
How long tuning the example's gain takes, and how accurate it is (your own system).

Usage::

    .venv/bin/python benchmarks/own_system_study.py [--runs 5] [--starts 3 25]
        [--duration 40] [--out runs/own_system_study] [--json out.json]
    .venv/bin/python benchmarks/own_system_study.py --offline [--delays 0 20 60 120 240]

Real processes (default): for every start kd and run, the example node
(``examples/mass_spring_pid.py``) starts with that kd and ``rlses run
config/tune_parameters.yaml`` tunes it in real time, each run in its own ROS domain.  From
each record: ``settle`` (wall-clock s from the first y until theta_hat enters +-5 % of the
certified kd* and stays there to the end; None if it is outside at the end), the final
theta_hat, ``rms_excess`` (the example's exact RMS tracking error at that final kd over the
optimal one, minus 1: what the tuned gain costs against the best gain), and the run's
wall time.  Medians and worst cases per start.

``--offline``: the same estimator and controller cores, built from the scenario, against the
example's model in one process, with the loop's sample time and an extra delay (ms) between
theta and the plant: how much delay the scenario's design tolerates; y is paired with the
theta of ``input_delay`` s before it, as the estimator does.  (Not the node processes: a
replica of their sampling, for the delay sweep only.)
"""

import argparse
import importlib.util
import json
import os
import random
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.core.registry import build, executable  # noqa: E402,I100
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.records.arrays import run_data  # noqa: E402
from rlses_ros.records.reader import read_run  # noqa: E402
from rlses_ros.tools.procs import find_executable, NodeGroup, ros_env  # noqa: E402

SCENARIO = os.path.join(ROOT, 'config', 'tune_parameters.yaml')
EXAMPLE = os.path.join(ROOT, 'examples', 'mass_spring_pid.py')
BAND = 0.05


def _model():
    spec = importlib.util.spec_from_file_location(
        'mass_spring', os.path.join(ROOT, 'examples', 'mass_spring.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MS = _model()
PHYSICS = {k: v for k, v in MS.DEFAULTS.items() if k != 'kd'}
KD_STAR, RMS_STAR = MS.optimum(**PHYSICS)


def settle(t, kd):
    """Return the first time from which kd stays within +-BAND of kd* (None if not at end)."""
    inside = np.abs(kd - KD_STAR) <= BAND * KD_STAR
    if not inside.size or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])


def rms_excess(kd):
    """Return RMS(kd) / RMS(kd*) - 1 of the example's exact periodic steady state."""
    return MS.periodic_rms(**{k: PHYSICS[k] for k in ('mass', 'damping', 'stiffness',
                                                      'amplitude', 'half_period')},
                           kp=PHYSICS['kp'], ki=PHYSICS['ki'], kd=kd) / RMS_STAR - 1.0


def one_run(start, duration, out, index):
    """Run the example and ``rlses run`` once; return the row of the table."""
    domain = random.randint(100, 199)
    log_dir = os.path.join(out, f'logs_{start:g}_{index}')
    env = ros_env(domain_id=domain, log_dir=log_dir)
    record = os.path.join(out, f'tune_{start:g}_{index}.mcap')
    t0 = time.monotonic()
    with NodeGroup(env=env, log_dir=log_dir) as group:
        group.start('mass_spring_pid', [sys.executable, EXAMPLE, '--ros-args', '-p',
                                        f'kd:={float(start)!r}'])
        run = subprocess.run(
            find_executable('rlses') + ['run', SCENARIO, '-o', record, '--quiet', '--json',
                                        '--duration', str(duration), '--domain-id',
                                        str(domain), '--set', f'/**.theta0=[{start}]'],
            env=env, capture_output=True, text=True, timeout=duration * 3 + 120)
    wall = time.monotonic() - t0
    if run.returncode != 0:
        return {'start': start, 'error': run.stderr.strip().splitlines()[-1:]}
    data = run_data(read_run(record))
    kd = data.theta_hat[:, 0]
    keep = np.isfinite(kd)
    t, kd = data.t[keep] - data.t[keep][0], kd[keep]
    return {'start': start, 'settle': settle(t, kd), 'final_kd': float(kd[-1]),
            'final_error': float(kd[-1] - KD_STAR), 'rms_excess': rms_excess(kd[-1]),
            'wall_s': wall, 'record': record}


def offline(start, delay_ms, duration):
    """Run the scenario's cores against the model with an extra delay; return the row."""
    scenario = load_scenario(SCENARIO)
    kinds = {'estimator': scenario.run_config()['estimator'], 'controller': 'es_controller'}
    cores = {}
    for node, kind in kinds.items():
        p = executable(kind).resolve(dict(scenario.params(node), theta0=[float(start)]), node)
        p['sample_time'] = 1.0 / p['rate']
        cores[node] = build(kind, p)
    estimator, controller = cores['estimator'], cores['controller']
    dt = controller.sample_time
    loop = MS.MassSpringPID(**PHYSICS, kd=float(start))
    per_step = int(round(dt / loop.step))
    delay = int(round(delay_ms / 1000.0 / dt))
    pairing = int(round(scenario.params('estimator').get('input_delay', 0.0) / dt))
    queue, sent, ts, kds = [], [], [], []
    for k in range(int(round(duration / dt))):
        t = k * dt
        theta, dither = controller.output(t)
        queue.append(theta[0])
        sent.append((t, theta, dither))
        if len(queue) > delay:
            kd = queue.pop(0)
            if MS.stable(*(PHYSICS[n] for n in ('mass', 'damping', 'stiffness')),
                         PHYSICS['kp'], PHYSICS['ki'], kd):
                loop.set_gains(PHYSICS['kp'], PHYSICS['ki'], kd)
        for _ in range(per_step):
            loop.advance()
        if loop.ready and k >= pairing:  # y of the period just simulated, with theta_k-m
            controller.update(estimator.update(*sent[k - pairing][:1], -loop.rms(),
                                               *sent[k - pairing][1:]))
        ts.append(t)
        kds.append(controller.theta_hat[0])
    t, kd = np.array(ts), np.array(kds)
    return {'start': start, 'delay_ms': delay_ms, 'settle': settle(t, kd),
            'final_kd': float(kd[-1]), 'final_error': float(kd[-1] - KD_STAR),
            'rms_excess': rms_excess(kd[-1])}


def _fmt(value, spec='.3f'):
    if value is None or not np.isfinite(value):
        return format('-', '>' + spec.split('.')[0]) if spec[0].isdigit() else '-'
    return format(value, spec)


def main(argv=None):
    """Run the study; print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=5)
    ap.add_argument('--starts', type=float, nargs='*', default=[3.0, 25.0])
    ap.add_argument('--duration', type=float, default=40.0)
    ap.add_argument('--offline', action='store_true')
    ap.add_argument('--delays', type=float, nargs='*', default=[0, 20, 60, 120, 240])
    ap.add_argument('--out', default=os.path.join('runs', 'own_system_study'))
    ap.add_argument('--json', default=None)
    args = ap.parse_args(argv)
    print(f'kd* = {KD_STAR:.4f} (RMS {RMS_STAR:.6f} m); band +-{BAND:.0%} = '
          f'+-{BAND * KD_STAR:.3f}')
    rows = []
    if args.offline:
        print('start  delay_ms  settle_s  final_kd  final_error  rms_excess')
        for start in args.starts:
            for delay in args.delays:
                row = offline(start, delay, args.duration)
                rows.append(row)
                print(f"{start:5g}  {delay:8g}  {_fmt(row['settle'], '8.2f')}  "
                      f"{row['final_kd']:8.3f}  {row['final_error']:+11.3f}  "
                      f"{row['rms_excess']:10.2e}")
    else:
        os.makedirs(args.out, exist_ok=True)
        print('start  run  settle_s  final_kd  final_error  rms_excess  wall_s')
        for start in args.starts:
            for index in range(args.runs):
                row = one_run(start, args.duration, args.out, index)
                rows.append(row)
                if 'error' in row:
                    print(f'{start:5g}  {index:3d}  error: {row["error"]}')
                    continue
                print(f"{start:5g}  {index:3d}  {_fmt(row['settle'], '8.2f')}  "
                      f"{row['final_kd']:8.3f}  {row['final_error']:+11.3f}  "
                      f"{row['rms_excess']:10.2e}  {row['wall_s']:6.1f}", flush=True)
            done = [r for r in rows if r['start'] == start and 'error' not in r]
            if done:
                settles = [r['settle'] for r in done]
                errors = [abs(r['final_error']) for r in done]
                print(f'start {start:g}: settled {sum(s is not None for s in settles)}/'
                      f'{len(done)}, settle median '
                      f'{_fmt(np.median([s if s is not None else np.inf for s in settles]))}'
                      f' s, |final error| median {np.median(errors):.3f} worst '
                      f'{max(errors):.3f}, rms_excess worst '
                      f'{max(r["rms_excess"] for r in done):.2e}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
