"""Exceptions of rlses_ros (all subclass built-ins, as in python-control)."""

__all__ = ['RlsesError', 'ParameterRangeError', 'DimensionError']


class RlsesError(Exception):
    """Base class of rlses_ros errors."""


class ParameterRangeError(RlsesError, ValueError):
    """A hyperparameter is outside its allowed range; the message names both."""


class DimensionError(RlsesError, ValueError):
    """Vectors whose lengths must agree do not."""
