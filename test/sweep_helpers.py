"""Helpers of the sweep tests: results files and a sweep that blocks until interrupted."""

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time

from rlses_ros.tools.procs import CHILD

__all__ = ['read_csv', 'BLOCKING', 'interrupt_after_rows', 'children_of', 'alive']

#: a sweep script: seeds 1..4, 1 s runs, tasks of one run; with 'block', seeds >= 3 never
#: finish (their metrics wait forever), so a test can interrupt it with two rows done
BLOCKING = textwrap.dedent("""
    import sys
    import threading

    from rlses_ros.analysis.metrics import compute_metrics
    from rlses_ros.core.scenario import load_scenario
    from rlses_ros.tools.engines import make_engine
    from rlses_ros.tools.sweep import execute
    from rlses_ros.tools.sweep_plan import SweepDefinition


    BLOCK = sys.argv[3] == 'block'      # (a Ray worker has argv of its own: read it here)


    def blocking(run):
        if run.run_info['seed'] >= 3 and BLOCK:
            threading.Event().wait()
        return compute_metrics(run)


    if __name__ == '__main__':
        engine = make_engine(sys.argv[4], 2, sys.argv[5] if len(sys.argv) > 5 else None)
        d = SweepDefinition(load_scenario(sys.argv[1]), [1, 2, 3, 4], duration=1.0)
        r = execute(d, engine, sys.argv[2], metrics=blocking, chunk=1)
        sys.exit(130 if r.interrupted else 0)
""")


def read_csv(path):
    """Return the rows of a CSV file as dicts."""
    with open(path, newline='', encoding='utf-8') as f:
        return list(csv.DictReader(f))


def children_of(pid):
    """Return the pids of the processes whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat', encoding='utf-8') as f:
                    fields = f.read().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def alive(pid):
    """Return True while ``pid`` exists and is not a zombie."""
    try:
        with open(f'/proc/{pid}/stat', encoding='utf-8') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def interrupt_after_rows(argv, results, rows=2, timeout=180, env=None, sig=signal.SIGINT,
                         before=None):
    """
    Start ``argv``; once ``results`` has ``rows`` rows send ``sig``; return its exit code.

    ``before(proc)`` is called just before the signal.

    The process is killed if it is still running at the end (also when an assertion fails).
    """
    # through child.py, as rlses starts its processes: SIGINT gets its default action even
    # when this test runs with SIGINT ignored (a background job, CI), as a foreground
    # process's Ctrl-C would find it
    proc = subprocess.Popen([sys.executable, '-S', '-E', CHILD, str(os.getpid()),
                             sys.executable] + list(argv), env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + timeout
        found = []
        while time.monotonic() < deadline and len(found) < rows and proc.poll() is None:
            time.sleep(0.1)                   # polling the results file, not synchronising
            if results.exists():
                found = read_csv(results)
        assert len(found) == rows, proc.stderr.read().decode() if proc.poll() is not None \
            else f'{len(found)} rows after {timeout} s'
        if before is not None:
            before(proc)
        proc.send_signal(sig)
        return proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
