"""
The definition of a sweep (pure): seeds, a grid of parameter values, the runs it makes.

A sweep is one scenario, fixed ``--set`` overrides, a duration, and the cartesian product
of its grid (``--grid NODE.PARAM=[v1, v2, ...]``, repeatable) with its seeds.  Every run is
fixed by the definition alone: its index (grid point major, seed minor), its seed and its
overrides; the partition of the runs into tasks (:func:`chunks`) by the definition and
the number of workers.  Where a run executes (which process, which machine, next to which
other runs) cannot change its numbers.

Cells: the value of a grid parameter in ``results.csv`` is :func:`cell` of it (a number as
Python's shortest repr, a list as ``[a, b]``, a string bare), which is also how a resumed
sweep recognises a run it already has.
"""

from dataclasses import dataclass, field
import hashlib
import itertools
from typing import List, Optional, Tuple

from rlses_ros.core.errors import RlsesError
from rlses_ros.core.scenario import parse_set

__all__ = ['SweepError', 'RunSpec', 'SweepDefinition', 'parse_seeds', 'parse_grid', 'cell',
           'chunks', 'chunk_size', 'DEFAULT_CHUNK']

#: runs per task at most (a task is simulated as one batch)
DEFAULT_CHUNK = 64
#: the largest number of seeds one --seeds argument may name
MAX_SEEDS = 1_000_000


class SweepError(RlsesError, ValueError):
    """A sweep definition or output folder that cannot be used; the message says why."""


def parse_seeds(text):
    """
    Return the seeds of ``--seeds``: ranges and lists, e.g. ``1-20``, ``1,3,7-9``, ``5``.

    Seeds are integers >= 0 (the plant's ``seed`` range); duplicates are an error, the
    order is kept.
    """
    seeds = []
    for part in str(text).replace(' ', '').split(','):
        if not part:
            raise SweepError(f'--seeds {text!r}: empty entry: must be like 1-20 or 1,3,5-7')
        lo, sep, hi = part.partition('-')
        try:
            first = int(lo)
            last = int(hi) if sep else first
        except ValueError:
            raise SweepError(f'--seeds {text!r}: {part!r} is not a seed or a range A-B of '
                             'integers >= 0') from None
        if last < first:
            raise SweepError(f'--seeds {text!r}: range {part!r} must count up (A <= B)')
        if last - first + len(seeds) >= MAX_SEEDS:
            raise SweepError(f'--seeds {text!r}: more than {MAX_SEEDS} seeds')
        seeds.extend(range(first, last + 1))
    if len(set(seeds)) != len(seeds):
        twice = sorted({s for s in seeds if seeds.count(s) > 1})
        raise SweepError(f'--seeds {text!r}: seed {twice[0]} is given twice')
    if any(s < 0 or s > 2 ** 31 - 1 for s in seeds):
        raise SweepError(f'--seeds {text!r}: seeds must be in [0, {2 ** 31 - 1}]')
    return seeds


def parse_grid(text):
    """Parse ``NODE.PARAM=[v1, v2, ...]`` into (node, param, values); VALUES is a YAML list."""
    node, param, values = parse_set(text)
    if not isinstance(values, list) or not values:
        raise SweepError(f'--grid {text!r}: must be NODE.PARAM=[v1, v2, ...] (a non-empty '
                         'YAML list)')
    cells = [cell(v) for v in values]
    if len(set(cells)) != len(cells):
        raise SweepError(f'--grid {text!r}: value {cells[0]} is given twice')
    return node, param, values


def cell(value):
    """Return the text of a value in results.csv: 0.5, [0.1, 0.2], linear, true."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(cell(v) for v in value) + ']'
    if value is None:
        return 'null'
    return str(value)


@dataclass(frozen=True)
class RunSpec:
    """
    One run of a sweep: fixed by the definition alone.

    ``index`` is its position in the definition (grid point major, seed minor), ``point``
    the index of its grid point, ``values`` its grid values (one per grid parameter),
    ``overrides`` the (node, param, value) tuples it applies after the sweep's ``--set``.
    """

    index: int
    point: int
    seed: int
    values: Tuple = ()
    overrides: Tuple = ()

    def key(self):
        """Return the run's identity in results.csv: (seed cell, grid value cells...)."""
        return (str(self.seed),) + tuple(cell(v) for v in self.values)


@dataclass
class SweepDefinition:
    """
    What a sweep runs: a scenario, ``--set`` overrides, a grid, seeds, duration and mode.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its text is what runs ship).
    seeds : list of int
        Noise seeds (``None``: the scenario's own seed, one run per grid point).
    grid : list of (node, param, values)
        Grid parameters in command-line order; the product is taken in that order (the
        last parameter varies fastest).
    sets : list of str
        ``--set NODE.PARAM=VALUE`` overrides applied to every run before the grid's.
    duration : float, optional
        Simulated seconds of each run (default: the scenario's).
    nodes : bool
        Run each through the node processes (``rlses run``) instead of offline.

    """

    scenario: object
    seeds: Optional[List[int]] = None
    grid: List[tuple] = field(default_factory=list)
    sets: List[str] = field(default_factory=list)
    duration: Optional[float] = None
    nodes: bool = False

    def __post_init__(self):
        names = [f'{n}.{p}' for n, p, _ in self.grid]
        for name in names:
            if names.count(name) > 1:
                raise SweepError(f'--grid {name}: is given twice')
        for text in self.sets:
            node, param, _ = parse_set(text)
            if f'{node}.{param}' in names:
                raise SweepError(f'--set {text!r}: {node}.{param} is also a --grid parameter')
            if (node, param) in (('plant', 'seed'), ('/**', 'seed')) and self.seeds:
                raise SweepError(f'--set {text!r}: the seed comes from --seeds')
        for node, param, _ in self.grid:
            if param == 'seed':
                raise SweepError(f'--grid {node}.{param}: use --seeds for the noise seed')

    @property
    def grid_names(self):
        """Return the grid parameters as column names ``NODE.PARAM``."""
        return [f'{n}.{p}' for n, p, _ in self.grid]

    @property
    def columns(self):
        """Return the identity columns of results.csv: seed, then the grid parameters."""
        return ['seed'] + self.grid_names

    def base(self):
        """Return the scenario with the sweep's ``--set`` overrides applied."""
        return self.scenario.with_overrides(self.sets)

    def scenario_seed(self):
        """Return the seed the scenario itself gives the plant (its default if none)."""
        from rlses_ros.core.simulator import build_run
        _, params = build_run(self.base(), None, self.duration)
        return params['plant']['seed']

    def points(self):
        """Return the grid points: tuples of values, the last parameter varying fastest."""
        return list(itertools.product(*(values for _, _, values in self.grid)))

    def runs(self):
        """Return every :class:`RunSpec` of the sweep in definition order."""
        seeds = self.seeds if self.seeds else [self.scenario_seed()]
        out = []
        for p, values in enumerate(self.points()):
            overrides = tuple((n, par, v) for (n, par, _), v in zip(self.grid, values))
            for seed in seeds:
                out.append(RunSpec(len(out), p, int(seed), tuple(values), overrides))
        return out

    def identity(self):
        """
        Return what a resumed sweep must share with the one that wrote the folder.

        The scenario text, ``--set``, duration, mode and the grid parameters (not their
        values, nor the seeds: a resumed sweep may add values and seeds).
        """
        return {'scenario_sha256': hashlib.sha256(self.scenario.text.encode()).hexdigest(),
                'set': list(self.sets), 'duration': self.duration,
                'mode': 'nodes' if self.nodes else 'offline', 'grid': self.grid_names}


def chunk_size(total, workers=None):
    """
    Return the runs per task for ``total`` runs on ``workers`` (default 2) workers.

    The fewest tasks of at most :data:`DEFAULT_CHUNK` runs whose number is a multiple of
    the workers, all of one size (to a run): a task is one batch, and a batch's CPU time
    per run falls with its size (its numpy calls per step are shared by its rows: tasks of
    12 runs cost twice the CPU per run of tasks of 24), so tasks are as large as allowed;
    and every worker gets as many tasks as every other, so that they finish together.
    """
    if total < 1:
        return 1
    w = max(1, workers or 2)
    tasks = w * -(-total // (w * DEFAULT_CHUNK))
    return max(1, -(-total // tasks))


def chunks(items, size=None, total=None, index=lambda item: item.index, workers=None):
    """
    Split ``items`` (runs, in definition order) into tasks of consecutive runs.

    The boundaries depend on the definition (``total`` runs, default ``len(items)``;
    ``index(item)``: a run's index in the definition) and ``workers`` alone: tasks of
    ``size`` runs (default :func:`chunk_size`), cut at multiples of ``size`` of the run
    index; so a resumed sweep keeps the boundaries of the first (the results do not depend
    on them: a batch equals its runs simulated alone).
    """
    total = len(items) if total is None else total
    if size is None:
        size = chunk_size(total, workers)
    out = {}
    for item in items:
        out.setdefault(index(item) // size, []).append(item)
    return [out[k] for k in sorted(out)]
