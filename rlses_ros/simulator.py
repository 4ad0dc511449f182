"""
Offline simulator: a whole scenario (plant + estimator + controller) without ROS.

It runs the lockstep sequence of the ROS nodes exactly (see docs/design.md): at step k the
controller applies theta_k = theta_hat_k + S(t_k); the plant measures y_k and then advances
to t_{k+1}; the estimator turns (y_k, theta_k) into the gradient estimate h_k; the
controller integrates theta_hat_{k+1} = theta_hat_k + T k h_k.  The same core objects are
built from the same parameter table as the nodes, so a ROS run and an offline run of one
scenario and seed agree to rounding (in practice: bit for bit).
"""

from dataclasses import dataclass, field

import numpy as np

from .factory import make_controller, make_estimator, make_plant, resolve_params
from .scenario import load_scenario, Scenario
from .timebase import ns_to_time, step_ns

__all__ = ['TimeResponse', 'simulate', 'build_run']


@dataclass
class TimeResponse:
    """Per-step record of a run (python-control ``TimeResponseData`` in spirit)."""

    t: np.ndarray
    y: np.ndarray
    y_true: np.ndarray
    theta: np.ndarray
    theta_hat: np.ndarray
    gradient: np.ndarray
    plant: dict
    info: dict
    params: dict = field(default_factory=dict)

    @property
    def plant_info(self):
        """Plant description (same as the ``plant_info`` topic of a ROS run)."""
        return self.info

    @property
    def theta_star(self):
        """Known maximiser (array) or None."""
        ts = self.info.get('theta_star')
        return None if ts is None else np.asarray(ts, dtype=float)

    @property
    def y_star(self):
        """Known maximum or None."""
        return self.info.get('y_star')


def build_run(scenario, seed=None, duration=None):
    """Resolve every node's parameters of ``scenario``; return (kinds, params)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    run = scenario.run_config()
    kinds = {'plant': run['plant'], 'estimator': run['estimator'],
             'controller': 'es_controller'}
    params = {}
    for node, kind in kinds.items():
        over = scenario.params(node)
        if node == 'plant':
            if seed is not None:
                over['seed'] = int(seed)
            if duration is not None:
                over['duration'] = float(duration)
        params[node] = resolve_params(kind, over, node)
    return kinds, params


def simulate(scenario, seed=None, duration=None, overrides=()):
    """Run ``scenario`` (path, text-loaded Scenario) offline; return a TimeResponse."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if overrides:
        scenario = scenario.with_overrides(overrides)
    kinds, params = build_run(scenario, seed, duration)
    plant = make_plant(kinds['plant'], params['plant'])
    estimator = make_estimator(kinds['estimator'], params['estimator'])
    controller = make_controller(params['controller'])
    pp = params['plant']
    dt = pp['sample_time']
    dt_ns = step_ns(dt)
    steps = int(round(pp['duration'] / dt)) if pp['duration'] > 0 else 0
    if steps <= 0:
        raise ValueError('duration: must be > 0 for an offline run')
    n = controller.n
    fields = ('y_true',) + tuple(plant.state_fields)
    rec = {k: np.full(steps, np.nan) for k in ('t', 'y') + fields}
    theta = np.full((steps, n), np.nan)
    theta_hat = np.full((steps, n), np.nan)
    grad = np.full((steps, n), np.nan)
    last = steps
    for k in range(steps):
        t = ns_to_time(k * dt_ns)
        th = controller.theta(t)                        # theta_k = theta_hat_k + S(t_k)
        theta[k], theta_hat[k] = th, controller.theta_hat
        y, truth = plant.measure(t, th)                 # y_k, plant truth at step k
        rec['t'][k], rec['y'][k] = t, y
        for key in fields:
            rec[key][k] = truth[key]
        final = k == steps - 1 or plant.done
        if not final:
            plant.advance(t, th, dt)                    # state t_k -> t_{k+1}
        grad[k] = estimator.update(t, y, th)            # h_k from (y_k, theta_k)
        if final:
            last = k + 1
            break
        controller.update(grad[k])                      # theta_hat_{k+1}
    cut = slice(0, last)
    return TimeResponse(
        t=rec['t'][cut], y=rec['y'][cut], y_true=rec['y_true'][cut], theta=theta[cut],
        theta_hat=theta_hat[cut], gradient=grad[cut],
        plant={k: rec[k][cut] for k in plant.state_fields}, info=plant.info(), params=params)
