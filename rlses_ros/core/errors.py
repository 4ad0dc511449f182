"""
Exceptions of rlses_ros: one hierarchy under :class:`RlsesError`.

Each also subclasses the built-in it refines (as in python-control), so callers that catch
``ValueError`` keep working.
"""

__all__ = ['RlsesError', 'ParameterRangeError', 'DimensionError', 'UnknownParameterError',
           'PlantParameterError', 'ScenarioError', 'RecordError', 'TypeNotFoundError']


class RlsesError(Exception):
    """Base class of rlses_ros errors."""


class ParameterRangeError(RlsesError, ValueError):
    """A hyperparameter is outside its allowed range; the message names both."""


class DimensionError(RlsesError, ValueError):
    """Vectors whose lengths must agree do not."""


class UnknownParameterError(RlsesError, ValueError):
    """A parameter name that no executable of the run declares (a misspelling)."""


class PlantParameterError(ParameterRangeError):
    """A plant parameter is outside its allowed range."""


class ScenarioError(RlsesError, ValueError):
    """A scenario file or a --set override is malformed."""


class RecordError(RlsesError):
    """A run record cannot be written or read."""


class TypeNotFoundError(RecordError, LookupError):
    """A message type (class or ``.msg`` definition) cannot be found."""
