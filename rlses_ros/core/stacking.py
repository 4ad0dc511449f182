r"""
Cores with a leading batch axis: the helpers that let one implementation serve both.

A core object (filter, dither, controller, estimator, plant) holds its state and its
parameters as arrays.  Built for one run they have their natural shapes (theta: (N,));
:func:`stack_like` builds the same class from B cores of one *layout* (equal
:meth:`batch_key`), every array gaining a leading axis of length B.  The methods of the
core are written for both (``...`` indexing, reductions over the last axes), so the batch
simulator (:mod:`rlses_ros.core.batch`) runs B runs through the very code a node runs.

Bit for bit: every operation used on a row is either elementwise (IEEE arithmetic, the
same ufunc loop) or one of the products below, computed by ``matmul`` one matrix at a time,
so a row of a stack gets exactly the numbers of the single core.  :func:`vecdot` and
:func:`matvec` also give exactly what ``a @ b`` gives for 1-D operands, so single runs keep
their values.
"""

import numpy as np

__all__ = ['stack_like', 'stacked', 'vecdot', 'matvec', 'count', 'plain', 'batch_key']


def vecdot(a, b):
    r"""Return :math:`a^T b` over the last axis (``a @ b`` for 1-D a, b), bit for bit."""
    return np.matmul(np.asarray(a)[..., None, :], np.asarray(b)[..., :, None])[..., 0, 0]


def matvec(A, x):
    r"""Return :math:`A x` over the last axes (``A @ x`` for 2-D A, 1-D x), bit for bit."""
    return np.matmul(A, np.asarray(x)[..., None])[..., 0]


def count(counter, flags):
    """Return ``counter`` + 1 where any of ``flags`` (last axis) holds: int, or array per run."""
    hit = np.any(flags, axis=-1)
    if np.ndim(hit) == 0:
        return counter + int(hit)
    return counter + hit.astype(np.int64)


def plain(value):
    """Return a 0-d value as float (single runs), an array unchanged (a batch)."""
    return float(value) if np.ndim(value) == 0 else value


def stacked(values, trailing=0):
    """
    Stack per-run values into one array with a leading batch axis.

    ``trailing``: the number of axes the value must have per run (scalars get new axes of
    length 1 so they broadcast against per-run vectors).
    """
    arr = np.stack([np.asarray(v, dtype=float) for v in values])
    while arr.ndim < trailing + 1:
        arr = arr[..., None]
    return arr


def stack_like(cores, arrays=(), shared=(), children=()):
    """
    Return a new object of the class of ``cores[0]`` holding all of them as one batch.

    ``arrays``: attribute names stacked with a leading axis (name or (name, trailing
    axes)); ``shared``: attributes that must be equal in every core, copied; ``children``:
    attributes that are cores themselves, stacked with their own ``stack``.  Everything
    else is copied from the first core.
    """
    first = cores[0]
    out = object.__new__(type(first))
    out.__dict__.update(first.__dict__)
    for spec in arrays:
        name, trailing = (spec, 0) if isinstance(spec, str) else spec
        out.__dict__[name] = stacked([c.__dict__[name] for c in cores], trailing)
    for name in shared:
        values = [c.__dict__[name] for c in cores]
        if any(not _equal(values[0], v) for v in values[1:]):
            raise ValueError(f'{name}: differs between the cores: they cannot be stacked')
    for name in children:
        parts = [c.__dict__[name] for c in cores]
        out.__dict__[name] = type(parts[0]).stack(parts)
    out.batch = len(cores)
    return out


def _equal(a, b):
    try:
        return bool(np.array_equal(a, b))
    except (TypeError, ValueError):
        return a == b


def batch_key(core):
    """Return the layout key of a core (equal keys stack), or None if it cannot be stacked."""
    method = getattr(core, 'batch_key', None)
    if method is None or not hasattr(type(core), 'stack'):
        return None
    return method()
