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

#: the curvature counts as identified once the data carry this share of its information
IDENTIFIED_SHARE = 0.05
#: kappa x this before the long noise estimate is ready (its few-sample stand-in, differences
#: of the first prediction errors, is inflated on an approach by the still unfitted gradient)
EARLY_KAPPA = 2.5 / 3.5


class LocalQuadraticModel:
    """
    The model's algebra, a mixin of :class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator`.

    It uses ``n``, ``p``, the curvature pairs ``pi``, ``pj``, ``diag`` and their coefficient
    columns ``_cols``, ``trust_radius``, ``step_significance`` ``z0`` and ``_significance``
    (whether z0 > 0 in any run).
    """

    def regressor(self, delta):
        """Return phi (..., M, p) = [1, delta, delta_i^2/2 - 1/4 | delta_i delta_j]."""
        quad = delta[..., self.pi] * delta[..., self.pj]
        quad = np.where(self.diag, 0.5 * quad - 0.25, quad)
        return np.concatenate([np.ones(delta.shape[:-1] + (1,)), delta, quad], axis=-1)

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
        H[..., self.pi, self.pj] = x[..., 1 + n:]
        H[..., self.pj, self.pi] = x[..., 1 + n:]
        return x[..., 1:1 + n], H

    def start_rule(self, g, fine):
        r"""
        Return (kappa, se) of the start-up rule of the publishing models (kappa 0: off).

        The rule acts while the curvature is not identified: while the data carry less than
        :data:`IDENTIFIED_SHARE` of the information on every curvature coefficient, the rest
        being the prior's (``prior_share`` of P0 is left: P0 forgets like the data, by time
        and by distance), i.e. until :math:`\rho P_{jj} \le (1 - s) P_{0,jj}`.  se is the
        gradient's standard error along g, from the noise estimate (before it is ready: the
        mean of :math:`(e_k - e_{k-1})^2/2` from k = 2 on, with kappa x :data:`EARLY_KAPPA`;
        before k = 2: se = 0, no shrink) floored at ``fine``, the resolution of the fit.
        """
        n = self.n
        raw = self._pick(self.noise())
        ready = np.isfinite(raw)
        tot, num = self._pick(self.early[..., 0, :]), self._pick(self.early[..., 1, :])
        with np.errstate(divide='ignore', invalid='ignore'):
            early = np.where(num > 0, tot / num, 0.0)
        s2 = np.maximum(np.where(ready, raw, early), fine[..., 0])          # (.., 1): y
        gn = np.sqrt(vecdot(g, g))[..., None]
        with np.errstate(divide='ignore', invalid='ignore'):
            u = np.where(gn > 0, g / gn, 0.0)
        P = self._pick(self.P[..., 0, :, :, :])
        se = np.sqrt(np.maximum(s2 * self.w * vecdot(u, matvec(P[..., 1:1 + n, 1:1 + n], u)),
                                0.0))
        share = self._pick(self.prior_share[..., 0, :])[..., None]
        curv = np.diagonal(P, axis1=-2, axis2=-1)[..., 1 + n:]
        known = np.all(share * curv <= (1.0 - IDENTIFIED_SHARE) * self._p0_curv, axis=-1)
        return np.where(known, 0.0, self.kappa * np.where(ready, 1.0, EARLY_KAPPA)), se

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
