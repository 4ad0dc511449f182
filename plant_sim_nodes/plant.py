"""
Common plant interface shared by the offline simulator and the plant nodes.

A plant is a pure model (``update(t, x, u, params)`` / ``output(t, x, u, params)`` in the
style of python-control) wrapped by :class:`Plant`, which holds the state, the seeded noise
stream and the lockstep step semantics used everywhere in rlses_ros:

1. ``measure(t_k, theta_k)`` returns the measured output y_k (with noise) and the ground
   truth of step k (a dict whose first key is ``y_true``);
2. ``advance(t_k, theta_k, dt)`` moves the state from t_k to t_k + dt with theta_k held.

The noise stream is ``numpy.random.default_rng(seed)``, one ``standard_normal()`` draw per
``measure`` call, so the same seed gives the same sequence in every process.

Batches: a plant class with ``stack`` (see :mod:`rlses_ros.core.stacking`) holds B runs in
one object, its state and parameters with a leading axis, so the batch simulator
(:mod:`rlses_ros.core.batch`) steps them in one call; its noise comes from
:class:`NoiseStreams`, the B runs' own generators, drawn in blocks (a block of a
generator's ``standard_normal(size)`` is exactly its next draws one at a time).
"""

import numpy as np
from rlses_ros.core.errors import PlantParameterError
from rlses_ros.core.params import ParamSpec
from rlses_ros.core.stacking import plain, stack_like

__all__ = ['Plant', 'PlantParameterError', 'PLANT_PARAMS', 'NoiseStreams', 'stack_plants']

#: parameters every plant declares besides the common ones (theta0, sample_time, ...)
PLANT_PARAMS = [
    ParamSpec('noise_sigma', 0.0, 'standard deviation of the Gaussian measurement noise',
              low=0.0),
    ParamSpec('seed', 0, 'seed of the noise stream', 'int', low=0, high=2 ** 31 - 1),
    ParamSpec('duration', 10.0, 'length of the run in simulation seconds (0: until stopped)',
              low=0.0),
]


class NoiseStreams:
    """The noise streams of B runs: ``standard_normal()`` returns one draw of each, (B,)."""

    def __init__(self, generators, block=256):
        self.generators = list(generators)
        self.block = int(block)
        self.buffer = None
        self.position = self.block

    def standard_normal(self):
        """Return the next draw of every stream (exactly their one-at-a-time sequence)."""
        if self.position >= self.block:
            self.buffer = np.stack([g.standard_normal(self.block) for g in self.generators],
                                   axis=1)
            self.position = 0
        self.position += 1
        return self.buffer[self.position - 1]


def stack_plants(plants, arrays=(), shared=()):
    """
    Return B plants of one class as one (see :mod:`rlses_ros.core.stacking`).

    The noise level and ``arrays`` gain a leading axis, ``shared`` must be equal, and the
    noise comes from :class:`NoiseStreams` of the plants' own generators.
    """
    out = stack_like(plants, arrays=('noise_sigma',) + tuple(arrays),
                     shared=('dimension',) + tuple(shared))
    out.rng = NoiseStreams([p.rng for p in plants])
    return out


class Plant:
    """
    Base class of the simulated plants.

    Subclasses set :attr:`dimension` (the length of theta they accept) and implement
    :meth:`_measure_true`, :meth:`advance` and :meth:`optimum`.
    """

    #: names of the ground-truth fields after ``y_true`` (for ``plant_state`` and export)
    state_fields = ()

    def __init__(self, noise_sigma=0.0, seed=0, dimension=1):
        if not np.isfinite(noise_sigma) or noise_sigma < 0.0:
            raise PlantParameterError(
                f'noise_sigma: {noise_sigma!r} is out of range: must be >= 0')
        self.noise_sigma = float(noise_sigma)
        self.seed = int(seed)
        self.dimension = int(dimension)
        self.rng = np.random.default_rng(self.seed)

    def reset(self, seed=None):
        """Restore the initial state and restart the noise stream."""
        if seed is not None:
            self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def state(self):
        """Return what evolves during a run (the noise stream; subclasses add their state)."""
        return {'rng': self.rng}

    def set_state(self, state):
        """Continue from :meth:`state` of a plant of the same kind (a parameter change)."""
        self.rng = state['rng']

    # -- lockstep semantics ---------------------------------------------------------------
    def measure(self, t, theta):
        """Return ``(y_measured, truth)`` for step time ``t`` with parameter ``theta`` applied."""
        truth = self._measure_true(t, np.asarray(theta, dtype=float))
        noise = self.noise_sigma * self.rng.standard_normal()
        return self._add_noise(truth, noise), truth

    def _add_noise(self, truth, noise):
        """Measured output from the truth and one standard noise sample (scaled)."""
        return plain(truth['y_true'] + noise)

    def _measure_true(self, t, theta):
        raise NotImplementedError

    def advance(self, t, theta, dt):
        """Move the state from ``t`` to ``t + dt`` with ``theta`` held (static maps: no-op)."""

    def steady_output(self, t, u):
        """
        Return the noise-free output at equilibrium with input ``u`` held (the map y = h(u)).

        What an ES loop climbs; its gradient is the true gradient the estimators estimate
        (``rlses plot`` draws it).  None: unknown for this plant.
        """
        return None

    @property
    def done(self):
        """Return True once the experiment is over (the ABS wheel has stopped)."""
        return False

    def optimum(self):
        """Return ``(theta_star, y_star)`` as (numpy array, float), or (None, None)."""
        raise NotImplementedError

    def info(self):
        """Return a JSON-able dict describing the plant (published on ``plant_info``)."""
        theta_star, y_star = self.optimum()
        return {
            'kind': type(self).__name__,
            'theta_star': None if theta_star is None else [float(v) for v in theta_star],
            'y_star': None if y_star is None else float(y_star),
            'state_fields': list(self.state_fields),
        }
