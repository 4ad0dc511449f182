"""
How a metric is shown: its unit, the scale of its value and 'never' for a time that never came.

One table (:data:`METRIC_UNITS`) for ``rlses report``, the summary of ``rlses run`` and the
demo; a metric it does not list (a new one) is shown by its name: ``*_time`` in s,
``*_in_band`` / ``*share*`` as a percentage, anything else as a plain number.  The JSON
outputs keep the raw values (seconds, fractions).
"""

import math
from typing import Any, Tuple

__all__ = ['METRIC_UNITS', 'unit_of', 'format_metric', 'header']

#: metric -> (unit shown, factor applied to the value)
METRIC_UNITS = {
    'steps': ('', 1.0), 'duration': ('s', 1.0),
    'settle_time': ('s', 1.0), 'final_error': ('θ', 1.0), 'y_loss': ('%', 100.0),
    'iae': ('θ s', 1.0),
    'stop_time': ('s', 1.0), 'stop_distance': ('m', 1.0), 'distance_ratio': ('', 1.0),
    'ideal_distance': ('m', 1.0), 'slip_settle_time': ('s', 1.0),
    'slip_estimate_settle_time': ('s', 1.0), 'slip_in_band': ('%', 100.0),
    'resettle_time': ('s', 1.0), 'time_in_band': ('%', 100.0), 'tracking_rmse': ('θ', 1.0),
    'max_excursion': ('θ', 1.0),
}


def unit_of(name: str) -> Tuple[str, float]:
    """Return (unit, factor) of a metric, guessed from its name when it is not listed."""
    if name in METRIC_UNITS:
        return METRIC_UNITS[name]
    if name.endswith('_time'):
        return 's', 1.0
    if name.endswith('_in_band') or 'share' in name or 'fraction' in name:
        return '%', 100.0
    return '', 1.0


def _is_time(name: str) -> bool:
    return unit_of(name)[0] == 's' and name != 'duration'


def format_metric(name: str, value: Any, unit: bool = True) -> str:
    """
    Return a metric value for people: 4 significant digits, scaled, with its unit.

    None is 'never' for a time (it never happened) and '-' otherwise (not defined for the
    run); NaN is '-'; a list is shown entry by entry.
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return 'never' if _is_time(name) else '-'
    if isinstance(value, (list, tuple)):              # a vector such as theta_hat_final
        return '[' + ', '.join(format_metric(name, v, unit=False) for v in value) + ']'
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    symbol, factor = unit_of(name)
    if isinstance(value, int) and factor == 1.0:
        text = str(value)
    else:
        text = f'{value * factor:.4g}'
    return f'{text} {symbol}' if unit and symbol else text


def header(name: str) -> str:
    """Return a column header: the metric name and its unit in parentheses."""
    symbol = unit_of(name)[0]
    return f'{name} ({symbol})' if symbol else name
