"""
Scenario files: one standard ROS 2 parameter file for every node of a run.

A scenario holds sections ``/**`` (shared by all nodes), ``plant``, ``estimator``,
``controller``, ``recorder`` and ``rlses_run`` (which executables `rlses run` starts), each
``name: ros__parameters: {...}``.  The same file is passed as ``--params-file`` to every
node; this module reads it for the CLI and the offline simulator.  Values given on the
command line (``--set NODE.PARAM=VALUE``) are parsed with ``yaml.safe_load`` (no code is
ever evaluated).
"""

import copy
from dataclasses import dataclass, field
import os

import yaml

from .errors import ScenarioError, UnknownParameterError
from .params import check_known, closest

__all__ = ['Scenario', 'load_scenario', 'parse_set', 'NODE_NAMES', 'ScenarioError',
           'RUN_SECTION', 'RUN_DEFAULTS', 'OWN_SYSTEM', 'check_names']

#: node names of a run (the sections of a scenario file); the adapters replace the plant in
#: a run against your own system (``rlses_run: plant: none``)
NODE_NAMES = ('plant', 'estimator', 'controller', 'recorder', 'y_from_topic',
              'theta_to_params')
RUN_SECTION = 'rlses_run'
RUN_DEFAULTS = {'plant': 'static_map_plant', 'estimator': 'rls_estimator'}
#: ``rlses_run: plant: none``: no simulated plant, the adapters and your running system
OWN_SYSTEM = 'none'


@dataclass
class Scenario:
    """A parsed scenario: its text, its sections and command-line overrides."""

    text: str
    sections: dict
    path: str = ''
    overrides: list = field(default_factory=list)

    @property
    def name(self):
        """Return the file name without extension."""
        return os.path.splitext(os.path.basename(self.path))[0] if self.path else 'scenario'

    def params(self, node):
        """Return the parameters node ``node`` receives: ``/**``, then its own section."""
        out = {}
        for key in ('/**', node, '/' + node):
            out.update(self.sections.get(key, {}))
        return out

    def run_config(self):
        """Return the ``rlses_run`` section with defaults (which executables to start)."""
        out = dict(RUN_DEFAULTS)
        out.update(self.sections.get(RUN_SECTION, {}))
        return out

    @property
    def own_system(self):
        """Return True for a run against your own system (``rlses_run: plant: none``)."""
        return self.run_config()['plant'] == OWN_SYSTEM

    def with_overrides(self, assignments):
        """Copy with ``NODE.PARAM=VALUE`` strings (or (node, param, value) tuples) applied."""
        new = Scenario(self.text, copy.deepcopy(self.sections), self.path, list(self.overrides))
        for item in assignments:
            node, param, value = parse_set(item) if isinstance(item, str) else item
            new.sections.setdefault(node, {})[param] = value
            new.overrides.append((node, param, value))
        return new


def parse_set(text):
    """Parse ``NODE.PARAM=VALUE`` into (node, param, value); VALUE is YAML (safe_load)."""
    if '=' not in text:
        raise ScenarioError(f'--set {text!r}: must be NODE.PARAM=VALUE')
    key, raw = text.split('=', 1)
    if '.' not in key:
        raise ScenarioError(f'--set {text!r}: must be NODE.PARAM=VALUE (e.g. plant.seed=3)')
    node, param = key.rsplit('.', 1)
    if node not in NODE_NAMES + ('/**', RUN_SECTION) or not param:
        raise ScenarioError(f'--set {text!r}: NODE must be one of '
                            f'{list(NODE_NAMES) + ["/**", RUN_SECTION]}')
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ScenarioError(f'--set {text!r}: VALUE is not valid YAML: {exc}') from None
    return node, param, value


def load_scenario(path_or_text, text=False):
    """Read a scenario file (or YAML text with ``text=True``)."""
    if text:
        body, path = path_or_text, ''
    else:
        path = os.path.abspath(path_or_text)
        try:
            with open(path, encoding='utf-8') as f:
                body = f.read()
        except OSError as exc:
            raise ScenarioError(f'scenario {path_or_text!r}: cannot be read: {exc}') from None
    try:
        data = yaml.safe_load(body) or {}
    except yaml.YAMLError as exc:
        raise ScenarioError(f'scenario {path or "<text>"}: not valid YAML: {exc}') from None
    if not isinstance(data, dict):
        raise ScenarioError(f'scenario {path or "<text>"}: must be a mapping of node sections')
    sections = {}
    for node, body_ in data.items():
        if not isinstance(body_, dict) or 'ros__parameters' not in body_:
            raise ScenarioError(f'scenario {path or "<text>"}: section {node!r} must be '
                                f'"{node}: ros__parameters: {{...}}"')
        sections[str(node)] = dict(body_['ros__parameters'] or {})
    return Scenario(body, sections, path)


def _bare(section):
    return section[1:] if section.startswith('/') and section != '/**' else section


def check_names(scenario, executables):
    """
    Raise UnknownParameterError for a parameter name that no node of the run declares.

    ``executables``: {node name: Executable} of the run.  A key of a node's section must be
    declared by that node; a ``/**`` key by at least one node of the run; ``rlses_run``
    holds only the names of :data:`RUN_DEFAULTS`.  A section named like a misspelt node
    (``controler``) is an error too; sections of other nodes (your own) are left alone.
    """
    sections = {_bare(k): v for k, v in scenario.sections.items()}
    check_known(sections.get(RUN_SECTION, {}), RUN_DEFAULTS, RUN_SECTION)
    everyone = set().union(*(e.names for e in executables.values())) if executables else set()
    check_known(sections.get('/**', {}), everyone, '/**')
    for node, params in sections.items():
        if node in ('/**', RUN_SECTION):
            continue
        if node in executables:
            check_known(params, executables[node].names, node)
            continue
        if node in NODE_NAMES:
            continue                  # a node this run does not start (e.g. no recorder)
        near = closest(node, list(executables) + [RUN_SECTION])
        if near is not None:
            raise UnknownParameterError(
                f'section {node!r}: is not a node of this run: did you mean {near!r}? '
                f'(nodes: {sorted(executables)})')
