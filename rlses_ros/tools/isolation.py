"""
What keeps concurrent runs apart: a namespace per run, its domain, a lock on both.

* Every run has a namespace (``--namespace NS``, default a new ``/rlses_<8 hex digits>``):
  every node of the run, its topics, ``/clock`` and ``/diagnostics`` (remapped into it) and
  the run's monitor live there, so two runs in one ROS domain share no topic.
* :func:`domain_id` checks a ROS domain id (``--domain-id`` or ``ROS_DOMAIN_ID``): Fast DDS
  derives its UDP ports from it and has none for an id above 232.
* :class:`RunLock` holds an exclusive ``flock`` on a file named after the domain and the
  namespace.  The file descriptor is inherited by every node of the run, so the lock is
  held as long as one of them lives, also after the run itself died; a run whose lock is
  taken refuses to start, naming the processes that hold it.
"""

import hashlib
import os
import re
import secrets
import tempfile

from rlses_ros.core.errors import RlsesError

__all__ = ['DOMAIN_ID_MAX', 'RunLock', 'RunLockedError', 'domain_id', 'lock_dir',
           'new_namespace', 'output_lock', 'validate_namespace']

#: largest ROS domain id Fast DDS has ports for (7400 + 250 * id + offsets < 65536)
DOMAIN_ID_MAX = 232
_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


class RunLockedError(RlsesError):
    """Nodes of another run are alive in this run's domain and namespace."""


def domain_id(value, source='--domain-id'):
    """Return ``value`` as a ROS domain id, or raise RlsesError naming ``source``."""
    try:
        number = int(str(value).strip())
    except ValueError:
        raise RlsesError(f'{source}: {value!r} is not an integer: must be a ROS domain id in '
                         f'[0, {DOMAIN_ID_MAX}]') from None
    if not 0 <= number <= DOMAIN_ID_MAX:
        raise RlsesError(f'{source}: {number} is out of range: must be in [0, {DOMAIN_ID_MAX}] '
                         '(Fast DDS has no ports for a larger id)')
    return number


def validate_namespace(namespace, source='--namespace'):
    """Return ``namespace`` absolute ('/a/b'), or raise RlsesError if ROS would refuse it."""
    text = str(namespace).strip()
    if not text.startswith('/'):
        text = '/' + text
    if text == '/':
        return text
    tokens = text[1:].rstrip('/').split('/')
    if not all(_TOKEN.fullmatch(t) for t in tokens):
        raise RlsesError(f'{source}: {namespace!r} is not a ROS namespace: must be /NAME or '
                         '/NAME/NAME... with names of letters, digits and _ (not starting '
                         'with a digit)')
    return '/' + '/'.join(tokens)


def new_namespace():
    """Return a namespace that no other run has: ``/rlses_<8 random hex digits>``."""
    return f'/rlses_{secrets.token_hex(4)}'


def lock_dir():
    """Return the folder of the run locks (one per user, in the temporary folder)."""
    path = os.path.join(tempfile.gettempdir(), f'rlses_locks_{os.getuid()}')
    os.makedirs(path, mode=0o700, exist_ok=True)
    return path


def _holders(path):
    """Return the pids of the processes that have ``path`` open (from /proc)."""
    pids = []
    for pid in os.listdir('/proc'):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            fds = os.listdir(f'/proc/{pid}/fd')
        except OSError:
            continue
        for fd in fds:
            try:
                if os.readlink(f'/proc/{pid}/fd/{fd}') == path:
                    pids.append(int(pid))
                    break
            except OSError:
                continue
    return sorted(pids)


class RunLock:
    """
    An exclusive lock on (domain, namespace), held by the run and inherited by its nodes.

    Parameters
    ----------
    domain : int
        ROS domain id of the run.
    namespace : str
        Namespace of the run.
    key, what : str, optional
        Another resource to lock instead (file name part, and its name in the message).

    Attributes
    ----------
    fd : int or None
        The locked file descriptor (pass it to the nodes: ``pass_fds``); None once released.

    """

    def __init__(self, domain=None, namespace=None, key=None, what=None):
        if key is None:
            safe = namespace.strip('/').replace('/', '.') or 'root'
            key = f'domain{int(domain)}_{safe}'
            what = f'nodes of another run are still alive in domain {domain}, namespace ' \
                   f'{namespace}'
        self.path = os.path.join(lock_dir(), f'{key}.lock')
        self.what = what
        self.fd = None

    def acquire(self):
        """Take the lock or raise :class:`RunLockedError` naming the processes holding it."""
        import fcntl
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                pids = _holders(self.path)
                raise RunLockedError(
                    f'{self.what} (pids {", ".join(map(str, pids)) or "?"}): stop them or '
                    'choose another --namespace / -o') from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:                  # (else: removed by its last holder meanwhile: retry)
                self.fd = fd
                os.ftruncate(fd, 0)
                os.write(fd, f'{os.getpid()}\n'.encode())
                return self
            os.close(fd)

    def release(self):
        """Release the lock; remove its file unless a node (a copy of the lock) still lives."""
        if self.fd is None:
            return
        if not _holders(self.path):
            try:
                os.unlink(self.path)
            except FileNotFoundError:
                pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self):
        """Acquire."""
        return self.acquire()

    def __exit__(self, *exc_info):
        """Release."""
        self.release()


def output_lock(path):
    """Return the :class:`RunLock` of a record file: one run writes it at a time."""
    real = os.path.realpath(path)
    digest = hashlib.sha1(real.encode()).hexdigest()[:16]
    return RunLock(key=f'output_{digest}', what=f'the record {path} is being written by '
                   'another run')
