"""
A private Ray cluster on this host, on loopback only: start it, use it, stop all of it.

:class:`LocalRayCluster` runs ``ray start --head --block`` with

- ``--node-ip-address=127.0.0.2`` (Ray replaces 127.0.0.1 by the host's interface address;
  127.0.0.2 is loopback too and is kept), so every connection stays on the host, and the
  driver connects with ``_node_ip_address`` set to the same address
  (:class:`~rlses_ros.tools.engines.RayEngine` does so for any loopback address);
- a token of its own (``RAY_AUTH_MODE=token``, ``RAY_AUTH_TOKEN``): Ray 2.6x refuses to
  start without one, and nothing is written to ``~/.ray``;
- its own temporary folder and a free port, so it never meets another cluster;
- its own process group, so :meth:`stop` ends every process of the cluster (SIGINT, then
  SIGKILL) and nothing else (``ray stop`` would end every Ray process of the user);
- a parent-death signal (Linux): if the process that started it dies without stopping it
  (SIGKILL), the head gets SIGTERM, on which ``ray start --block`` ends the whole cluster.

``rlses sweep --engine ray`` without ``--address`` runs on one; the tests and
``benchmarks/sweep_benchmark.py`` use it too.
"""

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

from rlses_ros.core.errors import RlsesError

__all__ = ['LocalRayCluster', 'HOST']

#: the loopback address the cluster and its drivers use
HOST = '127.0.0.2'


def free_port(host=HOST):
    """Return a TCP port that is free on ``host`` now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _die_with_parent():
    """In the child before exec: SIGTERM when the parent dies (prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):      # not Linux: stop() still ends the cluster
        pass


def _group_alive(pgid):
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class LocalRayCluster:
    """
    A Ray head of ``cpus`` CPUs on 127.0.0.2; a context manager.

    Attributes
    ----------
    address : str
        ``127.0.0.2:PORT``, for ``--address`` / ``ray.init(address=...)``.
    env : dict
        The environment a driver needs (``RAY_AUTH_MODE``, ``RAY_AUTH_TOKEN``); apply it
        with :meth:`apply` in this process, or pass it to a subprocess.

    """

    def __init__(self, cpus=2, timeout=120.0):
        self.cpus = int(cpus)
        self.timeout = timeout
        self.process = None
        self.folder = None
        self.address = None
        self.env = {'RAY_AUTH_MODE': 'token', 'RAY_AUTH_TOKEN': secrets.token_hex(16),
                    'RAY_USAGE_STATS_ENABLED': '0'}
        self._saved = {}

    def __enter__(self):
        """Start the cluster; return it."""
        return self.start()

    def __exit__(self, *exc_info):
        """Stop every process of the cluster."""
        self.stop()

    def start(self):
        """Start the head and wait until it reports that it runs; return self."""
        ray = os.path.join(os.path.dirname(sys.executable), 'ray')
        if not os.path.exists(ray):
            raise RlsesError("Ray is not installed: pip install 'rlses_ros[ray]'")
        self.folder = tempfile.mkdtemp(prefix='rlses_ray_', dir='/tmp')   # short socket paths
        port = free_port()
        log = os.path.join(self.folder, 'ray_start.log')
        env = dict(os.environ, **self.env)
        with open(log, 'wb') as out:
            self.process = subprocess.Popen(
                [ray, 'start', '--head', f'--port={port}', f'--node-ip-address={HOST}',
                 f'--num-cpus={self.cpus}', '--include-dashboard=false',
                 '--disable-usage-stats', f'--temp-dir={self.folder}', '--block'],
                env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                start_new_session=True, preexec_fn=_die_with_parent)
        deadline = time.monotonic() + self.timeout
        try:
            while 'Ray runtime started' not in self._log(log):
                if self.process.poll() is not None:
                    raise RlsesError(f'ray start failed: {self._log(log).strip()[-300:]}')
                if time.monotonic() > deadline:
                    raise RlsesError(f'ray start did not start within {self.timeout:.0f} s')
                time.sleep(0.2)               # polling the start log, not synchronising
        except BaseException:
            self.stop()
            raise
        self.address = f'{HOST}:{port}'
        return self

    @staticmethod
    def _log(path):
        with open(path, encoding='utf-8', errors='replace') as f:
            return f.read()

    def apply(self):
        """Put the cluster's token into this process's environment (for a driver here)."""
        for key, value in self.env.items():
            self._saved.setdefault(key, os.environ.get(key))
            os.environ[key] = value

    def stop(self):
        """Stop every process of the cluster (its process group) and remove its folder."""
        if self.process is not None:
            pgid = self.process.pid
            for sig, wait in ((signal.SIGINT, 30.0), (signal.SIGKILL, 10.0)):
                if not _group_alive(pgid):
                    break
                try:
                    os.killpg(pgid, sig)
                except ProcessLookupError:
                    break
                deadline = time.monotonic() + wait
                while _group_alive(pgid) and time.monotonic() < deadline:
                    try:
                        self.process.wait(timeout=0.2)
                    except subprocess.TimeoutExpired:
                        pass
            if self.process.poll() is None:
                self.process.wait(timeout=10)
            self.alive_after_stop = _group_alive(pgid)
            self.process = None
        for key, value in self._saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        self._saved = {}
        if self.folder:
            shutil.rmtree(self.folder, ignore_errors=True)
            self.folder = None
