r"""
The output level of the tracking RLS-ES: a local linear trend, for one run or a batch.

The level :math:`\bar c` (coefficient 0) has a rate r of its own (coefficient ``_rate``, in
y per s), both random walks (a *local linear trend*):

.. math:: \bar c_{k+1} = \bar c_k + T r_k + w_k, \qquad r_{k+1} = r_k + v_k .

r does not enter the regressor phi (its entry is 0); it enters through the transition
:math:`F = I + T e_0 e_r^T`, applied before each update in both twins and every lag model,
:math:`\hat h \leftarrow F\hat h`, :math:`P \leftarrow F P F^T`, then the forgetting and the
random walks, :math:`P/\lambda + q\,e_0e_0^T + q_r e_re_r^T`.  A drift of y is then a rate,
followed with no lag once learnt; the level alone (a random walk) lags a drift rho by
rho x ``level_memory``, a slow systematic misfit that the difference-based noise estimate
does not see and that moves the twins' gradients apart at the dither's frequency until the
change test fires at rest.

In the RLS's units (measurement variance 1/w): q = (T/tau_c)^2 / w, the level's Kalman gain
about T/tau_c (tau_c ``level_memory``); :math:`q_r = T^2/(\tau_r^4 w)`, the continuous
integrated random walk :math:`S_r/R = 1/\tau_r^4` whose filter has bandwidth 1/tau_r
(tau_r ``rate_memory``).  Together the level filter's poles are those of
:math:`s^2 + k_1 s + k_2`, :math:`k_2 = 1/\tau_r^2`, :math:`k_1 = \sqrt{1/\tau_c^2 +
2/\tau_r^2}`.  The rate's prior is 0 with what its random walk adds over one rate memory,
:math:`q_r \tau_r / T` (the data, not the prior, decide a drift).  A level jump keeps the
rate; a detected change restarts it with the rest of the fit (prior 0).  The re-centring A
leaves it alone (it is not a coefficient of the map).  While theta_hat moves (faster than
the rest speed of the change test) the rate is held at 0 with its prior: on a path the
model's own misfit (a curvature not yet learnt) changes y systematically, and a rate that
learnt it slowed the approach and overshot after it (rotated N 3 at 50 Hz: 0.5 s later into
the band); at rest the misfit that is left is the output's.
"""

import numpy as np

from .filters import check_nonnegative

__all__ = ['LevelTrend']


class LevelTrend:
    """
    The level's time update, a mixin of :class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator`.

    It uses ``sample_time``, ``w``, ``P``, ``x``, ``P0``, the coefficient index ``_rate``,
    ``rest_motion`` and the forgetting ``_lam_b``.
    """

    def _level_setup(self, level_memory, rate_memory):
        """Set q_level, q_rate and the rate's prior variance ``rate_prior`` (RLS units)."""
        T, w = self.sample_time, self.w
        tau_c = check_nonnegative('level_memory', level_memory)
        tau_r = check_nonnegative('rate_memory', rate_memory)
        self.q_level = (T / tau_c) ** 2 / w if tau_c > 0 else 0.0   # q = r (T/tau_c)^2
        self.q_rate = T * T / (tau_r ** 4 * w) if tau_r > 0 else 0.0  # q_r = r T^2/tau_r^4
        self.rate_prior = self.q_rate * tau_r / T                    # over one rate memory

    def _predict(self, moved):
        """
        Return P/lambda after the transition F and the random walks (x <- F x in place).

        While theta_hat moves (``moved`` (.., M) above the rest motion) the rate is held at 0
        with its prior, uncorrelated: the path's misfit is the model's, not a drift.
        """
        T, r = self.sample_time, self._rate
        moving = (moved > self.rest_motion)[..., None, :]            # (.., 1, M)
        if np.any(moving):
            p0 = self.P0[..., r, r]
            p0 = np.reshape(p0, np.shape(p0) + (1, 1))
            self.x[..., r] = np.where(moving, 0.0, self.x[..., r])
            self.P[..., r, :] = np.where(moving[..., None], 0.0, self.P[..., r, :])
            self.P[..., :, r] = np.where(moving[..., None], 0.0, self.P[..., :, r])
            self.P[..., r, r] = np.where(moving, p0, self.P[..., r, r])
        self.x[..., 0] = self.x[..., 0] + T * self.x[..., r]         # c += T r
        P = self.P.copy()
        P[..., 0, :] += T * P[..., r, :]                              # F P
        P[..., :, 0] += T * P[..., :, r]                              # (F P) F'
        Pb = P / self._lam_b                                          # P / lambda
        Pb[..., 0, 0] += self._q_bm                                   # level random walk
        Pb[..., r, r] += self._q_rate_bm                              # rate random walk
        return Pb
