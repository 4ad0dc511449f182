"""
Start and stop the OS processes of a run (nodes, recorder, player).

Every CLI command that starts nodes uses these helpers, so that each process

* gets the same environment (:func:`ros_env`: discovery on this host only, logs in a
  chosen folder, a chosen domain),
* runs in its own process group (a signal reaches it and anything it started), with its
  output in a log file,
* starts with the default action of SIGINT and SIGTERM (whatever its parent ignores) and
  gets SIGTERM when its parent dies (:mod:`rlses_ros.tools.child`), so no node outlives
  the command that started it,
* is always stopped: :func:`stop_all` sends SIGINT, then SIGTERM, then SIGKILL, and
  :class:`NodeGroup` does so when its ``with`` block ends, also on an exception.
"""

import contextlib
import importlib.metadata
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Dict, IO, List, Mapping, Optional, Sequence, Union

__all__ = ['NodeGroup', 'NodeProcess', 'find_executable', 'ros_env', 'spawn',
           'stop_all']


def ros_env(domain_id: Optional[int] = None, log_dir: Optional[str] = None,
            base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """
    Return the environment for a ROS process.

    Parameters
    ----------
    domain_id : int, optional
        ``ROS_DOMAIN_ID`` (default: keep the inherited value).
    log_dir : str, optional
        ``ROS_LOG_DIR`` (created if missing; default: keep the inherited value).
    base : mapping, optional
        Environment to start from (default ``os.environ``).

    Returns
    -------
    dict
        A copy with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless it was set, and
        ``PYTHONUNBUFFERED=1`` so that log files are current.

    """
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('PYTHONUNBUFFERED', '1')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    if log_dir is not None:
        os.makedirs(log_dir, exist_ok=True)
        env['ROS_LOG_DIR'] = str(log_dir)
    return env


def _entry_point(name: str) -> Optional[str]:
    """Return ``module:function`` of an installed console script's entry point, if any."""
    for entry in importlib.metadata.entry_points(group='console_scripts', name=name):
        return entry.value
    return None


def find_executable(name: str) -> List[str]:
    """
    Return the command that starts an executable.

    In order: the console script beside ``sys.executable`` (the venv's ``bin``), the one
    on ``PATH``, else ``sys.executable -c`` calling the function of its installed entry
    point.

    Parameters
    ----------
    name : str
        Executable name, e.g. ``mcap_recorder``.

    Returns
    -------
    list of str
        The command (argv prefix).

    """
    beside = os.path.join(os.path.dirname(sys.executable), name)
    if os.path.isfile(beside) and os.access(beside, os.X_OK):
        return [beside]
    on_path = shutil.which(name)
    if on_path:
        return [on_path]
    target = _entry_point(name)
    if target is None:
        raise FileNotFoundError(f'executable {name!r} not found beside {sys.executable}, '
                                f'on PATH, or as an installed entry point')
    module, _, function = target.partition(':')
    return [sys.executable, '-c',
            f'import sys; from {module} import {function}; sys.exit({function}())']


class NodeProcess(subprocess.Popen):
    """
    A started process with the name it was started under and its log file.

    Attributes
    ----------
    name : str
        Name used in messages (e.g. the node name).
    log_path : str or None
        File that receives stdout and stderr, or None when they are pipes.

    """

    name: str = ''
    log_path: Optional[str] = None
    _log: Optional[IO[bytes]] = None

    def close_log(self) -> None:
        """Close the log file (once the process has exited)."""
        if self._log is not None:
            self._log.close()
            self._log = None


#: the script every process passes through on its way to its command
CHILD = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'child.py')


def _child_argv(argv: Sequence[str], env: Mapping[str, str]) -> List[str]:
    """Return ``argv`` run through :mod:`rlses_ros.tools.child` (standard library only)."""
    if shutil.which(argv[0], path=env.get('PATH', os.defpath)) is None:
        raise FileNotFoundError(f'{argv[0]}: no such executable')
    return [sys.executable, '-S', '-E', CHILD, str(os.getpid()), *argv]


@contextlib.contextmanager
def _signals_not_ignored():
    """
    Replace an ignored SIGINT / SIGTERM by a handler that does nothing, for a fork.

    A child inherits ignored signals but not handlers (they become the default action at
    ``exec``), so the process starts with SIGINT and SIGTERM at their default action from
    its first instruction on; the handler has the effect of ignoring, so this process
    behaves as before.  Only the main thread can change handlers; elsewhere
    :mod:`rlses_ros.tools.child` restores the defaults a few ms later.
    """
    saved = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(sig) == signal.SIG_IGN:
                saved[sig] = signal.signal(sig, _ignore)
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def _ignore(signum, frame):
    """Do nothing (an ignored signal, as a handler)."""


def spawn(name: str, argv: Sequence[str], env: Optional[Mapping[str, str]] = None,
          log_path: Optional[str] = None, cwd: Optional[str] = None,
          pass_fds: Sequence[int] = ()) -> NodeProcess:
    """
    Start a process in its own process group, bound to the life of this process.

    The process starts with the default action of SIGINT and SIGTERM and receives SIGTERM
    when the thread that started it ends (:mod:`rlses_ros.tools.child`): start processes
    from a thread that outlives them.

    Parameters
    ----------
    name : str
        Name for messages.
    argv : sequence of str
        Command, e.g. ``find_executable('mcap_recorder') + ['--ros-args', ...]``.
    env : mapping, optional
        Environment (default :func:`ros_env`).
    log_path : str, optional
        File for stdout and stderr together; default: pipes (read them, e.g. with
        ``communicate()``, or the process blocks when they fill).
    cwd : str, optional
        Working directory.
    pass_fds : sequence of int
        File descriptors the process inherits (e.g. the lock of a run).

    Returns
    -------
    NodeProcess
        The running process.

    """
    log = open(log_path, 'ab') if log_path else None
    out: Union[int, IO[bytes]] = log if log is not None else subprocess.PIPE
    try:
        env = dict(env) if env is not None else ros_env()
        with _signals_not_ignored():
            process = NodeProcess(
                _child_argv(argv, env), env=env, cwd=cwd, stdin=subprocess.DEVNULL,
                stdout=out, stderr=subprocess.STDOUT if log is not None else subprocess.PIPE,
                start_new_session=True, pass_fds=tuple(pass_fds))
    except BaseException:
        if log is not None:
            log.close()
        raise
    process.name, process.log_path, process._log = name, log_path, log
    return process


def _signal_group(process: subprocess.Popen, sig: int) -> None:
    """Send a signal to the process group of a process (ignoring one that is gone)."""
    try:
        os.killpg(process.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _wait_all(processes: Sequence[subprocess.Popen], timeout: float) -> None:
    """Wait until every process has exited or the timeout has passed."""
    deadline = time.monotonic() + timeout
    for process in processes:
        try:
            process.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass


#: s a process gets after SIGINT (and after SIGTERM) before the next signal: a node ends
#: within a fraction of a second, but its shutdown can take seconds on a loaded machine
STOP_TIMEOUT = 10.0


def stop_all(processes: Sequence[subprocess.Popen],
             timeout: float = STOP_TIMEOUT) -> List[int]:
    """
    Stop processes: SIGINT, then SIGTERM, then SIGKILL, each to the whole process group.

    Parameters
    ----------
    processes : sequence of Popen
        Processes started with :func:`spawn` (their own process groups).
    timeout : float
        Seconds to wait after SIGINT and after SIGTERM before the next signal.

    Returns
    -------
    list of int
        Exit codes in the order given (negative: killed by that signal).  Output left in
        pipes can still be read from ``process.stdout`` afterwards.

    """
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        running = [p for p in processes if p.poll() is None]
        if not running:
            break
        for process in running:
            _signal_group(process, sig)
        _wait_all(running, timeout)
    codes = [process.wait() for process in processes]
    for process in processes:
        if isinstance(process, NodeProcess):
            process.close_log()
    return codes


class NodeGroup:
    """
    The processes of one run; a context manager that always stops what it started.

    Parameters
    ----------
    env : mapping, optional
        Environment for every process (default :func:`ros_env`).
    log_dir : str, optional
        Folder for one ``<name>.log`` per process (default: the environment's
        ``ROS_LOG_DIR``; without one, pipes).
    timeout : float
        Passed to :func:`stop_all`.
    pass_fds : sequence of int
        File descriptors every process inherits (see :func:`spawn`).

    Examples
    --------
    >>> with NodeGroup(ros_env(domain_id=7), log_dir='logs') as group:  # doctest: +SKIP
    ...     recorder = group.start('recorder', find_executable('mcap_recorder'))
    ...     group.wait(recorder)

    """

    def __init__(self, env: Optional[Mapping[str, str]] = None,
                 log_dir: Optional[str] = None, timeout: float = STOP_TIMEOUT,
                 pass_fds: Sequence[int] = ()) -> None:
        self.env = dict(env) if env is not None else ros_env()
        self.pass_fds = tuple(pass_fds)
        self.log_dir = log_dir or self.env.get('ROS_LOG_DIR')
        self.timeout = timeout
        self.processes: List[NodeProcess] = []
        self.exit_codes: Dict[str, int] = {}

    def __enter__(self) -> 'NodeGroup':
        """Return the group."""
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Stop every process still running."""
        self.stop()

    def start(self, name: str, argv: Sequence[str],
              env: Optional[Mapping[str, str]] = None) -> NodeProcess:
        """Start one process (see :func:`spawn`) and keep it for :meth:`stop`."""
        log_path = None
        if self.log_dir is not None:
            os.makedirs(self.log_dir, exist_ok=True)
            log_path = os.path.join(self.log_dir, f'{name}.log')
        process = spawn(name, argv, self.env if env is None else env, log_path,
                        pass_fds=self.pass_fds)
        self.processes.append(process)
        return process

    def running(self) -> List[NodeProcess]:
        """Return the processes that have not exited."""
        return [p for p in self.processes if p.poll() is None]

    def stop(self, processes: Optional[Sequence[NodeProcess]] = None) -> Dict[str, int]:
        """
        Stop some processes (default all) and return ``name -> exit code`` of all stopped.

        Parameters
        ----------
        processes : sequence of NodeProcess, optional
            Subset to stop, e.g. the recorder after the nodes that feed it.

        Returns
        -------
        dict
            Exit codes of every process stopped so far, by name.

        """
        chosen = list(self.processes if processes is None else processes)
        for process, code in zip(chosen, stop_all(chosen, self.timeout)):
            self.exit_codes[process.name] = code
        return dict(self.exit_codes)
