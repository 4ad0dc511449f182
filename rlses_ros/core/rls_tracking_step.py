"""
The step rule of the tracking RLS-ES: when a step is taken, and the start-up rule.

A mixin of :class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator` (it uses its state and
parameters); the step itself is :meth:`~rlses_ros.core.rls_tracking_model.
LocalQuadraticModel.newton`.  Every method computes a batch's rows as it computes one run.
"""

import numpy as np

from .rls_tracking_noise import weighted_mean
from .stacking import matvec, vecdot

__all__ = ['StepRule', 'IDENTIFIED_SHARE', 'EARLY_KAPPA', 'VAGUE_CURVATURE', 'START_RADIUS']

#: the curvature counts as identified once the data carry this share of its information
IDENTIFIED_SHARE = 0.05
#: kappa x this before the long noise estimate is ready (its few-sample stand-in, differences
#: of the first prediction errors, is inflated on an approach by the still unfitted gradient;
#: 2.5 / 3.5 cost the scalar study a sample on seed 3, test_sample_rate)
EARLY_KAPPA = 0.5
#: the support check's fit: its curvature prior is this many times the gradient prior (a
#: curvature as unknown as the gradient and more; 1e4 x gave the same kicks)
VAGUE_CURVATURE = 100.0
#: dither amplitudes from the first fit's start point within which the rule stays on and
#: checks the support (the data are the dither's; farther out the path's)
START_RADIUS = 2.0


def _unit(g):
    """Return g / |g| along the last axis (0 where g = 0)."""
    gn = np.sqrt(vecdot(g, g))[..., None]
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(gn > 0, g / gn, 0.0)


class StepRule:
    """When and how far the tracking RLS-ES steps (mixin)."""

    def _forget_prior(self, moved):
        """Let the share of P0 left forget like the data: by time and by distance moved."""
        self.prior_share = self.prior_share * self._lam_2m * np.exp(
            -self._gamma_m * moved)[..., None, :]
        self.origin = np.where(np.isfinite(self.origin), self.origin, self.centre)

    def _early_noise(self, e):
        """Add (e_k - e_{k-1})^2 / 2 of the long models (.., M) from k = 2 (start-up rule)."""
        if self._start:
            two = self.count >= 2.0
            d2 = np.where(two, 0.5 * (e - self.e_prev[..., -1, :]) ** 2, 0.0)   # e_{k-1}
            self.early = self.early + np.stack([d2, 1.0 * two], axis=-2)

    def _step(self, sig2, fine, y):
        """Return the step (dither units) of the publishing lag models (0 before identified)."""
        n = self.n
        idle = (self._pick(self.half_periods) < self._periods_n).any(axis=-1)
        g, H = self.unpack(self._pick(self.x[..., 0, :, :]))
        se = 0.0
        if self._significance:
            s2 = self._pick(sig2)
            known = np.isfinite(s2)
            idle = idle | ((self.z0 > 0) & ~known)
            se = self._se_along(g, np.where(known, s2, 0.0))           # (idle there)
        kappa, se_s = 0.0, 0.0
        if self._start:
            kappa, se_s, g, H = self.start_rule(g, H, fine, y)
        if np.ndim(idle) == 0:
            return np.zeros(n) if idle else self.newton(g, H, se, kappa, se_s)
        return np.where(idle[..., None], 0.0, self.newton(g, H, se, kappa, se_s))

    def _se_along(self, g, s2, Pgg=None):
        """
        Return the standard error of g along its direction (..), noise level s2 of y.

        ``Pgg``: the gradient block of the covariance (default: the publishing fit's).
        """
        n = self.n
        u = _unit(g)
        if Pgg is None:
            Pgg = self._pick(self.P[..., 0, :, :, :])[..., 1:1 + n, 1:1 + n]
        return np.sqrt(np.maximum(s2 * self.w * vecdot(u, matvec(Pgg, u)), 0.0))

    def start_rule(self, g, H, fine, y):
        r"""
        Return (kappa, se, g, H) of the start-up rule of the publishing models (kappa 0: off).

        The rule acts while the curvature is not identified: while the data carry less than
        :data:`IDENTIFIED_SHARE` of the information on every curvature coefficient, the rest
        being the prior's (``prior_share`` of P0 is left: P0 forgets like the data, by time
        and by distance), i.e. until :math:`\rho P_{jj} \le (1 - s) P_{0,jj}`.  se is the
        gradient's standard error along g, from the noise estimate (before it is ready: the
        mean of :math:`(e_k - e_{k-1})^2/2` from k = 2 on, with kappa x :data:`EARLY_KAPPA`;
        before k = 2: se = 0, no shrink) floored at ``fine``, the resolution of the fit.

        Within :data:`START_RADIUS` of the first fit's start point (identified or not) the
        rule also asks the data, not the prior, for the gradient: the curvature prior holds
        H near 0, so over part of a dither period the curvature's signal enters g (the
        start-up kick, with or without noise).  The fit with a vague curvature prior
        (:meth:`_support`) gives g_v and its standard error se_v; the shrink is then
        :math:`\min(1, (u^T g_v / (\kappa \max(se, se_v)))^4)`, u = g/|g| (0 where g_v does
        not point along g; se_v once the noise estimate is ready), returned as the se that
        gives this with |g|.  Where the vague fit predicts the data better than the noise
        estimate says the fit does (its mean squared a-priori error, :meth:`_vague_noise`,
        below s2), the step is the vague fit's own: the safeguarded Newton step of (g_v,
        H_v), shrunk by :math:`\min(1, (|g_v| / (\kappa se_v))^4)` with se_v from that
        error, returned as (g, H, se): there the noise estimate holds the fit's curvature
        misfit (its curvature is short, held by the prior), not noise, and a step with that
        curvature lets theta_hat creep at rest until the long twin's re-centred gradient
        looks like a change.  Scale-free: g_v and se_v scale with y, the vague prior is
        relative to the noise like the fit's.  Not farther out (on an approach the vague
        fit of a non-quadratic path is biased; the path identifies the curvature).

        After a detected change the fresh fit starts where it restarts (``origin`` there) and
        the check is on again, for the direction of g only: the kick is the same, and on a
        map whose components differ much in curvature another component's curvature signal
        enters g, so a weak component's g can point downhill (a paper_vector step,
        curvatures 18 and 476: theta_hat ran 70-100 a downhill in every seed).  There the
        shrink is :math:`\min(1, (|g| \cos\alpha / (\kappa se))^4)`, alpha the angle
        between g and g_v (no step where g_v points against g), returned as the se that gives
        this: the change test found the new gradient significant, so neither se_v nor the
        size of g_v holds the re-settle back (they cost the paper scalar step 3.01 -> 4.07 s
        and 3.29 s; the angle alone 3.01 s).

        kappa is sized for N: a noise-driven g of N components is |g|/se ~ chi_N, so the
        mean shrink on noise, :math:`E[\chi_N^4]/\kappa^4 = N(N+2)/\kappa^4`, would grow
        8x from N = 1 to 4 and theta_hat random-walk at rest; kappa x :math:`(N(N+2)/3)^{1/4}`
        keeps it that of N = 1 (N = 1 unchanged).  Once the noise estimate is ready it also
        counts that estimate's own samples nu (its weight): x :math:`1 + (\kappa^2 + 1) /
        (4\nu)`, the Student-t quantile's first-order correction.
        """
        n = self.n
        raw = self._pick(self.noise())
        ready = np.isfinite(raw)
        tot, num = self._pick(self.early[..., 0, :]), self._pick(self.early[..., 1, :])
        with np.errstate(divide='ignore', invalid='ignore'):
            early = np.where(num > 0, tot / num, 0.0)
        s2 = np.maximum(np.where(ready, raw, early), fine[..., 0])          # (.., 1): y
        se = self._se_along(g, s2)
        share = self._pick(self.prior_share[..., 0, :])[..., None]
        P = self._pick(self.P[..., 0, :, :, :])
        curv = np.diagonal(P, axis1=-2, axis2=-1)[..., self._cols]
        known = np.all(share * curv <= (1.0 - IDENTIFIED_SHARE) * self._p0_curv, axis=-1)
        d = (self._pick(self.origin) - self._pick(self.centre)) / self._a
        near = np.sqrt(vecdot(d, d)) <= START_RADIUS
        if np.any(near):
            along, se_v, xv = self._support(g, P, share, s2, d)
            first = np.asarray(self.restarts) == 0          # (after a change: the angle)
            se_c = np.where(ready & first, np.maximum(se, se_v), se)
            ref = np.where(first[..., None], g, xv[..., 1:1 + n, 0])   # g, or after it g_v
            gn = np.sqrt(vecdot(ref, ref))
            with np.errstate(divide='ignore', invalid='ignore'):
                se = np.where(near, np.where(along > 0, se_c * gn / along, np.inf), se)
            s2_v = np.maximum(self._vague_noise(xv, y, near), fine[..., 0])
            own = near & (s2_v < s2)                   # the vague fit explains the data better
            if np.any(own):
                g_v, H_v = self.unpack(xv[..., 0])
                se = np.where(own, self._se_along(g_v, s2_v, xv[..., 1:1 + n, 2:2 + n]), se)
                g = np.where(own[..., None], g_v, g)
                H = np.where(own[..., None, None], H_v, H)
        kappa = self.kappa * (n * (n + 2) / 3.0) ** 0.25     # the mean shrink on noise of N 1
        nu = self._pick(self.noise_sums[..., 1, :])          # the noise estimate's samples
        with np.errstate(divide='ignore', invalid='ignore'):
            t = np.where(ready, 1.0 + (kappa * kappa + 1.0) / (4.0 * nu), EARLY_KAPPA)
        kappa = kappa * t
        return np.where(known & ~near, 0.0, kappa), se, g, H

    def _vague_noise(self, xv, y, near):
        r"""
        Return the vague fit's mean squared prediction error (..) (inf: too few samples).

        Its a-priori error from the a-posteriori one, :math:`e_v = r_v / (1 - w\phi^T P_v
        \phi)`, :math:`r_v = y_k - \phi_k^T x_v`, averaged with the noise estimate's memory
        over the samples within the radius (``vague``: the weighted sums of e_v^2 and 1).
        """
        phi = self._pick(self.phi)
        r = y - vecdot(phi, xv[..., 0])
        h = self.w * vecdot(phi, matvec(xv[..., :, 1:], phi))
        take = near & (self._pick(self.count) > self.min_count) & (h < 1.0)
        with np.errstate(divide='ignore', invalid='ignore'):
            e2 = np.where(take, (r / (1.0 - h)) ** 2, 0.0)
        lam = np.asarray(self.lam_n)[..., None]
        new = lam * self.vague + np.stack([e2, np.ones(np.shape(e2))], axis=-1)
        self.vague = np.where(take[..., None], new, self.vague)
        return weighted_mean(self.vague[..., 0], self.vague[..., 1], self.min_weight)

    def _support(self, g, P, share, s2, d):
        r"""
        Return (u'g_v, se_v along u, [x_v | P_v]) of the fit with a vague curvature prior.

        Exact from the fit itself: with :math:`\Lambda` the curvature prior's information
        left (:math:`\rho / P_{0,jj}` less :math:`\rho` / (:data:`VAGUE_CURVATURE`
        :math:`P_{0,g}`), carried from the start point to the centre by the re-centring A of
        d, the move since then, like the data), :math:`x_v = (I - P\Lambda)^{-1} x` and
        :math:`P_v = (I - P\Lambda)^{-1} P`.
        """
        n, p = self.n, self.p
        P0 = np.diagonal(self.P0, axis1=-2, axis2=-1)
        c = np.zeros(np.shape(P)[:-1])
        c[..., self._cols] = share * (1.0 / self._p0_curv - 1.0 / (VAGUE_CURVATURE * P0[..., 1:2]))
        A = self.shift_matrices(d)                        # start point -> centre: its inverse
        M = np.eye(p) - np.matmul(P, np.matmul(np.swapaxes(A, -1, -2) * c[..., None, :], A))
        x = self._pick(self.x[..., 0, :, :])
        xv = np.linalg.solve(M, np.concatenate([x[..., None], P], axis=-1))
        se_v = self._se_along(g, s2, xv[..., 1:1 + n, 2:2 + n])       # P_v's gradient block
        return vecdot(_unit(g), xv[..., 1:1 + n, 0]), se_v, xv
