"""
The true gradient of a run's map at theta_hat, for the estimator panel of ``rlses plot``.

The plant is rebuilt from the run's recorded parameters through the registry (the plant
plug-in's builder; nothing here imports :mod:`plant_sim_nodes`), and its
``steady_output(t, u)`` (the map the loop climbs: y = h(u) at rest) is differentiated by
central differences at every step's theta_hat.  That is what the estimators estimate: the
gradient at the centre of the dither.  A plant without ``steady_output``, or a run without
recorded plant parameters, gives None.  For a plant whose map changes along the run with its
state (an ABS road change), the rebuilt plant knows only the map it starts with.
"""

from typing import Any, Optional

import numpy as np
from rlses_ros.core.errors import RlsesError
from rlses_ros.core.registry import executable

__all__ = ['true_gradient']


def _plant(arrays: Any) -> Any:
    """Return the run's plant model rebuilt from its parameters, or None."""
    params = arrays.params.get('plant') if hasattr(arrays, 'params') else None
    kind = arrays.plant_info.get('executable') or (arrays.run_info.get('kinds') or {}).get(
        'plant')
    if not kind or not isinstance(params, dict):
        return None
    try:
        exe = executable(kind, 'plant')
        resolved = exe.resolve({k: v for k, v in params.items() if k in exe.names})
        return exe.build(resolved)
    except (RlsesError, ValueError, TypeError, KeyError):
        return None


def true_gradient(arrays: Any) -> Optional[np.ndarray]:
    """
    Return dh/dtheta at theta_hat for every step, shape (K, N), or None if unknown.

    Central differences with step 1e-6 (1 + |theta_hat_i|) per component.
    """
    plant = _plant(arrays)
    if plant is None or plant.steady_output(0.0, np.asarray(arrays.theta_hat[0])) is None:
        return None
    t, points = np.asarray(arrays.t, dtype=float), np.asarray(arrays.theta_hat, dtype=float)
    if t.size and arrays.run_info.get('mode') == 'realtime':
        t = t - t[0]                        # the map's time counts from the first step
    out = np.full(points.shape, np.nan)
    for k, (tk, u) in enumerate(zip(t, points)):
        if not np.all(np.isfinite(u)):
            continue
        for i in range(u.size):
            h = 1e-6 * (1.0 + abs(u[i]))
            up, down = u.copy(), u.copy()
            up[i] += h
            down[i] -= h
            out[k, i] = (plant.steady_output(tk, up) - plant.steady_output(tk, down)) / (2 * h)
    return out
