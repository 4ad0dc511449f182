"""
Many offline runs at once (first version: one after the other).

:func:`simulate_batch` returns what :func:`~rlses_ros.core.simulator.simulate` returns for
each run, or the exception that run raised.
"""

import numpy as np

from .simulator import simulate

__all__ = ['simulate_batch']


def simulate_batch(items):
    """Simulate ``items`` ((scenario, seed, duration) each); return RunData or Exception each."""
    out = []
    for scenario, seed, duration in items:
        try:
            with np.errstate(all='ignore'):
                out.append(simulate(scenario, seed, duration))
        except Exception as exc:   # noqa: BLE001 (each run reports its own failure)
            out.append(exc)
    return out
