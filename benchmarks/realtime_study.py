#!/usr/bin/env python3
"""
Real time against lockstep, side by side, for every shipped study.

For every study (``config/<study>_<scheme>.yaml``), scheme, rate and seed it runs

* lockstep at sample time 1/rate, offline (:func:`rlses_ros.core.simulator.simulate`, equal
  to the lockstep node processes bit for bit: ``test/test_nodes.py``, ``node_study.py``);
* lockstep the same, with the dither starting at a seeded random phase (a real-time loop
  cannot start it exactly at the plant's first step; this shows how much that matters);
* real time at ``rate`` through the node processes (``rlses run --realtime``, recorded),

and prints per study, scheme and rate: settle time (median / worst), final error, y_loss,
the ABS distance ratio, how many real-time runs diverged (final error above 10x the worst
lockstep one and above 25 % of |theta*|, or an ABS stop 25 % longer than the worst lockstep
one), the target (scalar and vector maps: real-time
settle median <= 1.5 x the lockstep median + one dither period), and what every node
reported in real time: achieved rate, jitter (std of its step interval), CPU (% of a core)
and the estimator's lag from the paired controller sample to y.

``--link-delays`` adds the across-machines study: the plant in another network namespace
behind a link with that one-way delay (jitter half of it, :mod:`rlses_ros.tools.netns`;
root), with the estimator's ``input_delay`` 0 and equal to the link delay, so the table
shows which delay the real-time loop tolerates, and what ``input_delay`` buys.

    .venv/bin/python benchmarks/realtime_study.py [--studies scalar vector dynamic abs]
        [--schemes rls classical] [--seeds 10 | 1-10 | 1,4,7] [--rates 50 100 200]
        [--duration S] [--link-delays 2 5 10 20 50] [--link-studies scalar] [--link-rate 100]
        [--out runs/realtime_study] [--fresh]

Every run is appended to ``OUT/results.jsonl`` as it finishes; a rerun with the same OUT
skips the runs already there (``--fresh`` starts over), so a long study can be resumed or
extended (more seeds, another rate).  ``OUT/summary.md`` is the table for the README.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import compute_metrics  # noqa: E402,I100
from rlses_ros.core.dither import Dither  # noqa: E402
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.core.simulator import build_run, simulate  # noqa: E402
from rlses_ros.records.arrays import run_data  # noqa: E402
from rlses_ros.records.reader import read_run  # noqa: E402
from rlses_ros.tools.run import run_scenario  # noqa: E402

STUDIES = ('scalar', 'vector', 'dynamic', 'abs')
TARGET_STUDIES = ('scalar', 'vector')
SCHEMES = ('rls', 'classical')
METRICS = ('settle_time', 'final_error', 'y_loss', 'distance_ratio')
NODE_KEYS = ('achieved_rate_hz', 'step_interval_std_ms', 'cpu_percent', 'sample_lag_mean_ms')


def parse_seeds(text):
    """'10' -> 1..10, '3-7' -> 3..7, '1,4,9' -> those."""
    if ',' in text:
        return [int(s) for s in text.split(',')]
    if '-' in text:
        first, last = text.split('-')
        return list(range(int(first), int(last) + 1))
    return list(range(1, int(text) + 1))


def scenario_of(study, scheme, rate, mode):
    """Return the study's scenario at ``rate`` (lockstep: sample time 1/rate)."""
    scenario = load_scenario(os.path.join(ROOT, 'config', f'{study}_{scheme}.yaml'))
    key = '/**.rate' if mode == 'realtime' else '/**.sample_time'
    return scenario.with_overrides([f'{key}={rate if mode == "realtime" else 1.0 / rate!r}'])


def dither_period(scenario):
    """Return one period (s) of the slowest dither component of the controller."""
    _, params = build_run(scenario)
    p = params['controller']
    dither = Dither(len(p['theta0']), p['dither_amplitude'] or None,
                    p['dither_frequency'] or None, p['dither_phase'] or None)
    return 2 * math.pi / float(np.min(dither.frequency))


def node_stats(record):
    """Return {node: {key: value}} of the last /diagnostics of every ES node."""
    topic = record.find_topic('/diagnostics')
    out = {}
    for msg in record.messages.get(topic, []) if topic else []:
        for status in msg.status:
            node = status.name.split(':')[0]
            values = {kv.key: kv.value for kv in status.values}
            kept = {k: float(values[k]) for k in NODE_KEYS if k in values}
            if kept:
                out[node] = kept
    return out


def metrics_row(data):
    """Return the metrics of a run that the study reports."""
    m = compute_metrics(data)
    return {k: m.get(k) for k in METRICS}


def lockstep_run(study, scheme, rate, seed, duration, random_phase=False):
    """
    One lockstep run (offline); ``random_phase``: the dither starts at a seeded random phase.

    A real-time loop cannot start its dither exactly at the plant's first step; the
    lockstep runs with a random phase show how much a scheme depends on that phase.
    """
    scenario = scenario_of(study, scheme, rate, 'lockstep')
    if random_phase:
        n = len(build_run(scenario)[1]['controller']['theta0'])
        phase = np.random.default_rng(1000 + seed).uniform(0.0, 2 * math.pi, n)
        scenario = scenario.with_overrides([('controller', 'dither_phase', phase.tolist())])
    data = simulate(scenario, seed=seed, duration=duration)
    return metrics_row(data)


def realtime_run(study, scheme, rate, seed, duration, out, link=None, input_delay=0.0):
    """One real-time run through the node processes (``link``: the plant behind it)."""
    scenario = scenario_of(study, scheme, rate, 'realtime')
    if input_delay:
        scenario = scenario.with_overrides([f'estimator.input_delay={input_delay!r}'])
    t0 = time.monotonic()
    if link is None:
        result = run_scenario(scenario, out, seed, duration, realtime=True, progress=False)
        exit_codes = result.exit_codes
    else:
        path = os.path.join(os.path.dirname(out), os.path.basename(out) + '.yaml')
        with open(path, 'w', encoding='utf-8') as f:
            f.write(scenario.text)
        sets = [arg for node, param, value in scenario.overrides
                for arg in ('--set', f'{node}.{param}={json.dumps(value)}')]
        argv = link.prefix('b') + [
            sys.executable, '-m', 'rlses_ros.tools.netns', 'run', path, '--plant-netns',
            link.namespaces['a'], '--realtime', '-o', out, '--seed', str(seed)] + sets + (
            ['--duration', str(duration)] if duration else [])
        done = subprocess.run(argv, capture_output=True, text=True, timeout=3600)
        if done.returncode != 0:
            raise RuntimeError(f'split run failed: {done.stderr[-2000:]}')
        exit_codes = json.loads(done.stdout.strip().splitlines()[-1])['exit_codes']
    record = read_run(out)
    row = metrics_row(run_data(record))
    row.update(nodes=node_stats(record), wall_s=round(time.monotonic() - t0, 1),
               exit_codes=exit_codes)
    return row


def _num(value):
    return math.inf if value is None else float(value)


def _median(values):
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def summarize(rows, periods):
    """Group the rows by (study, scheme, rate, link, input delay); return table entries."""
    groups = {}
    for row in rows:
        key = (row['study'], row['scheme'], row['rate'], row.get('link_ms'),
               row.get('input_delay', 0.0))
        groups.setdefault(key, {'lockstep': [], 'lockstep_phase': [], 'realtime': []})[
            row['mode']].append(row)
    table = []
    for (study, scheme, rate, link_ms, delay), runs in sorted(
            groups.items(), key=lambda kv: tuple(str(x) for x in kv[0])):
        lock = [r for r in rows if r['mode'] == 'lockstep' and
                (r['study'], r['scheme'], r['rate']) == (study, scheme, rate)]
        phased = [r for r in rows if r['mode'] == 'lockstep_phase' and
                  (r['study'], r['scheme'], r['rate']) == (study, scheme, rate)]
        real = runs['realtime']
        if not real:
            continue
        entry = {'study': study, 'scheme': scheme, 'rate': rate, 'link_ms': link_ms,
                 'input_delay': delay, 'seeds': len(real)}
        for mode, group in (('lockstep', lock), ('lockstep_phase', phased), ('realtime', real)):
            for key in METRICS:
                values = [_num(r[key]) for r in group if key in r and (
                    r[key] is not None or key == 'settle_time')]
                if values:
                    entry[f'{mode}_{key}'] = (float(np.median(values)), float(np.max(values)))
        worst = max((_num(r['final_error']) for r in lock if r['final_error'] is not None),
                    default=math.inf)
        star = periods[(study, scheme)][1]
        worst_ratio = max((_num(r.get('distance_ratio')) for r in lock
                           if r.get('distance_ratio') is not None), default=math.inf)
        entry['diverged'] = sum(
            not math.isfinite(_num(r['final_error'])) or (
                _num(r['final_error']) > 10 * worst and _num(r['final_error']) > 0.25 * star)
            or (r.get('distance_ratio') is not None and
                _num(r['distance_ratio']) > 1.25 * worst_ratio)
            for r in real)
        if study in TARGET_STUDIES and 'lockstep_settle_time' in entry:
            bound = 1.5 * entry['lockstep_settle_time'][0] + periods[(study, scheme)][0]
            entry['target_s'] = bound
            entry['target_met'] = entry['realtime_settle_time'][0] <= bound
        for node in ('plant', 'estimator', 'controller'):
            for key in NODE_KEYS:
                value = _median([r['nodes'].get(node, {}).get(key) for r in real])
                if value is not None:
                    entry[f'{node}_{key}'] = value
        table.append(entry)
    return table


def _g(value):
    return '-' if value is None else 'never' if not math.isfinite(value) else f'{value:.3g}'


def _s(pair):
    return '-' if pair is None else f'{_g(pair[0])} / {_g(pair[1])}'


def _all(values):
    return '/'.join(_g(v) for v in values)


def markdown(table):
    """Return the summary table as Markdown (medians / worst)."""
    head = ('| study | scheme | Hz | link | settle lockstep | settle lockstep, random phase | '
            'settle real time | target | final error lockstep / real time | '
            'y_loss % lockstep / real time | ABS ratio lockstep / real time | diverged | '
            'achieved Hz p/e/c | jitter ms p/e/c | CPU % p/e/c | lag ms |')
    lines = [head, '|' + '|'.join(['---'] * (head.count('|') - 1)) + '|']
    for e in table:
        link = '-' if e['link_ms'] is None else f"{e['link_ms']:g} ms" + (
            f", input_delay {e['input_delay'] * 1e3:g} ms" if e['input_delay'] else '')
        target = '-' if 'target_s' not in e else (
            f"{e['target_s']:.3g} s {'met' if e['target_met'] else 'NOT met'}")
        fe = [e.get(f'{m}_final_error') for m in ('lockstep', 'realtime')]
        yl = [e.get(f'{m}_y_loss') for m in ('lockstep', 'realtime')]
        ratios = [e.get(f'{m}_distance_ratio') for m in ('lockstep', 'realtime')]
        nodes = [[e.get(f'{n}_{k}') for n in ('plant', 'estimator', 'controller')]
                 for k in ('achieved_rate_hz', 'step_interval_std_ms', 'cpu_percent')]
        lines.append(
            f"| {e['study']} | {e['scheme']} | {e['rate']:g} | {link} | "
            f"{_s(e.get('lockstep_settle_time'))} | {_s(e.get('lockstep_phase_settle_time'))} | "
            f"{_s(e.get('realtime_settle_time'))} | {target} | {_all([f and f[0] for f in fe])} | "
            f'{_all([y and 100 * y[0] for y in yl])} | {_all([r and r[0] for r in ratios])} | '
            f"{e['diverged']}/{e['seeds']} | "
            f'{_all(nodes[0])} | {_all(nodes[1])} | {_all(nodes[2])} | '
            f"{_all([e.get('estimator_sample_lag_mean_ms')])} |")
    return '\n'.join(lines)


def main(argv=None):
    """Run the study (resuming OUT/results.jsonl); print and write the summary."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--studies', nargs='+', default=list(STUDIES), choices=STUDIES)
    ap.add_argument('--schemes', nargs='+', default=list(SCHEMES), choices=SCHEMES)
    ap.add_argument('--seeds', default='10', help="'N' (1..N), 'A-B' or 'A,B,...'")
    ap.add_argument('--rates', nargs='+', type=float, default=[50.0, 100.0, 200.0])
    ap.add_argument('--duration', type=float, help='s per run (default: the scenario)')
    ap.add_argument('--link-delays', nargs='*', type=float, default=[],
                    help='one-way link delays (ms) of the across-machines study (root)')
    ap.add_argument('--link-studies', nargs='+', default=['scalar'], choices=STUDIES)
    ap.add_argument('--link-rate', type=float, default=100.0)
    ap.add_argument('--out', default=os.path.join('runs', 'realtime_study'))
    ap.add_argument('--fresh', action='store_true', help='discard earlier results in OUT')
    ap.add_argument('--report', action='store_true',
                    help='run nothing: the table of every run in OUT/results.jsonl')
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    results = os.path.join(args.out, 'results.jsonl')
    if args.fresh and os.path.exists(results):
        os.remove(results)
    rows = []
    if os.path.exists(results):
        with open(results, encoding='utf-8') as f:
            rows = [json.loads(line) for line in f if line.strip()]
    done = {tuple(r['key']) for r in rows}
    seeds = parse_seeds(args.seeds)
    linked = args.link_studies if args.link_delays else []
    if args.report:                   # every run there is, as it is
        args.studies = sorted({r['study'] for r in rows})
        args.schemes = sorted({r['scheme'] for r in rows})
        seeds, args.rates, args.link_delays, linked = sorted({r['seed'] for r in rows}), [], [], []
    periods = {}
    for study in set(args.studies) | set(linked):
        for scheme in args.schemes:
            scenario = scenario_of(study, scheme, 100.0, 'realtime')
            star = float(np.linalg.norm(simulate(scenario_of(study, scheme, 100.0, 'lockstep'),
                                                 duration=0.05).theta_star))
            periods[(study, scheme)] = (dither_period(scenario), star)

    def record(key, row):
        row['key'] = list(key)
        rows.append(row)
        with open(results, 'a', encoding='utf-8') as f:
            f.write(json.dumps(row) + '\n')

    plan = [(study, scheme, rate, seed) for study in args.studies for scheme in args.schemes
            for rate in args.rates for seed in seeds]
    link_plan = [(study, scheme, args.link_rate, seed, delay, comp)
                 for delay in args.link_delays for comp in (False, True)
                 for study in args.link_studies for scheme in args.schemes for seed in seeds]
    t_start = time.monotonic()
    for study, scheme, rate, seed in plan + [p[:4] for p in link_plan]:
        for mode in ('lockstep', 'lockstep_phase'):
            key = (mode, study, scheme, rate, seed, args.duration)
            if key not in done:
                record(key, dict(mode=mode, study=study, scheme=scheme, rate=rate, seed=seed,
                                 **lockstep_run(study, scheme, rate, seed, args.duration,
                                                mode == 'lockstep_phase')))
                done.add(key)
    for study, scheme, rate, seed in plan:
        key = ('realtime', study, scheme, rate, seed, args.duration)
        if key in done:
            continue
        out = os.path.join(args.out, f'{study}_{scheme}_{rate:g}hz_{seed}.mcap')
        row = realtime_run(study, scheme, rate, seed, args.duration, out)
        record(key, dict(mode='realtime', study=study, scheme=scheme, rate=rate, seed=seed,
                         **row))
        print(f'[{time.monotonic() - t_start:6.0f} s] {study} {scheme} {rate:g} Hz seed {seed}: '
              f"settle {row['settle_time']}, final error {row['final_error']}", flush=True)
    if link_plan:
        from rlses_ros.tools.netns import Link
        for delay in args.link_delays:
            with Link(delay_ms=delay, jitter_ms=delay / 2, seed=1) as link:
                for study, scheme, rate, seed, d, comp in link_plan:
                    input_delay = delay / 1e3 if comp else 0.0
                    key = ('realtime', study, scheme, rate, seed, args.duration, d, comp)
                    if d != delay or key in done:
                        continue
                    out = os.path.abspath(os.path.join(
                        args.out, f'link{d:g}ms{"_comp" if comp else ""}_{study}_{scheme}_'
                        f'{seed}.mcap'))
                    row = realtime_run(study, scheme, rate, seed, args.duration, out, link,
                                       input_delay)
                    record(key, dict(mode='realtime', study=study, scheme=scheme, rate=rate,
                                     seed=seed, link_ms=d, input_delay=input_delay, **row))
                    print(f'[{time.monotonic() - t_start:6.0f} s] link {d:g} ms '
                          f'input_delay {input_delay:g}: {study} {scheme} seed {seed}: '
                          f"settle {row['settle_time']}, final error {row['final_error']}",
                          flush=True)
    wanted = {(s, c) for s in list(args.studies) + list(linked) for c in args.schemes}
    table = summarize([r for r in rows if (r['study'], r['scheme']) in wanted and
                       r['seed'] in seeds], periods)
    text = markdown(table)
    print(text)
    with open(os.path.join(args.out, 'summary.md'), 'w', encoding='utf-8') as f:
        f.write(text + '\n')
    with open(os.path.join(args.out, 'summary.json'), 'w', encoding='utf-8') as f:
        json.dump(table, f, indent=2)
    missed = [e for e in table if e.get('target_met') is False or e['diverged']]
    print(f"targets: {'all met' if not missed else f'{len(missed)} rows miss'} "
          f'({len(table)} rows; machine: {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
