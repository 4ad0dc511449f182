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
* Without a known optimum (your own system) :func:`path_metrics` says where theta_hat went
  and what y did: y is what ES maximises (``y_from_topic``: sign * scale * your field), so
  a positive ``y_improvement`` is better.
"""

from typing import Any, Dict, Optional, Sequence

import numpy as np
from rlses_ros.core.braking import G, ideal_distance

__all__ = [
    'G', 'SETTLE_TOL', 'SLIP_TOL', 'Y_LOSS_FRACTION', 'Y_START_FRACTION', 'PATH_POINTS',
    'compute_metrics', 'distance_ratio', 'final_error', 'iae', 'ideal_distance', 'is_abs',
    'path_metrics', 'settle_time', 'slip_in_band', 'slip_settle_time', 'stop_distance',
    'stop_time', 'y_loss', 'IN_BAND_FROM',
]

#: relative band of ``settle_time``
SETTLE_TOL = 0.02
#: relative band of ``slip_settle_time``
SLIP_TOL = 0.05
#: trailing fraction of the run that ``y_loss`` averages over
Y_LOSS_FRACTION = 0.25
#: start (s) of the window of ``slip_in_band`` (the approach to lambda* is left out)
IN_BAND_FROM = 1.5
#: leading fraction of the run that ``y_initial`` averages over (no known optimum)
Y_START_FRACTION = 0.1
#: segments of the ``path`` of a run without a known optimum
PATH_POINTS = 10


def _rows(t: Sequence[float], x: Any) -> tuple:
    """Return ``(t, x)`` as float arrays, x 2-D (K, N), without rows holding a NaN."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[0] != t.shape[0]:
        raise ValueError(f'x: has {x.shape[0]} rows: must have one per time ({t.shape[0]})')
    keep = np.all(np.isfinite(x), axis=1) & np.isfinite(t)
    return t[keep], x[keep]


def _band(target: Any, tol: float) -> np.ndarray:
    """Return the half width of the tolerance band around each component of the target."""
    target = np.atleast_1d(np.asarray(target, dtype=float))
    return np.where(target == 0.0, tol, tol * np.abs(target))


def _settle(t: np.ndarray, inside: np.ndarray) -> Optional[float]:
    """Return the first time from which ``inside`` holds to the end; None if it does not."""
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])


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
    t, x = _rows(t, theta_hat)
    inside = np.all(np.abs(x - np.asarray(theta_star, dtype=float)) <= _band(theta_star, tol),
                    axis=1)
    return _settle(t, inside)


def final_error(theta_hat: Any, theta_star: Any) -> Optional[float]:
    """
    Return the Euclidean norm of theta_hat - theta_star at the last recorded step.

    Parameters
    ----------
    theta_hat : array (K,) or (K, N)
        Estimate per step.
    theta_star : float or array (N,)
        Optimum.

    Returns
    -------
    float or None
        ``||theta_hat_K - theta_star||``, None without a recorded step.

    """
    x = np.asarray(theta_hat, dtype=float)
    _, x = _rows(np.zeros(x.shape[0]), x)
    if x.shape[0] == 0:
        return None
    return float(np.linalg.norm(x[-1] - np.asarray(theta_star, dtype=float)))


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
    y_star : float
        Optimal output (non-zero).
    fraction : float
        Trailing fraction of the run's duration averaged over (steps with
        ``t >= t_end - fraction (t_end - t_0)``).

    Returns
    -------
    float or None
        The mean, None without steps or with ``y_star == 0``.

    """
    t, y = _rows(t, y_true)
    if t.size == 0 or y_star == 0.0:
        return None
    window = t >= t[-1] - fraction * (t[-1] - t[0])
    return float(np.mean((y_star - y[window, 0]) / abs(y_star)))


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
    t, x = _rows(t, theta_hat)
    if t.size == 0:
        return None
    error = np.sum(np.abs(x - np.asarray(theta_star, dtype=float)), axis=1)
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


# -- ABS ------------------------------------------------------------------------------------
def _stop_index(v: np.ndarray, v_stop: Optional[float],
                done: Optional[np.ndarray]) -> Optional[int]:
    """Return the first row where ``done`` is set or ``v <= v_stop``; None if none."""
    stopped = np.zeros(v.shape, dtype=bool)
    if v_stop is not None:
        stopped |= v <= v_stop
    if done is not None:
        stopped |= np.asarray(done, dtype=float) > 0.5
    rows = np.flatnonzero(stopped)
    return int(rows[0]) if rows.size else None


def stop_time(t: Sequence[float], v: Any, v_stop: Optional[float] = None,
              done: Any = None) -> Optional[float]:
    """
    Return the first time the wheel is stopped (``done`` set, or ``v <= v_stop``).

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    v : array (K,)
        Vehicle speed in m/s.
    v_stop : float, optional
        Stop speed; without it only ``done`` counts.
    done : array (K,), optional
        The plant's done flag (1.0 once stopped).

    Returns
    -------
    float or None
        Stop time in s, None if the wheel does not stop in the run.

    """
    t = np.asarray(t, dtype=float)
    index = _stop_index(np.asarray(v, dtype=float), v_stop,
                        None if done is None else np.asarray(done, dtype=float))
    return None if index is None else float(t[index])


def stop_distance(t: Sequence[float], distance: Any,
                  stop: Optional[float]) -> Optional[float]:
    """
    Return the distance travelled from the first step to the stop.

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    distance : array (K,)
        Travelled distance in m.
    stop : float or None
        Stop time (:func:`stop_time`); None gives None.

    Returns
    -------
    float or None
        ``distance(stop) - distance(t_0)`` in m.

    """
    if stop is None:
        return None
    t, d = _rows(t, distance)
    before = t <= stop
    if not np.any(before):
        return None
    return float(d[before][-1, 0] - d[0, 0])


def distance_ratio(distance: Optional[float], v0: float, v_stop: float, mu_max: float,
                   g: float = G) -> Optional[float]:
    """
    Return stop_distance / ideal_distance (1 = braking at peak friction all the way).

    Parameters
    ----------
    distance : float or None
        Stop distance in m.
    v0, v_stop, mu_max, g : float
        See :func:`ideal_distance`.

    Returns
    -------
    float or None
        The ratio, None without a stop distance.

    """
    if distance is None:
        return None
    return float(distance / ideal_distance(v0, v_stop, mu_max, g))


def slip_settle_time(t: Sequence[float], slip: Any, lambda_star: float,
                     stop: Optional[float] = None, tol: float = SLIP_TOL) -> Optional[float]:
    """
    Return the first time from which the slip stays within tol of lambda_star until the stop.

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    slip : array (K,)
        Wheel slip.
    lambda_star : float
        Optimal slip.
    stop : float, optional
        Stop time; steps after it are left out (default: up to the last step).
    tol : float
        Relative band (0.05 = +-5 %).

    Returns
    -------
    float or None
        Settle time in s, None if the slip is outside the band at the stop.

    """
    t, s = _rows(t, slip)
    if stop is not None:
        s, t = s[t <= stop], t[t <= stop]
    return _settle(t, np.abs(s[:, 0] - lambda_star) <= _band(lambda_star, tol)[0])


def slip_in_band(t: Sequence[float], slip: Any, lambda_star: float,
                 stop: Optional[float] = None, start: float = IN_BAND_FROM,
                 tol: float = SLIP_TOL) -> Optional[float]:
    """
    Return the share of steps from ``start`` to the stop with the slip within tol of lambda*.

    The wheel slip carries the dither and the slip controller's noise, so it rarely stays in
    the band without a break, and :func:`slip_settle_time` is then late or never; this share
    says how well the slip is held.

    Parameters
    ----------
    t : array (K,)
        Step times in s.
    slip : array (K,)
        Wheel slip.
    lambda_star : float
        Optimal slip.
    stop : float, optional
        Stop time; steps after it are left out (default: up to the last step).
    start : float
        First time of the window (s).
    tol : float
        Relative band (0.05 = +-5 %).

    Returns
    -------
    float or None
        Share in [0, 1], None without steps in the window.

    """
    t, s = _rows(t, slip)
    end = t[-1] if stop is None and t.size else stop
    window = (t >= start) & (t <= end) if t.size else np.zeros(0, dtype=bool)
    if not np.any(window):
        return None
    return float(np.mean(np.abs(s[window, 0] - lambda_star) <= _band(lambda_star, tol)[0]))


# -- all metrics of a run ---------------------------------------------------------------------
def is_abs(arrays: Any) -> bool:
    """Return True for a run of the ABS wheel (plant kind, or slip and v fields)."""
    kind = str(arrays.plant_info.get('kind', '')).lower()
    return 'abs' in kind or {'slip', 'v'} <= set(arrays.plant)


def _abs_metrics(arrays: Any, t: np.ndarray) -> Dict[str, Optional[float]]:
    """Return stop_time, stop_distance, distance_ratio and slip_settle_time of an ABS run."""
    info, plant = arrays.plant_info, arrays.plant
    v = plant.get('v', np.full(len(t), np.nan))
    stop = stop_time(t, v, info.get('v_stop'), plant.get('done'))
    distance = stop_distance(t, plant['distance'], stop) if 'distance' in plant else None
    ratio = None
    if distance is not None and info.get('mu_max') and info.get('v_stop') is not None:
        v0 = info.get('v0', v[np.isfinite(v)][0] if np.any(np.isfinite(v)) else np.nan)
        ratio = distance_ratio(distance, v0, info['v_stop'], info['mu_max'], info.get('g', G))
    lambda_star = info.get('lambda_star')
    if lambda_star is None and info.get('theta_star'):
        lambda_star = info['theta_star'][0]
    slip_settle = in_band = None
    if lambda_star is not None and 'slip' in plant:
        slip_settle = slip_settle_time(t, plant['slip'], lambda_star, stop)
        in_band = slip_in_band(t, plant['slip'], lambda_star, stop)
    # the paper's "slip ratio estimation" (Fig. ABS_dry_mu_lambda) is the ES estimate theta_hat
    estimate_settle = None
    if lambda_star is not None and np.size(arrays.theta_hat):
        estimate_settle = slip_settle_time(t, arrays.theta_hat, lambda_star, stop)
    return {'stop_time': stop, 'stop_distance': distance, 'distance_ratio': ratio,
            'slip_settle_time': slip_settle, 'slip_estimate_settle_time': estimate_settle,
            'slip_in_band': in_band}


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
        (None where the optimum is unknown), for ABS runs ``stop_time``,
        ``stop_distance``, ``distance_ratio``, ``slip_settle_time``,
        ``slip_estimate_settle_time`` and ``slip_in_band``, and where the optimum is
        unknown the keys of :func:`path_metrics`.

    """
    t = np.asarray(arrays.t, dtype=float)
    info = arrays.plant_info
    theta_star, y_star = info.get('theta_star'), info.get('y_star')
    known = theta_star is not None and np.size(arrays.theta_hat) > 0
    metrics: Dict[str, Any] = {
        'steps': int(t.size),
        'duration': float(t[-1] - t[0]) if t.size else 0.0,
        'settle_time': settle_time(t, arrays.theta_hat, theta_star) if known else None,
        'final_error': final_error(arrays.theta_hat, theta_star) if known else None,
        'y_loss': y_loss(t, arrays.y_true, y_star) if y_star is not None else None,
        'iae': iae(t, arrays.theta_hat, theta_star) if known else None,
    }
    if is_abs(arrays):
        metrics.update(_abs_metrics(arrays, t))
    elif theta_star is None and np.size(arrays.theta_hat):
        y = getattr(arrays, 'y', None)
        metrics.update(path_metrics(t, arrays.theta_hat, arrays.y_true if y is None else y))
    return metrics
