"""
The local quadratic model of the tracking RLS-ES in dither units, for one run or a batch.

The algebra of :mod:`rlses_ros.core.rls_tracking` that does not depend on the data: the
regressor, the exact re-centring of the coefficients when theta_hat moves, the unpacking
of (g, H) and the safeguarded Newton step.  Every method takes arrays with any leading
axes (lag models, a batch of runs) and computes each row as it computes one
(:mod:`rlses_ros.core.stacking`).
"""

import numpy as np

from .stacking import matvec, vecdot

__all__ = ['LocalQuadraticModel']


class LocalQuadraticModel:
    """
    The model's algebra, a mixin of :class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator`.

    It uses ``n``, ``p``, the curvature pairs ``pi``, ``pj``, ``diag`` and their coefficient
    columns ``_cols``, ``trust_radius``, ``step_significance`` ``z0`` and ``_significance``
    (whether z0 > 0 in any run).
    """

    def regressor(self, delta):
        """Return phi (..., M, p) = [1, delta, delta_i^2/2 - 1/4 | delta_i delta_j, 0 (rate)]."""
        quad = delta[..., self.pi] * delta[..., self.pj]
        quad = np.where(self.diag, 0.5 * quad - 0.25, quad)
        phi = np.zeros(delta.shape[:-1] + (self.p,))
        phi[..., 0] = 1.0
        phi[..., 1:1 + self.n] = delta
        phi[..., self._cols] = quad
        return phi

    def shift_matrices(self, d):
        r"""Return A (..., M, p, p), x' = A x for the centre moving by d (..., M, N)."""
        n, p, cols = self.n, self.p, self._cols
        A = np.zeros(d.shape[:-1] + (p, p))
        A[..., np.arange(p), np.arange(p)] = 1.0
        A[..., 0, 1:1 + n] = d                                       # c' += g'd
        di, dj = d[..., self.pi], d[..., self.pj]
        A[..., 0, cols] = np.where(self.diag, 0.5 * di * dj, di * dj)  # c' += d'Hd/2
        A[..., 1 + self.pi, cols] = dj                               # g_i' += H_ij d_j
        A[..., 1 + self.pj, cols] = np.where(self.diag, dj, di)      # g_j' += H_ji d_i
        return A

    def unpack(self, x):
        """Return (g, H) of coefficients x (..., p), dither units."""
        n = self.n
        H = np.zeros(x.shape[:-1] + (n, n))
        H[..., self.pi, self.pj] = x[..., self._cols]
        H[..., self.pj, self.pi] = x[..., self._cols]
        return x[..., 1:1 + n], H

    def newton(self, g, H, se=0.0, kappa=0.0, se_start=0.0):
        """
        Safeguarded Newton step (dither units): uphill, at most trust_radius long.

        Along each eigenvector v of H the step is (v'g) / max(-lam, |g|/R): the Newton step
        where the curvature is clearly negative, a step of R in the gradient's direction
        where it is not.  With ``step_significance`` z0 > 0 the latter is taken only while
        the gradient is more than z0 standard errors ``se`` from 0.
        """
        gn = np.sqrt(vecdot(g, g))
        idle = (gn == 0.0) | ~np.isfinite(H).all(axis=(-2, -1))
        if np.ndim(idle) == 0:
            if idle:
                return np.zeros(self.n)
        elif idle.any():                                             # (rows left at rest)
            H = np.where(idle[..., None, None], -np.eye(self.n), H)
        lam, V = np.linalg.eigh(H)
        floor = (gn / self.trust_radius)[..., None]
        mag = np.maximum(-lam, floor)                                # -lam, floored
        step = matvec(np.swapaxes(V, -1, -2), g) / mag
        if self._significance:
            weak = (self.z0 > 0) & ~(gn > self.z0 * se)
            if np.any(weak):                                         # not on noise alone
                step = np.where(weak[..., None] & ~(-lam >= floor), 0.0, step)
        if self._start and np.any(kappa > 0):                        # start-up: shrink
            with np.errstate(divide='ignore', invalid='ignore'):
                z = np.where(kappa * se_start > 0, gn / (kappa * se_start), np.inf)
            step = step * np.where(kappa > 0, np.minimum(1.0, z ** 4), 1.0)[..., None]
        step = matvec(V, step)
        return step if np.ndim(idle) == 0 else np.where(idle[..., None], 0.0, step)
