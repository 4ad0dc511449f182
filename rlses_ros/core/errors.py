"""
Exceptions of rlses_ros: one hierarchy under :class:`RlsesError`.

Each also subclasses the built-in it refines (as in python-control), so callers that catch
``ValueError`` keep working.
"""

__all__ = ['RlsesError', 'ParameterRangeError', 'DimensionError', 'UnknownParameterError',
           'PlantParameterError', 'ScenarioError', 'RecordError', 'TypeNotFoundError',
           'one_line']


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


def one_line(exc):
    """
    Return an exception as one line for a command's error message.

    ``OSError``: ``<file>: <reason>`` (no errno); others: their text with line breaks and
    runs of spaces collapsed (a YAML error spans several lines).
    """
    if isinstance(exc, OSError) and exc.strerror:
        where = exc.filename if exc.filename is not None else ''
        text = f'{where}: {exc.strerror}' if where != '' else exc.strerror
    else:
        text = str(exc) or type(exc).__name__
    return ' '.join(text.split())
