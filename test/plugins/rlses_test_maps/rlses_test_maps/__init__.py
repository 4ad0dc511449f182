"""A map a user might bring: a tilted bowl with its maximum 3.0 at u = (0.4, -0.1)."""

import numpy as np

__all__ = ['tilted_bowl']


def tilted_bowl(u, t):
    """Return y = h(u, t): a concave quadratic with a cross term, maximum 3.0 at (0.4, -0.1)."""
    d = np.asarray(u, dtype=float) - np.array([0.4, -0.1])
    return float(3.0 - 40.0 * d[0] ** 2 - 20.0 * d[0] * d[1] - 60.0 * d[1] ** 2)
