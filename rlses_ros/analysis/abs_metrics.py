"""
Metrics of the ABS study (SPEC section 8): the stop and the slip.

The stop time and distance, the distance against the ideal stop (piecewise when the road
changes), the settle times of the slip and of the slip estimate against lambda* of the
current road.

Re-exported by :mod:`rlses_ros.analysis.metrics`, whose conventions they follow.
"""

from typing import Any, Dict, Optional, Sequence

import numpy as np
from rlses_ros.core.braking import G, ideal_distance

from .bands import inside as _inside, rows as _rows, settle as _settle

__all__ = ['IN_BAND_FROM', 'SLIP_TOL', 'abs_metrics', 'distance_ratio', 'is_abs',
           'slip_in_band', 'slip_settle_time', 'stop_distance', 'stop_time']

#: relative band of ``slip_settle_time`` and ``slip_in_band``
SLIP_TOL = 0.05
#: start (s) of the window of ``slip_in_band`` (the approach to lambda* is left out)
IN_BAND_FROM = 1.5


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
                   g: float = G, change_distance: float = 0.0,
                   mu_after: Optional[float] = None) -> Optional[float]:
    """
    Return stop_distance / ideal_distance (1 = braking at peak friction all the way).

    Parameters
    ----------
    distance : float or None
        Stop distance in m.
    v0, v_stop, mu_max, g, change_distance, mu_after : float
        See :func:`ideal_distance` (piecewise when the road changes).

    Returns
    -------
    float or None
        The ratio, None without a stop distance.

    """
    if distance is None:
        return None
    return float(distance / ideal_distance(v0, v_stop, mu_max, g, change_distance, mu_after))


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
    lambda_star : float or array (K,)
        Optimal slip, constant or per step.
    stop : float, optional
        Stop time; steps after it are left out (default: up to the last step).
    tol : float
        Relative band (0.05 = +-5 %).

    Returns
    -------
    float or None
        Settle time in s, None if the slip is outside the band at the stop.

    """
    t, s, star = _rows(t, slip, lambda_star)
    if stop is not None:
        before = t <= stop
        s, t = s[before], t[before]
        star = star[before] if star.ndim == 2 else star
    star = star if star.ndim == 2 else np.atleast_1d(star)[None, :]
    return _settle(t, _inside(s, star, tol))


def slip_in_band(t: Sequence[float], slip: Any, lambda_star: Any,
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
    lambda_star : float or array (K,)
        Optimal slip, constant or per step (the road may change).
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
    t, s, star = _rows(t, slip, lambda_star)
    star = star if star.ndim == 2 else np.atleast_1d(star)[None, :]
    end = t[-1] if stop is None and t.size else stop
    window = (t >= start) & (t <= end) if t.size else np.zeros(0, dtype=bool)
    if not np.any(window):
        return None
    star = star[window] if star.shape[0] == t.shape[0] else star
    return float(np.mean(_inside(s[window], star, tol)))


def is_abs(arrays: Any) -> bool:
    """Return True for a run of the ABS wheel (plant kind, or slip and v fields)."""
    kind = str(arrays.plant_info.get('kind', '')).lower()
    return 'abs' in kind or {'slip', 'v'} <= set(arrays.plant)


def abs_metrics(arrays: Any, t: np.ndarray, star: Optional[np.ndarray]) -> Dict[str, Any]:
    """Return the stop, the distance ratio and the slip settle times and share in band."""
    info, plant = arrays.plant_info, arrays.plant
    v = plant.get('v', np.full(len(t), np.nan))
    stop = stop_time(t, v, info.get('v_stop'), plant.get('done'))
    distance = stop_distance(t, plant['distance'], stop) if 'distance' in plant else None
    ratio = None
    if distance is not None and info.get('mu_max') and info.get('v_stop') is not None:
        v0 = info.get('v0', v[np.isfinite(v)][0] if np.any(np.isfinite(v)) else np.nan)
        change = info.get('road_change_distance') or 0.0
        ratio = distance_ratio(distance, v0, info['v_stop'], info['mu_max'], info.get('g', G),
                               change, info.get('mu_max_after') if change else None)
    lambda_star = None if star is None else star[:, 0]
    if lambda_star is None and info.get('lambda_star') is not None:
        lambda_star = info['lambda_star']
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
