"""
Parameter specifications: what a parameter is called, its default, type and allowed range.

Each executable declares its own table of :class:`ParamSpec` next to its code (the core
objects in :mod:`rlses_ros.core`, the plants in :mod:`plant_sim_nodes`, the recorder and
player in :mod:`rlses_ros.nodes`); :mod:`rlses_ros.core.registry` maps executable names to
those tables.  The ROS nodes declare the parameters with a ``ParameterDescriptor`` built
from the spec (description, allowed range) and check every value, at start and at run time,
with :func:`validate`; the offline simulator resolves scenarios with the same tables, so a
scenario means the same thing with and without ROS.

Two tables are shared: :data:`COMMON` (the timeline and the dimension: every ES node
declares them, a scenario puts them under ``/**``) and :data:`NODE_MACHINERY` (how a node
process runs: executor, diagnostics period, start gate; the simulator accepts and ignores
them).
"""

from dataclasses import dataclass
import difflib
import math

from .errors import ParameterRangeError, UnknownParameterError
from .limits import MAX_DIMENSION

__all__ = ['ParamSpec', 'COMMON', 'NODE_MACHINERY', 'ROS_BUILTIN', 'validate', 'resolve',
           'check_known', 'closest', 'parse_start_gate']


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: name, default, type, allowed range and a description.

    ``kind`` is one of ``double``, ``double_array``, ``number_or_array`` (a number or a
    list of numbers), ``int``, ``string``, ``bool``, ``string_array``.  ``low``/``high``
    bound numbers (each entry of a list); ``low_open`` makes the lower bound strict.
    ``choices`` lists the allowed values (strings, or numbers such as ``(1, -1)``).
    ``read_only`` parameters cannot change while a node runs (they fix the timeline or the
    dimension).  ``max_items`` bounds the length of a list.
    """

    name: str
    default: object
    description: str
    kind: str = 'double'
    low: float = None
    high: float = None
    low_open: bool = False
    choices: tuple = ()
    read_only: bool = False
    max_items: int = None

    def range_text(self, items=True):
        """Human text of the allowed range ('> 0', "one of 'a', 'b'"; lists: their length)."""
        if self.choices:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        parts = []
        if self.low is not None:
            parts.append(('> ' if self.low_open else '>= ') + f'{self.low:g}')
        if self.high is not None:
            parts.append(f'<= {self.high:g}')
        if self.max_items is not None and items:
            parts.append(f'at most {self.max_items} entries')
        return ' and '.join(parts) if parts else 'any value'

    def closed_range(self):
        """Return (low, high) if the range is closed ([low, high], both given), else None."""
        if self.kind not in ('double', 'int') or self.low is None or self.high is None \
                or self.low_open:
            return None
        return self.low, self.high


def _num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def validate(spec, value, node=''):
    """
    Return ``value`` converted to the spec's type, or raise ParameterRangeError.

    The message names the node, the parameter, the value and the allowed range.
    """
    where = f'{node}.{spec.name}' if node else spec.name

    def fail(why):
        raise ParameterRangeError(f'{where}: {value!r} {why}')

    def check_number(v):
        if not _num(v):
            fail(f'is not a number: must be {spec.range_text(items=False)}')
        v = float(v)
        if math.isnan(v) or math.isinf(v):
            rule = spec.range_text(items=False)
            fail('is out of range: must be finite' + (f' and {rule}' if rule != 'any value'
                                                      else ''))
        if spec.low is not None and (v < spec.low or (spec.low_open and v == spec.low)):
            fail(f'is out of range: must be {spec.range_text(items=False)}')
        if spec.high is not None and v > spec.high:
            fail(f'is out of range: must be {spec.range_text(items=False)}')
        if spec.choices and v not in spec.choices:
            fail(f'is not allowed: must be {spec.range_text(items=False)}')
        return v

    k = spec.kind
    if value is None and k in ('double_array', 'string_array'):
        return []           # an empty list in a ROS 2 parameter file arrives as 'not set'
    if k == 'double':
        return check_number(value)
    if k in ('double_array', 'number_or_array'):
        if _num(value):
            if k == 'double_array':
                return [check_number(value)]
            return check_number(value)
        if not isinstance(value, (list, tuple)):
            fail(f'is not a list of numbers: must be a list with entries {spec.range_text()}')
        if spec.max_items is not None and len(value) > spec.max_items:
            raise ParameterRangeError(f'{where}: has {len(value)} entries: must have at most '
                                      f'{spec.max_items}')
        return [check_number(v) for v in value]
    if k == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                fail(f'is not an integer: must be {spec.range_text()}')
        check_number(value)
        return int(value)
    if k == 'bool':
        if not isinstance(value, bool):
            fail('is not a bool: must be true or false')
        return value
    if k == 'string':
        if not isinstance(value, str):
            fail('is not a string')
        if spec.choices and value not in spec.choices:
            fail(f'is not allowed: must be {spec.range_text()}')
        return value
    if k == 'string_array':
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            fail('is not a list of strings')
        return list(value)
    raise AssertionError(f'unknown kind {k}')  # pragma: no cover (table error)


def _p(*args, **kw):
    return ParamSpec(*args, **kw)


#: parameters every ES node of a run declares (put them under ``/**`` in a scenario)
COMMON = [
    _p('mode', 'lockstep', "'lockstep': step on simulation time as fast as possible; "
       "'realtime': wall-clock timers at `rate`", 'string', choices=('lockstep', 'realtime'),
       read_only=True),
    _p('sample_time', 0.01, 'simulation step T in s (lockstep) and the discretisation step',
       low=0.0, low_open=True, high=1.0, read_only=True),
    _p('rate', 100.0, 'timer rate in Hz in real-time mode', low=0.0, low_open=True,
       high=10000.0, read_only=True),
    _p('theta0', [0.0], 'initial theta_hat; its length sets the dimension N', 'double_array',
       read_only=True, max_items=MAX_DIMENSION),
    _p('stale_timeout', 0.5, 'real-time mode: inputs older than this (s) are stale',
       low=0.0, low_open=True),
]

#: EventsExecutor or SingleThreadedExecutor (parameter ``executor``)
EXECUTORS = ('events', 'single_threaded')

#: parameters of the node process itself, declared by every ES node besides its table
NODE_MACHINERY = [
    _p('diagnostics_period', 1.0, 'wall-time seconds between /diagnostics messages',
       low=0.0, low_open=True, high=3600.0),
    _p('executor', 'events', "rclpy executor: 'events' (EventsExecutor, faster) or "
       "'single_threaded' (SingleThreadedExecutor)", 'string', choices=EXECUTORS,
       read_only=True),
    _p('start_gate', [], "entries 'TOPIC:N': the node's first output waits until its "
       'publisher of TOPIC has at least N matched subscribers, so that observers such as the '
       'recorder miss nothing ([]: no wait)', 'string_array', read_only=True),
    _p('exit_when_done', True, 'lockstep: exit 0 once the last step of the run is through and '
       "every subscriber acknowledged this node's messages (false: keep running until "
       'stopped; `rlses run` sets false and stops the nodes itself)', 'bool'),
    _p('stall_timeout', 10.0, 'wall-time seconds without a new step (after step 0, before the '
       'last) after which the node reports ERROR on /diagnostics and `rlses run` ends the run '
       'with exit code 1 naming the stalled node (0: never)', low=0.0, high=86400.0),
]

#: parameters rclpy declares on every node (accepted in scenarios, never ours to check)
ROS_BUILTIN = ('use_sim_time', 'start_type_description_service')


def resolve(specs, overrides, node=''):
    """
    Return the defaults of ``specs`` updated by ``overrides``, each value validated.

    Keys of ``overrides`` that no spec names are not looked at here: a scenario's ``/**``
    section reaches every node; :func:`check_known` is where unknown names are caught.
    """
    out = {}
    for spec in specs:
        out[spec.name] = validate(spec, overrides.get(spec.name, spec.default), node)
    return out


def closest(name, candidates):
    """Return the candidate closest to ``name`` (a likely misspelling), or None."""
    match = difflib.get_close_matches(name, sorted(candidates), n=1, cutoff=0.7)
    return match[0] if match else None


def check_known(names, known, where):
    """
    Raise :class:`UnknownParameterError` for the first of ``names`` not in ``known``.

    The message names it, where it was found and the closest valid name.
    """
    known = set(known) | set(ROS_BUILTIN)
    for name in names:
        if name not in known:
            near = closest(name, known)
            hint = f': did you mean {near!r}?' if near else ''
            raise UnknownParameterError(
                f'{where}.{name}: is not a parameter of {where}{hint}')


def parse_start_gate(entries, node_name):
    """Return [(topic, N)] of ``start_gate`` entries 'TOPIC:N'; raise naming a bad one."""
    gate = []
    for entry in entries:
        topic, _, count = entry.rpartition(':')
        try:
            n = int(count)
        except ValueError:
            n = -1
        if not topic or not 0 <= n <= 100:
            raise ParameterRangeError(
                f"{node_name}.start_gate: {entry!r} is not allowed: must be 'TOPIC:N' with "
                'N an integer >= 0 and <= 100')
        gate.append((topic, n))
    return gate
