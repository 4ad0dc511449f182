"""
Many offline runs in one loop: the lockstep sequence of the simulator on a batch axis.

:func:`simulate_batch` gives, for every run, what :func:`~rlses_ros.core.simulator.simulate`
gives (the same :class:`~rlses_ros.core.rundata.RunData`, equal to the last bit on the
machines measured, tested to 1e-12), or the exception that run raised.  Runs with the same
sample time and dimension share one loop over the steps; inside it every component (plant,
estimator, controller) of runs of one layout (equal ``batch_key()``) is one core object
stacked along a leading axis (:mod:`rlses_ros.core.stacking`), so each step costs a few
numpy calls for the whole batch instead of a few per run.  A core without ``stack`` (a
plug-in plant, a map that takes no batch) runs row by row inside the same loop;
:func:`row_by_row` says which components of a scenario do.  The loop
is the simulator's, step for step:

1. theta_k = theta_hat_k + S(t_k) (controller), y_k and the truth of step k (plant);
2. the plant advances to t_{k+1} unless step k is the run's last (its duration, or the
   plant is done); the estimator turns (y_k, theta_k, S_k) into h_k;
3. theta_hat_{k+1} = theta_hat_k + T k h_k.

A run's arrays end at its own last step; rows that have ended go on being computed (their
values are never read) until every run of the loop has ended.  If a loop raises, its runs
are simulated one by one, so that the error is that of the run that causes it.  A run whose
estimator pairs y with an earlier controller sample (``input_delay`` > 0) is simulated by
itself (the loop pairs y_k with theta_k only).
"""

import numpy as np

from .dither import DitherSample
from .registry import build
from .rundata import RunData
from .simulator import build_run, simulate
from .stacking import batch_key
from .timebase import ns_to_time, step_ns

__all__ = ['simulate_batch', 'row_by_row', 'BATCH_MAX']

#: runs per loop at most (larger batches are split; per-step work grows with the batch)
BATCH_MAX = 256


class _Run:
    """One run, built: its parameters, cores and length."""

    def __init__(self, scenario, seed, duration):
        self.scenario, self.seed, self.duration = scenario, seed, duration
        self.kinds, self.params = build_run(scenario, seed, duration)
        self.plant = build(self.kinds['plant'], self.params['plant'])
        self.estimator = build(self.kinds['estimator'], self.params['estimator'])
        self.controller = build('es_controller', self.params['controller'])
        pp = self.params['plant']
        self.dt = pp['sample_time']
        self.dt_ns = step_ns(self.dt)
        self.steps = int(round(pp['duration'] / self.dt)) if pp['duration'] > 0 else 0
        if self.steps <= 0:
            raise ValueError('duration: must be > 0 for an offline run')
        self.n = self.controller.n
        self.fields = tuple(self.plant.state_fields)
        self.info = self.plant.info()


class _Parts:
    """The cores of B runs as parts: (rows, core, stacked?), one part per layout."""

    def __init__(self, cores, strict=False):
        groups = {}
        for i, core in enumerate(cores):
            key = batch_key(core)
            if key is None and strict and hasattr(type(core), 'stack'):
                raise TypeError(f'{type(core).__name__}: cannot be stacked (strict batch)')
            groups.setdefault(('row', i) if key is None else ('key', key), []).append(i)
        self.parts = []
        for rows in groups.values():
            if len(rows) == 1:
                self.parts.append((_rows(np.array(rows), False), cores[rows[0]], False))
            else:
                core = type(cores[rows[0]]).stack([cores[i] for i in rows])
                self.parts.append((_rows(np.array(rows), True), core, True))


def _rows(part_rows, stacked):
    """Return the index of a part's rows: a slice for a run of rows, the row of a single."""
    if not stacked:
        return int(part_rows[0])
    if np.array_equal(part_rows, np.arange(part_rows[0], part_rows[0] + len(part_rows))):
        return slice(int(part_rows[0]), int(part_rows[0]) + len(part_rows))
    return part_rows


def _controller_output(parts, t, theta, theta_hat, unit, amplitude, k):
    for rows, core, stacked in parts.parts:
        th, sample = core.output(t)
        theta[k, rows], theta_hat[k, rows] = th, core.theta_hat
        unit[rows], amplitude[rows] = sample.unit, sample.amplitude


def _measure(parts, t, theta, y, truth, k):
    for p, (rows, core, stacked) in enumerate(parts.parts):
        yy, tr = core.measure(t, theta[rows])
        y[k, rows] = yy
        store = truth[p]
        for key in store:
            store[key][k] = tr[key]


def _done(parts, out):
    for rows, core, stacked in parts.parts:
        out[rows] = core.done
    return out


def _advance(parts, t, theta, dt):
    for rows, core, stacked in parts.parts:
        core.advance(t, theta[rows], dt)


def _estimate(parts, t, y, theta, unit, amplitude, grad, k):
    for rows, core, stacked in parts.parts:
        grad[k, rows] = core.update(t, y[rows], theta[rows],
                                    DitherSample(unit[rows], amplitude[rows]))


def _control(parts, grad):
    for rows, core, stacked in parts.parts:
        core.update(grad[rows])


def _loop(runs, strict=False):
    """Simulate runs of one sample time and dimension in one loop; return their RunData."""
    first = runs[0]
    B, n, dt, dt_ns = len(runs), first.n, first.dt, first.dt_ns
    steps = np.array([r.steps for r in runs])
    K = int(steps.max())
    plants = _Parts([r.plant for r in runs], strict)
    estimators = _Parts([r.estimator for r in runs], strict)
    controllers = _Parts([r.controller for r in runs], strict)
    t_rec = np.full(K, np.nan)
    y = np.full((K, B), np.nan)
    theta, theta_hat, grad = (np.full((K, B, n), np.nan) for _ in range(3))
    truth = [{key: np.full((K,) + ((core.batch,) if stacked else ()), np.nan)
              for key in ('y_true',) + tuple(core.state_fields)}
             for rows, core, stacked in plants.parts]
    unit, amplitude = np.zeros((B, n)), np.zeros((B, n))
    done = np.zeros(B, dtype=bool)
    ended = np.zeros(B, dtype=bool)
    last = steps.copy()
    for k in range(K):
        t = ns_to_time(k * dt_ns)
        t_rec[k] = t
        _controller_output(controllers, t, theta, theta_hat, unit, amplitude, k)
        _measure(plants, t, theta[k], y, truth, k)
        final = (k == steps - 1) | _done(plants, done)
        new = final & ~ended
        last[new] = k + 1
        ended |= new
        if not ended.all():
            _advance(plants, t, theta[k], dt)                  # state t_k -> t_{k+1}
        _estimate(estimators, t, y[k], theta[k], unit, amplitude, grad, k)
        if ended.all():
            break
        _control(controllers, grad[k])                         # theta_hat_{k+1}
    return _assemble(runs, plants, t_rec, y, theta, theta_hat, grad, truth, last)


def _assemble(runs, plants, t_rec, y, theta, theta_hat, grad, truth, last):
    where = {}
    for p, (rows, _, stacked) in enumerate(plants.parts):
        for j, row in enumerate(np.arange(len(runs))[rows] if stacked else [rows]):
            where[int(row)] = (p, j if stacked else None)
    out = []
    for i, run in enumerate(runs):
        cut = slice(0, int(last[i]))
        p, j = where[i]
        store = truth[p]
        column = (lambda a: a[cut]) if j is None else (lambda a: a[cut, j])
        out.append(RunData(
            t=t_rec[cut].copy(), y=y[cut, i].copy(), y_true=column(store['y_true']).copy(),
            theta=theta[cut, i].copy(), theta_hat=theta_hat[cut, i].copy(),
            gradient=grad[cut, i].copy(),
            plant={key: column(store[key]).copy() for key in run.fields},
            plant_info=run.info,
            run_info={'mode': 'offline', 'kinds': run.kinds, 'parameters': run.params,
                      'seed': run.params['plant']['seed']},
            names=[f'theta_{m}' for m in range(run.n)],
            stamps=np.arange(int(last[i]), dtype=np.int64) * run.dt_ns))
    return out


def row_by_row(scenario, seed=1, duration=1.0):
    """
    Return the components of a scenario's runs that a batch runs row by row (sorted names).

    'plant', 'estimator' or 'controller' where the core built for the scenario has no
    stacked form (no ``stack``, or ``batch_key()`` None); () when every core stacks.
    """
    run = _Run(scenario, seed, duration)
    cores = {'plant': run.plant, 'estimator': run.estimator, 'controller': run.controller}
    return tuple(sorted(name for name, core in cores.items() if batch_key(core) is None))


def simulate_batch(items, batch_max=BATCH_MAX, strict=False):
    """
    Simulate every ``(scenario, seed, duration)`` of ``items``; return RunData or Exception.

    ``scenario`` is a Scenario (overrides applied) or a path; the order of the results is
    that of ``items``.  ``strict``: raise instead of running a loop run by run, or a core
    of a class that can stack row by row (the tests use it to see that the shipped
    scenarios really batch; a class without ``stack`` still runs row by row).
    """
    out = [None] * len(items)
    built = {}
    for i, (scenario, seed, duration) in enumerate(items):
        try:
            run = _Run(scenario, seed, duration)
        except Exception as exc:   # noqa: BLE001 (each run reports its own failure)
            out[i] = exc
            continue
        if run.params['estimator'].get('input_delay', 0.0):
            out[i] = _single(run)                       # (pairs with an earlier sample)
            continue
        built.setdefault((run.dt_ns, run.n), []).append((i, run))
    for members in built.values():
        for start in range(0, len(members), batch_max):
            part = members[start:start + batch_max]
            try:
                with np.errstate(all='ignore'):
                    results = _loop([run for _, run in part], strict)
            except Exception:   # noqa: BLE001 (find the run that fails: one by one)
                if strict:
                    raise
                results = [_single(run) for _, run in part]
            for (i, _), result in zip(part, results):
                out[i] = result
    return out


def _single(run):
    try:
        with np.errstate(all='ignore'):
            return simulate(run.scenario, run.seed, run.duration)
    except Exception as exc:   # noqa: BLE001
        return exc
