"""
The change test of the tracking RLS-ES: the twins' gradients compared at rest, and the restart.

A mixin of :class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator` (it uses its state and
parameters; the test itself is described there, point 3).  Every method computes a batch's
rows as it computes one run.
"""

import numpy as np

from .stacking import vecdot

__all__ = ['ChangeTest']


class ChangeTest:
    """The Wald test of the twins and the fresh start (mixin)."""

    def _detect(self, y_bm, sig2, moved, jumped):
        """
        Wald test of the twins' gradients while theta_hat rests; restart on a change.

        ``jumped`` (.., M): level jumps taken for a change of the whole map (``jump_restart``).
        """
        n = self.n
        test = np.isfinite(sig2) & (moved <= self.rest_motion) & (self.count > self.min_count)
        if not test.any():
            self._restart(y_bm, jumped)
            return
        delta = self.x[..., 1, :, 1:1 + n] - self.x[..., 0, :, 1:1 + n]
        C = (sig2 * self._w_m)[..., None, None] * self.P[..., 1, :, 1:1 + n, 1:1 + n]
        C = np.where(test[..., None, None], C, np.eye(n))             # (models not tested)
        try:
            solved = np.linalg.solve(C, delta[..., None])[..., 0]
        except np.linalg.LinAlgError:                                 # one by one: a singular
            solved = np.zeros(delta.shape)                            # C is not tested
            for i in zip(*np.nonzero(test)):
                try:
                    solved[i] = np.linalg.solve(C[i], delta[i][:, None])[:, 0]
                except np.linalg.LinAlgError:
                    test[i] = False
        self._restart(y_bm, test & (vecdot(delta, solved) > self._thr_m) | jumped)

    def _restart(self, y_bm, change, detected=True):
        """
        Start the models where ``change`` (.., M) afresh at the current point.

        ``detected``: a detected change (counted in ``restarts``); False: a refit
        (:mod:`~rlses_ros.core.rls_tracking_rest`) that sets the models itself.
        """
        if change.any():
            if detected:
                self.restarts = _int(self.restarts + np.sum(change, axis=-1))
                self._rest_clear(self._pick(change))                  # (RestRefit)
            fresh = np.zeros(self.x.shape)                            # a fresh start here:
            fresh[..., 0] = y_bm                                      # level prior y_k
            self.x = np.where(change[..., None, :, None], fresh, self.x)
            self.P = np.where(change[..., None, :, None, None], self._P0_bm, self.P)
            self.count = np.where(change, 0.0, self.count)
            self.prior_share = np.where(change[..., None, :], 1.0, self.prior_share)
            self.early = np.where(change[..., None, :], 0.0, self.early)
            self.half_periods = np.where(change[..., None], 0.0, self.half_periods)
            self.origin = np.where(change[..., None], np.nan, self.origin)   # the new start
            self.vague = np.where(self._pick(change)[..., None], 0.0, self.vague)   # (StepRule)


def _int(value):
    """Return a 0-d count or index as int (one run), an array unchanged (a batch)."""
    return int(value) if np.ndim(value) == 0 else value
