r"""
Run metrics (README, "Records"), as pure functions of per-step arrays (numpy only).

The same functions serve ``rlses report`` and the offline simulator (both give a
:class:`~rlses_ros.core.rundata.RunData`).  Conventions:

* Times ``t`` are the step times in s; rows are steps.  Rows with a NaN in the signal a
  metric uses are left out (a step that a topic did not record).
* Tolerance bands are relative per component: :math:`|x_i - x^*_i| \le tol\,|x^*_i|`;
  for a component with :math:`x^*_i = 0` the band is :math:`\pm tol` (absolute).
* A settle time is the first step time from which the signal stays in its band up to the
  last step considered; ``None`` if it is outside at that last step (never settles).
* ``iae`` integrates the zero-order-held error over each step interval (left rectangle
  rule): :math:`\sum_k \sum_i |\hat\theta_{k,i} - \theta^*_i| (t_{k+1} - t_k)`; the last
  step has no interval and adds nothing.
* The optimum may move (SPEC section 11): where the plant records it per step
  (``plant_state`` fields ``theta_star_<i>`` and ``y_star``; ABS: ``lambda_star`` and
  ``mu_max``) every metric compares with the optimum of that step, :math:`\theta^*(t_k)`
  (:func:`optimum_track`); a plant that does not change gives the same numbers as its
  constant optimum.  The tracking metrics of SPEC section 8b: :func:`resettle_time`,
  :func:`time_in_band`, :func:`tracking_rmse`, :func:`max_excursion`.
* Without a known optimum (your own system) :func:`path_metrics` says where theta_hat went
  and what y did: y is what ES maximises (``y_from_topic``: sign * scale * your field), so
  a positive ``y_improvement`` is better.
"""

from typing import Any, Dict, Optional, Sequence

import numpy as np
from rlses_ros.core.braking import G, ideal_distance

from .abs_metrics import (abs_metrics, distance_ratio, IN_BAND_FROM, is_abs, slip_in_band,
                          slip_settle_time, SLIP_TOL, stop_distance, stop_time)
from .bands import inside as _inside, rows as _rows, settle as _settle

__all__ = [
    'G', 'IN_BAND_FROM', 'PATH_POINTS', 'SETTLE_TOL', 'SLIP_TOL', 'Y_LOSS_FRACTION',
    'Y_START_FRACTION', 'compute_metrics', 'distance_ratio', 'final_error', 'iae',
    'ideal_distance', 'is_abs', 'max_excursion', 'optimum_track', 'path_metrics',
    'resettle_time', 'settle_time', 'slip_in_band', 'slip_settle_time', 'stop_distance',
    'stop_time', 'time_in_band', 'tracking_rmse', 'y_loss',
]

#: relative band of ``settle_time``
SETTLE_TOL = 0.02
#: trailing fraction of the run that ``y_loss`` averages over
Y_LOSS_FRACTION = 0.25
#: leading fraction of the run that ``y_initial`` averages over (no known optimum)
Y_START_FRACTION = 0.1
#: segments of the ``path`` of a run without a known optimum
PATH_POINTS = 10


def settle_time(t: Sequence[float], theta_hat: Any, theta_star: Any,
                tol: float = SETTLE_TOL) -> Optional[float]:
    """
    Return the first time after which every component of theta_hat stays within tol.

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    theta_hat : array (K,) or (K, N)
        Estimate per step.
    theta_star : float or array (N,)
        Optimum.
    tol : float
        Relative band per component (0.02 = +-2 %).

    Returns
    -------
    float or None
        Settle time in s, None if the estimate is outside the band at the last step.

    """
    t, x, star = _rows(t, theta_hat, theta_star)
    return _settle(t, _inside(x, star, tol))


def final_error(theta_hat: Any, theta_star: Any) -> Optional[float]:
    """
    Return the Euclidean norm of theta_hat - theta_star at the last recorded step.

    Parameters
    ----------
    theta_hat : array (K,) or (K, N)
        Estimate per step.
    theta_star : float, array (N,) or array (K, N)
        Optimum (constant, or per step).

    Returns
    -------
    float or None
        ``||theta_hat_K - theta_star_K||``, None without a recorded step.

    """
    x = np.asarray(theta_hat, dtype=float)
    _, x, star = _rows(np.zeros(x.shape[0]), x, theta_star)
    if x.shape[0] == 0:
        return None
    return float(np.linalg.norm(x[-1] - (star[-1] if star.ndim == 2 else star)))


def y_loss(t: Sequence[float], y_true: Any, y_star: float,
           fraction: float = Y_LOSS_FRACTION) -> Optional[float]:
    """
    Return the mean relative shortfall (y_star - y_true)/|y_star| over the end of the run.

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    y_true : array (K,)
        Noise-free output per step.
    y_star : float or array (K,)
        Optimal output (non-zero), constant or per step.
    fraction : float
        Trailing fraction of the run's duration averaged over (steps with
        ``t >= t_end - fraction (t_end - t_0)``).

    Returns
    -------
    float or None
        The mean, None without steps or with ``y_star == 0``.

    """
    t, y, star = _rows(t, y_true, y_star)
    star = star[:, 0] if star.ndim == 2 else star
    if t.size == 0 or np.any(star == 0.0):
        return None
    window = t >= t[-1] - fraction * (t[-1] - t[0])
    star = star[window] if np.ndim(star) else star
    return float(np.mean((star - y[window, 0]) / np.abs(star)))


def iae(t: Sequence[float], theta_hat: Any, theta_star: Any) -> Optional[float]:
    """
    Return the integral of the absolute estimation error, summed over components.

    The error is held over each step interval (left rectangle rule, see the module notes).

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    theta_hat : array (K,) or (K, N)
        Estimate per step.
    theta_star : float or array (N,)
        Optimum.

    Returns
    -------
    float or None
        IAE in (units of theta) * s, None without steps.

    """
    t, x, star = _rows(t, theta_hat, theta_star)
    if t.size == 0:
        return None
    error = np.sum(np.abs(x - star), axis=1)
    return float(np.sum(error[:-1] * np.diff(t)))


def _finite(value: float) -> Optional[float]:
    return float(value) if np.isfinite(value) else None


def path_metrics(t: Sequence[float], theta_hat: Any, y: Any, points: int = PATH_POINTS,
                 start: float = Y_START_FRACTION,
                 end: float = Y_LOSS_FRACTION) -> Dict[str, Any]:
    """
    Return what a run without a known optimum did: the path of theta_hat and y.

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    theta_hat : array (K, N)
        Estimate per step.
    y : array (K,)
        Measured output per step (what ES maximises).
    points : int
        Segments of equal duration of the ``path``.
    start, end : float
        Leading / trailing fractions of the run's duration averaged for ``y_initial`` /
        ``y_final`` (``end`` as for :func:`y_loss`).

    Returns
    -------
    dict
        ``theta_hat_initial``, ``theta_hat_final`` (first and last recorded step),
        ``y_initial``, ``y_final`` (means over the first ``start`` and the last ``end`` of
        the run), ``y_improvement`` = y_final - y_initial, ``y_improvement_relative`` (over
        abs(y_initial)), and ``path``: per segment its start time and the means of
        theta_hat and y (None where a segment has no step).

    """
    t_th, x = _rows(t, theta_hat)
    t_y, yy = _rows(t, y)
    out: Dict[str, Any] = {'theta_hat_initial': None, 'theta_hat_final': None,
                           'y_initial': None, 'y_final': None, 'y_improvement': None,
                           'y_improvement_relative': None, 'path': []}
    if t_th.size:
        out['theta_hat_initial'] = x[0].tolist()
        out['theta_hat_final'] = x[-1].tolist()
    if t_y.size:
        span = t_y[-1] - t_y[0]
        first = float(np.mean(yy[t_y <= t_y[0] + start * span, 0]))
        last = float(np.mean(yy[t_y >= t_y[-1] - end * span, 0]))
        out.update(y_initial=first, y_final=last, y_improvement=last - first,
                   y_improvement_relative=(last - first) / abs(first) if first else None)
    times = np.concatenate([t_th, t_y])
    if times.size:
        edges = np.linspace(times.min(), times.max(), points + 1)
        for i in range(points):
            upper = (t_th <= edges[i + 1]) if i == points - 1 else (t_th < edges[i + 1])
            in_th = (t_th >= edges[i]) & upper
            upper = (t_y <= edges[i + 1]) if i == points - 1 else (t_y < edges[i + 1])
            in_y = (t_y >= edges[i]) & upper
            out['path'].append({
                't': float(edges[i] - edges[0]),
                'theta_hat': [_finite(v) for v in x[in_th].mean(axis=0)] if in_th.any()
                else None,
                'y': _finite(yy[in_y, 0].mean()) if in_y.any() else None})
    return out


# -- tracking (SPEC section 8b) -----------------------------------------------------------------
def _window(t: np.ndarray, start: Optional[float]) -> np.ndarray:
    return np.ones(t.shape, dtype=bool) if start is None else t >= start


def resettle_time(t: Sequence[float], theta_hat: Any, theta_star: Any,
                  tol: float = SETTLE_TOL) -> Optional[float]:
    """
    Return the time from the last change of theta*(t) until theta_hat stays in its band.

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    theta_hat : array (K,) or (K, N)
        Estimate per step.
    theta_star : array (K, N)
        The optimum of every step.
    tol : float
        Relative band per component.

    Returns
    -------
    float or None
        Seconds from the last step at which theta* changed to the first step from which
        every component stays within the band to the end; None if theta* never changes or
        the estimate is outside at the end.  (An optimum that moves to the end, a ramp or a
        sine, has its last change at the last step: 0 if inside there, else None.)

    """
    t, x, star = _rows(t, theta_hat, theta_star)
    if star.ndim != 2 or t.size < 2:
        return None
    changed = np.flatnonzero(np.any(star[1:] != star[:-1], axis=1)) + 1
    if changed.size == 0:
        return None
    last = changed[-1]
    settled = _settle(t[last:], _inside(x[last:], star[last:], tol))
    return None if settled is None else settled - float(t[last])


def time_in_band(t: Sequence[float], theta_hat: Any, theta_star: Any, tol: float = SETTLE_TOL,
                 start: Optional[float] = None) -> Optional[float]:
    """
    Return the share of steps (from ``start`` s) with theta_hat within tol of theta*(t).

    Parameters
    ----------
    t, theta_hat : arrays (K,), (K, N)
        Step times and estimates.
    theta_star : array (N,) or (K, N)
        Optimum, constant or per step.
    tol : float
        Relative band per component.
    start : float, optional
        First step time counted (default: every step).

    Returns
    -------
    float or None
        Fraction in [0, 1], None without steps.

    """
    t, x, star = _rows(t, theta_hat, theta_star)
    inside = _inside(x, star, tol)[_window(t, start)]
    return float(np.mean(inside)) if inside.size else None


def tracking_rmse(t: Sequence[float], theta_hat: Any, theta_star: Any,
                  start: Optional[float] = None) -> Optional[float]:
    """
    Return the RMS over steps (from ``start`` s) of ||theta_hat - theta*(t)||.

    Parameters
    ----------
    t, theta_hat : arrays (K,), (K, N)
        Step times and estimates.
    theta_star : array (N,) or (K, N)
        Optimum, constant or per step.
    start : float, optional
        First step time counted (default: every step).

    Returns
    -------
    float or None
        In units of theta, None without steps.

    """
    t, x, star = _rows(t, theta_hat, theta_star)
    sq = np.sum((x - star) ** 2, axis=1)[_window(t, start)]
    return float(np.sqrt(np.mean(sq))) if sq.size else None


def max_excursion(t: Sequence[float], theta_hat: Any, theta_star: Any,
                  tol: float = SETTLE_TOL) -> Optional[float]:
    """
    Return the largest ||theta_hat - theta*(t)|| after the first settle.

    The first settle is the first step with every component within its band (a run started
    at the optimum settles at its first step, so a start-up kick counts).

    Parameters
    ----------
    t, theta_hat : arrays (K,), (K, N)
        Step times and estimates.
    theta_star : array (N,) or (K, N)
        Optimum, constant or per step.
    tol : float
        Relative band per component.

    Returns
    -------
    float or None
        In units of theta, None if theta_hat never enters the band.

    """
    t, x, star = _rows(t, theta_hat, theta_star)
    inside = np.flatnonzero(_inside(x, star, tol))
    if inside.size == 0:
        return None
    first = inside[0]
    star = star[first:] if star.ndim == 2 else star
    return float(np.max(np.linalg.norm(x[first:] - star, axis=1)))


# -- all metrics of a run ---------------------------------------------------------------------
def optimum_track(arrays: Any) -> Optional[np.ndarray]:
    """
    Return theta*(t_k) of every step (K, N), or None where the optimum is unknown.

    From the plant's per-step fields (``theta_star_<i>``; ABS: ``lambda_star``), else the
    constant ``plant_info['theta_star']`` repeated.
    """
    plant, n, k = arrays.plant, np.shape(arrays.theta_hat)[1], len(arrays.t)
    names = [f'theta_star_{i}' for i in range(n)]
    if names and all(name in plant for name in names):
        return np.column_stack([np.asarray(plant[name], dtype=float) for name in names])
    if n == 1 and 'lambda_star' in plant:
        return np.asarray(plant['lambda_star'], dtype=float)[:, None]
    star = arrays.plant_info.get('theta_star')
    if star is None:
        return None
    return np.tile(np.asarray(star, dtype=float), (k, 1))


def _y_star_track(arrays: Any) -> Any:
    """Return y*(t_k) per step (plant field ``y_star``; ABS ``mu_max``) or the constant."""
    for name in ('y_star', 'mu_max'):
        if name in arrays.plant:
            return np.asarray(arrays.plant[name], dtype=float)
    return arrays.plant_info.get('y_star')


def compute_metrics(arrays: Any) -> Dict[str, Any]:
    """
    Return every metric that applies to a run, picked by plant kind.

    Parameters
    ----------
    arrays : RunData or similar
        Needs attributes ``t``, ``theta_hat`` (K, N), ``y_true``, ``plant`` (dict of
        arrays) and ``plant_info`` (dict with ``theta_star``, ``y_star``; ABS also
        ``v0``, ``v_stop``, ``mu_max``, ``lambda_star``).

    Returns
    -------
    dict
        ``steps``, ``duration``, ``settle_time``, ``final_error``, ``y_loss``, ``iae``
        and the tracking metrics ``resettle_time``, ``time_in_band``, ``tracking_rmse``,
        ``max_excursion`` (None where the optimum is unknown), against theta*(t) of every
        step (:func:`optimum_track`); for ABS runs also ``stop_time``, ``stop_distance``,
        ``distance_ratio``, ``slip_settle_time``, ``slip_estimate_settle_time`` and
        ``slip_in_band``, and where the optimum is unknown the keys of :func:`path_metrics`.

    """
    t = np.asarray(arrays.t, dtype=float)
    star = optimum_track(arrays) if np.size(arrays.theta_hat) else None
    known = star is not None and np.size(arrays.theta_hat) > 0
    y_star = _y_star_track(arrays)
    metrics: Dict[str, Any] = {
        'steps': int(t.size),
        'duration': float(t[-1] - t[0]) if t.size else 0.0,
        'settle_time': settle_time(t, arrays.theta_hat, star) if known else None,
        'final_error': final_error(arrays.theta_hat, star) if known else None,
        'y_loss': y_loss(t, arrays.y_true, y_star) if y_star is not None else None,
        'iae': iae(t, arrays.theta_hat, star) if known else None,
        'resettle_time': resettle_time(t, arrays.theta_hat, star) if known else None,
        'time_in_band': time_in_band(t, arrays.theta_hat, star) if known else None,
        'tracking_rmse': tracking_rmse(t, arrays.theta_hat, star) if known else None,
        'max_excursion': max_excursion(t, arrays.theta_hat, star) if known else None,
    }
    if is_abs(arrays):
        metrics.update(abs_metrics(arrays, t, star))
    elif star is None and np.size(arrays.theta_hat):
        y = getattr(arrays, 'y', None)
        metrics.update(path_metrics(t, arrays.theta_hat, arrays.y_true if y is None else y))
    return metrics
