r"""
The restart's curvature prior of the lag test (``lag_test``): a retold model steps along g.

Why.  A retell restarts every model from the local fit through the retold lag
(:meth:`~rlses_ros.core.rls_tracking_lag.LagTest._local_fit`): the quadratic model with the
cubic terms, weighted by a kernel of 1.5 dither amplitudes around the centre.  Behind a
long lag (tau >= 0.45 s) the first test comes at the approach's overshoot, 4-6 dither
amplitudes past theta* on the map's flat side, where the rest's dither carries almost no
curvature (the paper map: H = -0.009 in dither units there, 0.1 sigma over the dither) and
the approach's path passed at speed (about 50 kernel-weighted samples).  The fit's curvature
is then undetermined (paper map tau 0.45 seed 1: H = -0.034 +- 0.93, g = -0.12 +- 0.79 where
the map's are -0.009 and -0.085: H, g and the cubic terms are confounded over so narrow a
support), and the restarted RLS, holding almost no information on H, learns from its next
0.15 s an H 25 times the map's (-0.23): Newton steps of 0.1-0.2 dither amplitudes, a creep
that lasts until the next test restarts it (docs/paper_reproduction.md, "Tracking", stage b).

What.  The fit is pooled with a prior on its curvature, H ~ N(0, :data:`PRIOR_POOL` x the
curvature block of the fresh start's P0 (``curvature_prior``)): the update of a Gaussian by
one observation of H = 0 with that variance,

.. math:: G = P_{\cdot H}(P_{HH} + P_{pool})^{-1}, \quad x \leftarrow x - G\,x_H,
          \quad P \leftarrow P - G\,P_{H\cdot}.

Where the fit determines the curvature (P_HH << P_pool: a landing near theta*, a fit with
the path's samples) nothing changes.  Where it does not, H goes to about 0 with the prior's
variance and g (and the level) move with it by their covariance with H, to the fit's g given
H = 0, which the dither at rest determines: the restarted model takes the trust radius's
step along g and learns H from the path it then travels, as a fresh start does (seed 1:
g -0.097, H -0.002 after pooling; the next fits, 0.6 s and 1.2 s later, -0.004 and -0.048
where the map's are -0.015 and -0.041).  Why 100 x the fresh start's (10 x its standard
deviation): 1 x, the fresh start's own prior, pins the curvature of every restart, also of
the fits near theta* whose H is determined, and theta_hat cycles at +-3 dither amplitudes
behind tau 0.45 (seed 1 settles in 18.2 s instead of 6.3 s); at 100 x it is pinned only
where the fit's standard deviation is above the fresh start's by about 10 x.

The settle refit (:data:`SETTLE_REFIT`; off: measured and not kept, see below and the docs).
With it, once a lag has been retold, a test is also due,
whatever the travel, on the sample a rest reaches the end of its test window
(:meth:`~rlses_ros.core.rls_tracking_lag.LagTest._lag_due`; once per rest), and its local
fit is pooled with the publishing model's own curvature (its long twin's x_H, P_HH) instead
of the prior: the model's H, learnt from the path, is kept, and g and the level are the
local fit's given it.  Why: theta_hat then rests 0.2-0.4 dither amplitudes off theta* with
g ~ 0 (stage c): the quadratic model's fit over the landing's path is biased on a map that
is not quadratic (the paper map's third derivative: a bias of g of about 0.01 in dither
units over +-1.5 a), the travel is below the next test's and the 20-s memory leaves the
bias slowly; the local fit has the cubic terms.  A gate on the refit (its g at z 2 from the
model's) was measured and not kept: it refused the refit that moved paper tau 0.45 seed 7
from 18.6 s to 6.1 s (the bias is 2 standard errors of the fit's g there).  Off because
it costs tau 0.3 (10 seeds 3.38 -> 3.92 s median; seed 1 4.06 -> 5.89 s: a retold 0.355 s
for 0.3 s biases the refit's g, which replaces a model whose g was converging).
"""

import numpy as np

__all__ = ['PRIOR_POOL', 'SETTLE_REFIT', 'pool_curvature']

#: the pooled prior's variance on each curvature coefficient, in multiples of the fresh
#: start's (``curvature_prior``); 0: no pooling (the local fit alone)
PRIOR_POOL = 100.0
#: whether a retold model is refitted once at the end of a rest's test window (off: measured
#: in the docs, it cost tau 0.3 seed 1 1.8 s; kept for the record, not the default)
SETTLE_REFIT = False


def pool_curvature(x, P, cols, mean, cov):
    """
    Return (x, P) of a fit (x (p,), P (p, p), the RLS's units) given a prior on its curvature.

    ``cols``: the curvature coefficients' indices; the prior H ~ N(mean, cov) (the RLS's
    units): one observation of H, x -= G (x_H - mean), P -= G P_H., G = P_.H (P_HH + cov)^-1.
    """
    G = P[:, cols] @ np.linalg.inv(P[np.ix_(cols, cols)] + cov)
    x, P = x - G @ (x[cols] - mean), P - G @ P[cols, :]
    return x, 0.5 * (P + P.T)
