"""
The registry of executables: name -> (parameter table, builder of the core object).

One place answers "which parameters does executable X declare, and how is its core built",
for the nodes, the offline simulator, ``rlses params`` and the README generator.  The ES
core's executables (the controller and the estimators) are listed here; every other
executable registers itself through an entry point, the built-in ones exactly like a
user's plug-in would:

- group ``rlses_ros.plants``: plants (``static_map_plant``, ``dynamic_plant``,
  ``abs_wheel_plant``, from :mod:`plant_sim_nodes`), each an :class:`Executable` with
  ``role='plant'`` and a builder that returns a plant model;
- group ``rlses_ros.nodes``: the other ROS executables (recorder, player, adapters), each
  an :class:`Executable` without a builder.

So nothing in :mod:`rlses_ros` imports :mod:`plant_sim_nodes`.
"""

from dataclasses import dataclass
import importlib.metadata
from typing import Callable, Optional, Tuple

from . import controller, demod, newton_demod, rls_estimator
from .errors import RlsesError
from .pairing import PAIRING_PARAMS
from .params import closest, COMMON, NODE_MACHINERY, ParamSpec, resolve

__all__ = ['Executable', 'CORE', 'PLANT_GROUP', 'NODE_GROUP', 'executable', 'executables',
           'resolve_params', 'build', 'ESTIMATOR_KINDS']

#: entry point group of the plants
PLANT_GROUP = 'rlses_ros.plants'
#: entry point group of the other ROS executables (recorder, player, adapters)
NODE_GROUP = 'rlses_ros.nodes'


@dataclass(frozen=True)
class Executable:
    """
    One executable: its name, role, parameter table and the builder of its core object.

    ``specs`` are its own parameters; an ES node (``es_node``) also declares
    :data:`~rlses_ros.core.params.COMMON` and
    :data:`~rlses_ros.core.params.NODE_MACHINERY` (:attr:`all_specs`).  ``build`` turns
    resolved parameters into the core object (controller, estimator or plant model).
    """

    name: str
    role: str
    specs: Tuple[ParamSpec, ...]
    build: Optional[Callable] = None
    summary: str = ''
    es_node: bool = True

    @property
    def all_specs(self):
        """Return every parameter the node declares, in declaration order."""
        if not self.es_node:
            return list(self.specs)
        own = {s.name for s in self.specs}
        return [s for s in COMMON if s.name not in own] + list(self.specs) + list(
            NODE_MACHINERY)

    def resolve(self, overrides, node=''):
        """Return this executable's parameters: defaults updated by ``overrides``, validated."""
        return resolve(self.all_specs, overrides, node)

    @property
    def names(self):
        """Return the set of declared parameter names."""
        return {s.name for s in self.all_specs}


#: the ES core's executables
CORE = {
    'es_controller': Executable(
        'es_controller', 'controller', tuple(controller.PARAMS), controller.build,
        "theta_hat' = k h_theta, theta = theta_hat + S(t) (eqs. miso_controllaw, miso)"),
    'rls_estimator': Executable(
        'rls_estimator', 'estimator', tuple(rls_estimator.PARAMS + PAIRING_PARAMS),
        rls_estimator.build,
        "the paper's RLS gradient estimator (model 'linear') or the local quadratic RLS "
        "with Newton output (model 'quadratic')"),
    'demod_estimator': Executable(
        'demod_estimator', 'estimator', tuple(demod.PARAMS + PAIRING_PARAMS), demod.build,
        'classical high-pass / demodulate / low-pass estimator (eqs. MISO, grad1, grad2)'),
    'newton_demod_estimator': Executable(
        'newton_demod_estimator', 'estimator', tuple(newton_demod.PARAMS + PAIRING_PARAMS),
        newton_demod.build,
        'Newton-based ES (Ghaffari, Krstic & Nesic 2012): gradient and Hessian by '
        'demodulation, inverse Hessian by a Riccati filter; publishes the step -Gamma G'),
}

#: estimators of the core
ESTIMATOR_KINDS = tuple(k for k, e in CORE.items() if e.role == 'estimator')

_loaded = {}


def _entry_points(group):
    if group not in _loaded:
        found = {}
        for entry in importlib.metadata.entry_points(group=group):
            found.setdefault(entry.name, entry)
        _loaded[group] = found
    return _loaded[group]


def _load(entry):
    value = entry.load()
    if not isinstance(value, Executable):
        raise RlsesError(f'entry point {entry.name} = {entry.value}: is not an Executable')
    return value


def executables(role=None):
    """Return {name: Executable} of every registered executable (of ``role``)."""
    found = dict(CORE)
    for group in (PLANT_GROUP, NODE_GROUP):
        for name, entry in _entry_points(group).items():
            found.setdefault(name, _load(entry))
    return {k: v for k, v in found.items() if role is None or v.role == role}


def executable(name, role=None):
    """
    Return the Executable called ``name``; raise naming the known ones (of ``role``).

    Only the entry point of that name is loaded, so looking up a plant imports no ROS.
    """
    found = CORE.get(name)
    if found is None:
        for group in (PLANT_GROUP, NODE_GROUP):
            entry = _entry_points(group).get(name)
            if entry is not None:
                found = _load(entry)
                break
    if found is None or (role is not None and found.role != role):
        known = sorted(CORE) + sorted(_entry_points(PLANT_GROUP)) + sorted(
            _entry_points(NODE_GROUP))
        if role is not None:
            known = sorted(executables(role))
        near = closest(name, known)
        hint = f' (did you mean {near!r}?)' if near else ''
        what = f'a {role} executable' if role else 'an executable'
        raise RlsesError(f'{name!r} is not {what}{hint}: must be one of {known}')
    return found


def resolve_params(kind, overrides, node=''):
    """Return the validated parameters of executable ``kind`` with ``overrides`` applied."""
    return executable(kind).resolve(overrides, node)


def build(kind, params):
    """Build the core object of executable ``kind`` from resolved ``params``."""
    return executable(kind).build(params)
