r"""
The noise level of the tracking RLS-ES: difference-based, over a fixed time, for a run or a batch.

:math:`\hat\sigma^2 = \overline{(e_k - e_{k-m})^2}/2` of the a-priori prediction errors e of
the long models (exponentially weighted, memory ``noise_memory``), with m the samples in
``NOISE_LAG`` s (at least one): white measurement noise counts fully, a slowly varying misfit
hardly at all, and that little the same at every sample rate.  Beside it the mean e_k^2: a
level jump of the tracking RLS needs an error above 5 times both that noise level and the root
mean square of the recent errors e themselves (same memory), so a misfit that is slow but not
small (noise-free, a lagged or non-quadratic map) is no jump.
"""

import numpy as np

__all__ = ['NoiseEstimate', 'weighted_mean', 'chi2_quantile']


def chi2_quantile(dof, z):
    """Return the chi^2(dof) quantile at the normal z-score z (Wilson-Hilferty)."""
    q = float(dof)
    return q * (1.0 - 2.0 / (9.0 * q) + z * np.sqrt(2.0 / (9.0 * q))) ** 3


def weighted_mean(total, weight, min_weight):
    """Return total / weight where weight > min_weight, else inf (too few samples)."""
    return np.divide(total, weight, out=np.full(np.shape(total), np.inf),
                     where=weight > min_weight)


class NoiseEstimate:
    """
    The noise estimate, a mixin of :class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator`.

    It uses ``noise_sums`` (.., 3, M: weighted sums of the halved squared differences, of 1 and
    of e^2), ``e_prev`` (.., m, M: the last m errors, oldest first), ``count``, ``min_count``,
    ``min_weight`` and the forgetting ``_lam_n_m``.
    """

    def noise(self):
        """Return sigma^2 estimates (..., M): (e_k - e_{k-m})^2 / 2 averaged (inf: too few)."""
        return self._mean(0)

    def misfit(self):
        """Return mean e_k^2 estimates (..., M) of the a-priori errors (inf: too few)."""
        return self._mean(2)

    def _mean(self, row):
        """Return the weighted mean of ``noise_sums`` row ``row`` (..., M) (inf: too few)."""
        return weighted_mean(self.noise_sums[..., row, :], self.noise_sums[..., 1, :],
                             self.min_weight)

    def _noise(self, e, prev):
        """Update the difference-based noise estimate with the long models' errors e (.., M)."""
        old = self.e_prev[..., 0, :]                                  # e_{k-m}
        ready = (self.count > self.min_count) & np.isfinite(old)
        d2 = 0.5 * (e - np.where(ready, old, 0.0)) ** 2              # (e_k - e_{k-m})^2 / 2
        d2 = np.where(np.isfinite(prev), np.minimum(d2, 25.0 * prev), d2)   # robust
        total, weight, e2 = (self.noise_sums[..., i, :] for i in range(3))
        e2_k = np.where(np.isfinite(prev), np.minimum(e * e, 25.0 * self.misfit()), e * e)
        new = np.stack([self._lam_n_m * total + d2, self._lam_n_m * weight + 1.0,
                        self._lam_n_m * e2 + e2_k], axis=-2)
        self.noise_sums = np.where(ready[..., None, :], new, self.noise_sums)
        self.e_prev = np.concatenate([self.e_prev[..., 1:, :], e[..., None, :]], axis=-2)
