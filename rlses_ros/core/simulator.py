"""
Offline simulator: a whole scenario (plant + estimator + controller) without ROS.

It runs the lockstep sequence of the ROS nodes exactly (see docs/design.md): at step k the
controller applies theta_k = theta_hat_k + S(t_k); the plant measures y_k and then advances
to t_{k+1}; the estimator turns (y_k, theta_k and the dither sample theta_k carries) into
its output h_k (with ``input_delay`` = m steps: y_k and the sample of step k - m, the estimate
held for k < m, :mod:`rlses_ros.core.pairing`); the controller integrates
theta_hat_{k+1} = theta_hat_k + T k h_k.  The core
objects are built by the registry from the same parameter tables as the nodes, so a ROS run
and an offline run of one scenario and seed agree to rounding (in practice: bit for bit).
"""

import collections

import numpy as np

from .errors import DimensionError, ParameterRangeError
from .limits import check_steps
from .pairing import delay_steps
from .registry import build, executable
from .rundata import RunData
from .scenario import check_names, load_scenario, RUN_SECTION, Scenario, ScenarioError
from .timebase import ns_to_time, step_ns

__all__ = ['simulate', 'build_run', 'build_cores']


def build_run(scenario, seed=None, duration=None):
    """
    Resolve every node's parameters of ``scenario``; return (kinds, params).

    Unknown parameter names (in node sections, ``/**`` or ``--set`` overrides) are errors
    naming the closest valid name, raised before anything is built; so is a run of more
    than :data:`~rlses_ros.core.limits.MAX_STEPS` steps.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    run = scenario.run_config()
    if scenario.own_system:
        raise ScenarioError(f"{RUN_SECTION}.plant: 'none' runs against your own system, which "
                            'has no offline model: start it with `rlses run` (real time)')
    kinds = {'plant': run['plant'], 'estimator': run['estimator'],
             'controller': 'es_controller'}
    roles = {'plant': 'plant', 'estimator': 'estimator', 'controller': 'controller'}
    execs = {node: executable(kind, roles[node]) for node, kind in kinds.items()}
    check_names(scenario, execs)
    params = {}
    for node, exe in execs.items():
        over = scenario.params(node)
        if node == 'plant':
            if seed is not None:
                over['seed'] = seed
            if duration is not None:
                over['duration'] = duration
        params[node] = exe.resolve(over, node)
    check_steps(params['plant']['duration'], params['plant']['sample_time'])
    _check_dither(kinds, params)
    return kinds, params


def _check_dither(kinds, params):
    """
    Raise if the estimator cannot use the controller's dither (say amplitude 0 for RLS).

    The dither is the controller's alone; an estimator learns it from the samples, so the
    scenario is checked here, before anything runs: one update of a fresh estimator with
    the controller's first sample.
    """
    controller = _build('controller', 'es_controller', params['controller'])
    theta, dither = controller.output(0.0)
    estimator = _build('estimator', kinds['estimator'], params['estimator'])
    try:
        estimator.update(0.0, 0.0, theta, dither)
    except ParameterRangeError as exc:
        raise ParameterRangeError(f'controller.{exc}') from None


def _delay_steps(params):
    """Return the estimator's input_delay in steps (lockstep); raise naming it."""
    try:
        return delay_steps(params['estimator']['input_delay'], params['plant']['sample_time'])
    except ParameterRangeError as exc:
        raise ParameterRangeError(f'estimator.{exc}') from None


def _build(node, kind, params):
    """Build a core object; an error names the node as the node processes do."""
    try:
        return build(kind, params)
    except ValueError as exc:
        text = str(exc)
        if text.startswith(f'{node}.'):
            raise
        raise type(exc)(f'{node}.{text}') from None


def build_cores(kinds, params):
    """
    Return (plant, estimator, controller) of a resolved run; errors name the node.

    The same checks as the nodes make at start (the plant's dimension against theta0), so
    that ``rlses run`` can refuse a scenario before it starts any process.
    """
    plant = _build('plant', kinds['plant'], params['plant'])
    estimator = _build('estimator', kinds['estimator'], params['estimator'])
    controller = _build('controller', 'es_controller', params['controller'])
    if controller.n != plant.dimension:
        raise DimensionError(f'plant.theta0: has {controller.n} entries: must have '
                             f'{plant.dimension} (the dimension of the map)')
    return plant, estimator, controller


def simulate(scenario, seed=None, duration=None, overrides=(), before_update=None):
    """
    Run ``scenario`` (a path or a Scenario) offline; return its :class:`RunData`.

    ``before_update(plant, estimator, t, y, theta, dither)``, if given, is called with each
    sample just before the estimator gets it (an oracle may change the estimator's state:
    benchmarks/curvature_oracle.py).
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if overrides:
        scenario = scenario.with_overrides(overrides)
    kinds, params = build_run(scenario, seed, duration)
    plant, estimator, controller = build_cores(kinds, params)
    pp = params['plant']
    dt = pp['sample_time']
    dt_ns = step_ns(dt)
    steps = int(round(pp['duration'] / dt)) if pp['duration'] > 0 else 0
    if steps <= 0:
        raise ParameterRangeError(f"plant.duration: {pp['duration']!r} is out of range: must "
                                  'be > 0 for an offline run (0 means endless)')
    n = controller.n
    fields = ('y_true',) + tuple(plant.state_fields)
    rec = {k: np.full(steps, np.nan) for k in ('t', 'y') + fields}
    theta = np.full((steps, n), np.nan)
    theta_hat = np.full((steps, n), np.nan)
    grad = np.full((steps, n), np.nan)
    estimate = np.full((steps, n), np.nan)
    last = steps
    delay = _delay_steps(params)
    applied = collections.deque(maxlen=delay + 1)       # (t, theta, dither) of recent steps
    for k in range(steps):
        t = ns_to_time(k * dt_ns)
        th, dither = controller.output(t)               # theta_k = theta_hat_k + S(t_k)
        theta[k], theta_hat[k] = th, controller.theta_hat
        applied.append((t, th, dither))
        y, truth = plant.measure(t, th)                 # y_k, plant truth at step k
        rec['t'][k], rec['y'][k] = t, y
        for key in fields:
            rec[key][k] = truth[key]
        final = k == steps - 1 or plant.done
        if not final:
            plant.advance(t, th, dt)                    # state t_k -> t_{k+1}
        if k >= delay:                                  # h_k from (y_k, theta_k-m, S_k-m)
            if before_update is not None:
                before_update(plant, estimator, applied[0][0], y, applied[0][1], applied[0][2])
            grad[k] = estimator.update(applied[0][0], y, applied[0][1], applied[0][2])
        else:
            grad[k] = estimator.output                  # no sample yet: held
        estimate[k] = estimator.gradient                # (the output may be a Newton step)
        if final:
            last = k + 1
            break
        controller.update(grad[k])                      # theta_hat_{k+1}
    cut = slice(0, last)
    return RunData(
        t=rec['t'][cut], y=rec['y'][cut], y_true=rec['y_true'][cut], theta=theta[cut],
        theta_hat=theta_hat[cut], gradient=grad[cut],
        plant={k: rec[k][cut] for k in plant.state_fields}, plant_info=plant.info(),
        run_info={'mode': 'offline', 'kinds': kinds, 'parameters': params,
                  'seed': pp['seed']},
        names=[f'theta_{i}' for i in range(n)],
        stamps=np.arange(last, dtype=np.int64) * dt_ns, gradient_estimate=estimate[cut])
