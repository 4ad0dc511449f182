"""
Bands and rows: the helpers that every metric of :mod:`rlses_ros.analysis.metrics` shares.

Rows holding a NaN are left out; a band is relative per component (absolute +-tol for a
target of 0); a settle time is the first time from which a condition holds to the end.
"""

from typing import Any, Optional, Sequence

import numpy as np

__all__ = ['rows', 'band', 'settle', 'inside']


def rows(t: Sequence[float], x: Any, target: Any = None) -> tuple:
    """
    Return ``(t, x)`` as float arrays, x 2-D (K, N), without rows holding a NaN.

    With ``target`` also return it: a constant (returned as an array) or one row per step
    (K, N) or (K,), filtered like x (and rows where it is NaN are left out too).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[0] != t.shape[0]:
        raise ValueError(f'x: has {x.shape[0]} rows: must have one per time ({t.shape[0]})')
    keep = np.all(np.isfinite(x), axis=1) & np.isfinite(t)
    if target is None:
        return t[keep], x[keep]
    target = np.asarray(target, dtype=float)
    per_step = target.ndim == 2 or (target.ndim == 1 and x.shape[1] == 1 and
                                    target.shape[0] == t.shape[0] and t.shape[0] > 1)
    if not per_step:
        return t[keep], x[keep], target
    if target.ndim == 1:
        target = target[:, None]
    keep &= np.all(np.isfinite(target), axis=1)
    return t[keep], x[keep], target[keep]


def band(target: Any, tol: float) -> np.ndarray:
    """Return the half width of the tolerance band around each component of the target."""
    target = np.atleast_1d(np.asarray(target, dtype=float))
    return np.where(target == 0.0, tol, tol * np.abs(target))


def settle(t: np.ndarray, inside: np.ndarray) -> Optional[float]:
    """Return the first time from which ``inside`` holds to the end; None if it does not."""
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])


def inside(x: np.ndarray, star: np.ndarray, tol: float) -> np.ndarray:
    """Return per row: every component of x within its band around star."""
    return np.all(np.abs(x - star) <= band(star, tol), axis=1)
