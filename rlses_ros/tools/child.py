"""
The first moments of every process that :func:`rlses_ros.tools.procs.spawn` starts.

Run as a script (``python -S -E child.py PARENT_PID COMMAND...``, the standard library only)
between fork and the command's own start, it

* restores the default action of SIGINT and SIGTERM: a process inherits *ignored* signals
  (a shell ignores SIGINT in the commands it starts in the background, so does ``nohup``
  for SIGHUP), and :func:`~rlses_ros.tools.procs.stop_all` must reach the process however
  its parent was started;
* asks the kernel for SIGTERM when the parent dies (``prctl(PR_SET_PDEATHSIG)``, Linux): the
  nodes of a run end with it, also when the run itself is killed with SIGKILL, and finish
  what they were doing (the recorder its file) on the way out.  The request survives
  ``exec``; it is bound to the *thread* that started the process, so processes are started
  from a thread that outlives them (the main thread, as ``rlses run`` does);
* exits (code 129) without starting the command if the parent died before the request was
  made (the process would then belong to another parent and never get the signal);
* replaces itself with the command (``execvp``: same pid, same environment).

A fork of a process with DDS threads may not run Python code before ``exec`` (a
``preexec_fn`` could deadlock on a lock one of those threads held), hence this script.
"""

import ctypes
import os
import signal
import sys

__all__ = ['main', 'arm_parent_death_signal', 'PR_SET_PDEATHSIG', 'PARENT_GONE']

#: prctl option (linux/prctl.h)
PR_SET_PDEATHSIG = 1
#: exit code when the parent was gone before the parent-death signal was armed
PARENT_GONE = 129


def arm_parent_death_signal():
    """Ask for SIGTERM when the parent dies; return False where the kernel has no prctl."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def main(argv):
    """Prepare the process as described above, then exec ``argv[1:]``; argv[0]: parent pid."""
    parent, command = int(argv[0]), argv[1:]
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)
    arm_parent_death_signal()
    if os.getppid() != parent:
        return PARENT_GONE
    try:
        os.execvp(command[0], command)
    except OSError as err:
        sys.stderr.write(f'{command[0]}: cannot be started: {err.strerror}\n')
        return 127


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
