r"""
Plants that change: the optimum of a map moves, its output level steps or drifts.

Any map :math:`h(u, t)` of :mod:`plant_sim_nodes.maps` (a plug-in included) is evaluated as

.. math:: y = h(u - s(t), t) + o(t),

so its maximiser moves to :math:`\theta^*(t) = \theta^*_0 + s(t)` and its maximum to
:math:`y^*(t) = y^*_0 + o(t)` (SPEC section 11).  The shift :math:`s(t)`
(``optimum_shift_kind``, per component ``optimum_shift``, from ``optimum_shift_time``
:math:`t_s`) is

=========  ===========================================================
``none``   :math:`s = 0`
``step``   :math:`s = \Delta\,[t \ge t_s]`
``ramp``   :math:`s = \Delta\,(t - t_s)\,[t \ge t_s]` (Δ: rate per s)
``sine``   :math:`s = \Delta \sin(\omega (t - t_s))\,[t \ge t_s]`
           (ω: ``optimum_shift_frequency``, rad/s)
=========  ===========================================================

and the output change, from ``output_offset_time`` :math:`t_o`, is
:math:`o(t) = (o_1 + d\,(t - t_o))\,[t \ge t_o]` with ``output_offset`` :math:`o_1` (a step)
and ``output_drift`` d (per s).  With the defaults (no shift, no offset) the map is evaluated
exactly as without this module (u - 0 = u and y + 0 = y in floating point).
"""

import numpy as np
from rlses_ros.core.params import ParamSpec
from rlses_ros.core.stacking import stack_like

from .plant import PlantParameterError

__all__ = ['CHANGE_PARAMS', 'SHIFT_KINDS', 'PlantChange', 'change_arguments']

#: optimum_shift_kind values
SHIFT_KINDS = ('none', 'step', 'ramp', 'sine')

#: parameters of every map plant (static_map_plant, dynamic_plant): SPEC section 11
CHANGE_PARAMS = [
    ParamSpec('optimum_shift_kind', 'none', "how the optimum moves: 'none', 'step', 'ramp' or "
              "'sine' (theta*(t) = theta*_0 + s(t); the map is evaluated at u - s(t))",
              'string', choices=SHIFT_KINDS),
    ParamSpec('optimum_shift', [], 'per component: step size, ramp rate (per s) or sine '
              'amplitude of the optimum shift s(t) (one entry: every component)',
              'double_array'),
    ParamSpec('optimum_shift_time', 0.0, 'time (s) from which the optimum moves', low=0.0),
    ParamSpec('optimum_shift_frequency', 1.0, 'sine: frequency (rad/s) of the optimum shift',
              low=0.0, low_open=True),
    ParamSpec('output_offset', 0.0, 'step added to y from output_offset_time (a sensor '
              'offset; y_true and y_star include it)'),
    ParamSpec('output_drift', 0.0, 'drift of y per s from output_offset_time (y_true and '
              'y_star include it)'),
    ParamSpec('output_offset_time', 0.0, 'time (s) from which output_offset and output_drift '
              'act', low=0.0),
]


class PlantChange:
    """
    The optimum shift s(t) and the output change o(t) of a map plant.

    Parameters
    ----------
    dimension : int
        N, the length of u.
    kind : str
        One of :data:`SHIFT_KINDS`.
    shift : list
        Per-component size (1 or N entries; needed unless ``kind`` is 'none').
    shift_time, frequency : float
        t_s in s and the sine's omega in rad/s.
    offset, drift, offset_time : float
        o_1, d per s and t_o in s.

    """

    def __init__(self, dimension, kind='none', shift=(), shift_time=0.0, frequency=1.0,
                 offset=0.0, drift=0.0, offset_time=0.0):
        if kind not in SHIFT_KINDS:
            raise PlantParameterError(
                f'optimum_shift_kind: {kind!r} is not allowed: must be one of {SHIFT_KINDS}')
        self.kind = kind
        self.n = int(dimension)
        values = np.atleast_1d(np.asarray(shift if shift is not None else [], dtype=float))
        if kind == 'none':
            values = np.zeros(self.n)
        elif values.size == 1:
            values = np.full(self.n, values[0])
        if values.size != self.n or not np.all(np.isfinite(values)):
            raise PlantParameterError(
                f'optimum_shift: {values.tolist()} must have 1 or {self.n} finite entries '
                f'(the dimension) with optimum_shift_kind {kind!r}')
        self.shift = values
        self.shift_time = float(shift_time)
        self.frequency = float(frequency)
        if kind == 'sine' and not self.frequency > 0:
            raise PlantParameterError(
                f'optimum_shift_frequency: {frequency!r} is out of range: must be > 0')
        self.offset, self.drift = float(offset), float(drift)
        self.offset_time = float(offset_time)
        for name, value in (('optimum_shift_time', self.shift_time),
                            ('output_offset', self.offset), ('output_drift', self.drift),
                            ('output_offset_time', self.offset_time)):
            if not np.isfinite(value):
                raise PlantParameterError(f'{name}: {value!r} is out of range: must be finite')
        self.moves = kind != 'none'
        self.level_changes = self.offset != 0.0 or self.drift != 0.0

    def optimum_shift(self, t):
        """Return s(t), the shift of the maximiser at time t (array N, or (B, N) stacked)."""
        if not self.moves:
            return np.zeros(self.shift.shape)
        if np.ndim(self.shift_time):                                 # a batch: per row
            on = (t >= self.shift_time)[:, None]
            return np.where(on, self._shift(np.maximum(t - self.shift_time, 0.0)[:, None],
                                            self.frequency[:, None]), 0.0)
        if t < self.shift_time:
            return np.zeros(self.n)
        return self._shift(t - self.shift_time, self.frequency)

    def _shift(self, elapsed, frequency):
        if self.kind == 'step':
            return self.shift.copy()                                 # s = Delta
        if self.kind == 'ramp':
            return self.shift * elapsed                              # s = Delta (t - t_s)
        return self.shift * np.sin(frequency * elapsed)              # s = Delta sin(w(t-t_s))

    def output_change(self, t):
        """Return o(t), the change of the output level at time t (per row when stacked)."""
        if not self.level_changes:
            return 0.0
        if np.ndim(self.offset_time):                                # a batch: per row
            return np.where(t >= self.offset_time,
                            self.offset + self.drift * (t - self.offset_time), 0.0)
        if t < self.offset_time:
            return 0.0
        return self.offset + self.drift * (t - self.offset_time)     # o = o1 + d (t - t_o)

    def shifted_input(self, u, t):
        """Return u - s(t), where the unshifted map is evaluated."""
        return u - self.optimum_shift(t) if self.moves else u

    def shifted_output(self, y, t):
        """Return y + o(t)."""
        return y + self.output_change(t) if self.level_changes else y

    def batch_key(self):
        """Return what runs stacked together must share (the kind, which parts act)."""
        return (self.kind, self.moves, self.level_changes, self.n)

    @classmethod
    def stack(cls, changes):
        """Return B changes as one: every size and time gains a leading axis (B, ...)."""
        return stack_like(changes, arrays=('shift', 'shift_time', 'frequency', 'offset',
                                           'drift', 'offset_time'),
                          shared=('kind', 'moves', 'level_changes', 'n'))

    def info(self):
        """Return a JSON-able description of the change."""
        return {'optimum_shift_kind': self.kind, 'optimum_shift': self.shift.tolist(),
                'optimum_shift_time': self.shift_time,
                'optimum_shift_frequency': self.frequency, 'output_offset': self.offset,
                'output_drift': self.drift, 'output_offset_time': self.offset_time}


def change_arguments(p):
    """Return the :class:`PlantChange` keyword arguments of resolved plant parameters."""
    return {'kind': p['optimum_shift_kind'], 'shift': p['optimum_shift'],
            'shift_time': p['optimum_shift_time'], 'frequency': p['optimum_shift_frequency'],
            'offset': p['output_offset'], 'drift': p['output_drift'],
            'offset_time': p['output_offset_time']}
