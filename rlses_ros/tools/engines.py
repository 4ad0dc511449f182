"""
Where a sweep's tasks run: a local pool of worker processes, or a Ray cluster.

Both engines (started on first use, stopped by ``close()``) take a function and a list of
tasks and yield ``(task index, result, error)``
as tasks finish, in whatever order they finish (and ``None`` after each :data:`HEARTBEAT`
seconds without one, so the caller can save and report); the caller puts results in order.  Neither
changes what a task computes: a task carries its whole definition (scenario text,
overrides, seeds) and returns metrics, so results do not depend on the engine.

- :class:`LocalEngine`: ``workers`` processes started with the ``spawn`` method (forking a
  process that runs DDS threads can deadlock), each ignoring SIGINT so that Ctrl-C reaches
  the sweep alone, which then stops the pool and keeps what finished.
- :class:`RayEngine`: every task a Ray task of one CPU (``ray.init(address=...)``; ``auto``:
  the cluster started on this host with ``ray start``; no address: a private cluster on
  loopback for this sweep, :class:`~rlses_ros.tools.raycluster.LocalRayCluster`).  Ray is an
  optional dependency (``pip install 'rlses_ros[ray]'``); rlses_ros must be installed on
  every node of the cluster.  A loopback address (``127.0.0.2:PORT``) also makes the driver
  use that address, so that no connection leaves the host.
"""

import importlib.metadata
import importlib.util
import ipaddress
import multiprocessing
import os
import signal
import socket
import time

from .child import arm_parent_death_signal
from .sweep_plan import SweepError

__all__ = ['LocalEngine', 'RayEngine', 'make_engine', 'ENGINES', 'HEARTBEAT']

ENGINES = ('local', 'ray')
#: seconds after which imap yields None when no task has finished
HEARTBEAT = 1.0
#: seconds :meth:`LocalEngine.start` waits at most for its workers to be ready
READY_TIMEOUT = 120.0


def _worker_start(ready=None, warm=None):
    """
    Start of a pool worker: Ctrl-C is the sweep's to handle; the worker dies with it.

    ``warm``: (func, arg), called once (the imports and first calls of a task, so that the
    worker's first task costs what every other does); then ``ready`` is released.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    arm_parent_death_signal()       # a sweep killed with SIGKILL leaves no worker behind
    if warm is not None:
        try:
            warm[0](warm[1])
        except Exception:   # noqa: BLE001, S110 (a failed warm-up only leaves it cold)
            pass
    if ready is not None:
        ready.release()


def _call(item):
    """Run ``func(task)`` in a worker; return (index, result, error text)."""
    func, index, task = item
    try:
        return index, func(task), None
    except Exception as exc:   # noqa: BLE001 (reported for every run of the task)
        return index, None, f'{type(exc).__name__}: {exc}'.splitlines()[0]


class LocalEngine:
    """A pool of ``workers`` local processes (``spawn`` start method)."""

    name = 'local'

    def __init__(self, workers=None):
        workers = (os.cpu_count() or 1) if workers is None else int(workers)
        if workers < 1:
            raise SweepError(f'--workers {workers}: must be >= 1')
        self.workers = workers
        self.pool = None

    def describe(self):
        """Return the engine's description for sweep.yaml."""
        return {'engine': self.name, 'workers': self.workers}

    def start(self, warm=None, timeout=READY_TIMEOUT):
        """
        Start the workers and return when every one is ready (started once, until close()).

        Each worker runs ``warm`` = (func, arg) first (:func:`_worker_start`), all of them
        at once: a worker that is still importing when the others take the first tasks
        would finish its share late, and a sweep of few tasks per worker waits for it.
        """
        if self.pool is not None:
            return
        ctx = multiprocessing.get_context('spawn')
        ready = ctx.Semaphore(0)
        self.pool = ctx.Pool(self.workers, initializer=_worker_start, initargs=(ready, warm))
        deadline = time.monotonic() + timeout
        for _ in range(self.workers):
            if not ready.acquire(timeout=max(0.0, deadline - time.monotonic())):
                break                    # (a worker that hangs: the tasks go to the others)

    def imap(self, func, tasks):
        """Yield (index, result, error) of ``func(task)`` for every task, as they finish."""
        if not tasks:
            return
        self.start()
        items = [(func, i, task) for i, task in enumerate(tasks)]
        results = self.pool.imap_unordered(_call, items, chunksize=1)
        for _ in range(len(tasks)):
            while True:
                try:
                    item = results.next(timeout=HEARTBEAT)
                    break
                except multiprocessing.TimeoutError:
                    yield None
            yield item

    def close(self, cancel=False):
        """Stop the pool (``cancel``: now, dropping unfinished tasks; else when idle)."""
        pool, self.pool = self.pool, None
        if pool is None:
            return
        if cancel:
            pool.terminate()
        else:
            pool.close()
        pool.join()


def _loopback_host(address):
    host = address.rsplit(':', 1)[0].strip('[]')
    try:
        return host if ipaddress.ip_address(host).is_loopback else None
    except ValueError:
        return 'localhost' if host == 'localhost' else None


class RayEngine:
    """Every task a Ray task (one CPU each) on the cluster at ``address``."""

    name = 'ray'

    def __init__(self, address=None, workers=None):
        if importlib.util.find_spec('ray') is None:
            raise SweepError('--engine ray: Ray is not installed: pip install '
                             "'rlses_ros[ray]'")
        self.ray = None                  # imported by start(), after a private cluster's
        self.address = address           # token is in the environment
        self.workers = workers
        self.refs = {}
        self.started = False
        self.cluster = None

    def describe(self):
        """Return the engine's description for sweep.yaml (with the cluster's CPU count)."""
        out = {'engine': self.name, 'address': self.address,
               'ray': importlib.metadata.version('ray')}
        if self.cluster is not None:
            out['private_cluster'] = True
        if self.started:
            out['cluster_cpus'] = float(self.ray.cluster_resources().get('CPU', 0))
        return out

    def start(self, warm=None):
        """
        Connect to the cluster (``address`` None: start a private one on loopback).

        ``warm`` is not used: Ray starts and keeps its workers itself.
        """
        if self.started:
            return
        if not self.address:
            from .raycluster import LocalRayCluster
            self.cluster = LocalRayCluster(self.workers or os.cpu_count() or 1).start()
            self.cluster.apply()
            self.address = self.cluster.address
        import ray
        self.ray = ray
        kwargs = {'log_to_driver': False, 'include_dashboard': False}
        if self.address and self.address != 'auto':
            self._reachable(self.address)
        if self.address:
            kwargs['address'] = self.address
            host = _loopback_host(self.address)
            if host and host != 'localhost':
                kwargs['_node_ip_address'] = host
        try:
            self.ray.init(**kwargs)
        except Exception as exc:   # noqa: BLE001 (Ray raises several kinds)
            raise SweepError(f'--address {self.address}: cannot connect to the Ray cluster: '
                             f'{str(exc).strip().splitlines()[0] if str(exc) else exc!r}') \
                from None
        self.started = True

    @staticmethod
    def _reachable(address, timeout=10.0):
        """Raise SweepError unless the cluster's port accepts a connection (Ray would retry)."""
        host, _, port = address.rpartition(':')
        try:
            with socket.create_connection((host.strip('[]') or 'localhost', int(port)),
                                          timeout=timeout):
                pass
        except (OSError, ValueError) as exc:
            raise SweepError(f'--address {address}: cannot connect to the Ray cluster: '
                             f'{exc}') from None

    def imap(self, func, tasks):
        """Yield (index, result, error) of ``func(task)`` for every task, as they finish."""
        if not tasks:
            return
        self.start()
        ray = self.ray
        remote = ray.remote(num_cpus=1, max_retries=0)(_call)
        self.refs = {remote.remote((func, i, task)): i for i, task in enumerate(tasks)}
        while self.refs:
            done, _ = ray.wait(list(self.refs), num_returns=1, timeout=HEARTBEAT)
            if not done:
                yield None
            for ref in done:
                index = self.refs.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:   # noqa: BLE001 (a worker died, a task failed)
                    yield index, None, f'{type(exc).__name__}: {exc}'.splitlines()[0]

    def close(self, cancel=False):
        """Cancel what is still running (``cancel``) and disconnect."""
        if cancel:
            for ref in list(self.refs):
                try:
                    self.ray.cancel(ref)      # KeyboardInterrupt in the task: nodes stop
                except Exception:   # noqa: BLE001, S110 (already finished or gone)
                    pass
        self.refs = {}
        if self.started:
            self.ray.shutdown()
            self.started = False
        if self.cluster is not None:
            self.cluster.stop()
            self.cluster, self.address = None, None


def make_engine(name, workers=None, address=None):
    """Return the engine called ``name`` ('local' or 'ray')."""
    if name == 'local':
        if address:
            raise SweepError('--address: is an option of --engine ray')
        return LocalEngine(workers)
    if name == 'ray':
        return RayEngine(address, workers)
    raise SweepError(f'--engine {name!r}: must be one of {list(ENGINES)}')
