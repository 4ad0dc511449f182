"""
ROS domains for concurrent runs on one host: each run claims a domain no other run holds.

A claim is an exclusive ``flock`` on ``<tmp>/rlses_domains/<id>.lock``: the kernel drops it
when the process that holds it exits (also on SIGKILL), so a crashed run never keeps a
domain, and two sweeps (or a sweep and the Ray workers of another) on the same host never
hand out the same domain twice.  Domains with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
do not meet across hosts, so a claim only needs to be unique per host.
"""

import contextlib
import fcntl
import os
import tempfile

from rlses_ros.core.errors import RlsesError

__all__ = ['claim_domain', 'DOMAIN_RANGE']

#: the domains handed out (ROS_DOMAIN_ID <= 232 keeps every Fast DDS port below 65536)
DOMAIN_RANGE = range(100, 233)


def _lock_dir():
    path = os.path.join(tempfile.gettempdir(), 'rlses_domains')
    os.makedirs(path, exist_ok=True)
    return path


@contextlib.contextmanager
def claim_domain(start=0, domains=DOMAIN_RANGE):
    """
    Hold a ROS domain id of ``domains`` that no other process of this host holds.

    ``start`` picks where the search begins (e.g. a run index, to spread runs); yields the
    domain id and releases it when the block ends.
    """
    folder = _lock_dir()
    ids = list(domains)
    for k in range(len(ids)):
        domain = ids[(start + k) % len(ids)]
        fd = os.open(os.path.join(folder, f'{domain}.lock'), os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        try:
            yield domain
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        return
    raise RlsesError(f'no free ROS domain in {ids[0]}..{ids[-1]}: {len(ids)} runs hold one '
                     'on this host')
