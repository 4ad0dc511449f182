"""
The per-step record of a run: one type for the offline simulator and for MCAP records.

:class:`RunData` holds one row per plant step (python-control's ``TimeResponseData`` in
spirit): the time line, the measured and the true output, theta, theta_hat and the
estimator output, the plant's ground-truth fields, the plant description (optimum and
constants) and the run's metadata.  :func:`rlses_ros.core.simulator.simulate` returns one;
:func:`rlses_ros.records.arrays.run_data` builds one from a record; the metrics of
:mod:`rlses_ros.analysis.metrics` take either.
"""

from dataclasses import dataclass, field
from typing import Any, Dict, List

import numpy as np

__all__ = ['RunData']


@dataclass
class RunData:
    """
    Per-step arrays of one run.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Step time in s.
    y, y_true : ndarray, shape (K,)
        Measured and noise-free output.
    theta, theta_hat, gradient : ndarray, shape (K, N)
        Applied parameter, estimate and the estimator's output.
    plant : dict
        Plant field (``plant_state`` names except ``y_true``) -> array (K,).
    plant_info : dict
        Plant description: ``theta_star``, ``y_star``, model constants.
    run_info : dict
        Run metadata (records: the ``rlses_run`` metadata; offline: mode, parameters).
    names : list of str
        Component names of theta.
    stamps : ndarray of int64, shape (K,)
        Step stamps in ns (records: header stamps; offline: k * T in ns).
    gradient_estimate : ndarray, shape (K, N), optional
        The gradient estimate h_theta itself, where ``gradient`` is the estimator's output
        (the Newton step with ``output: newton``); NaN where not recorded.

    """

    t: np.ndarray
    y: np.ndarray
    y_true: np.ndarray
    theta: np.ndarray
    theta_hat: np.ndarray
    gradient: np.ndarray
    plant: Dict[str, np.ndarray]
    plant_info: Dict[str, Any]
    run_info: Dict[str, Any] = field(default_factory=dict)
    names: List[str] = field(default_factory=list)
    stamps: np.ndarray = None
    gradient_estimate: np.ndarray = None

    def __len__(self):
        """Return the number of steps."""
        return len(self.t)

    @property
    def dimension(self):
        """Return N, the number of components of theta."""
        return self.theta.shape[1]

    @property
    def params(self):
        """Return the resolved parameters of every node ({} if unknown)."""
        params = self.run_info.get('parameters')
        return params if isinstance(params, dict) else {}

    @property
    def theta_star(self):
        """Return the known maximiser (array) or None."""
        ts = self.plant_info.get('theta_star')
        return None if ts is None else np.asarray(ts, dtype=float)

    @property
    def y_star(self):
        """Return the known maximum or None."""
        return self.plant_info.get('y_star')
