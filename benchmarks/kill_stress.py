"""
Stress check of the parent-death path: SIGKILL a run's process group, then every node ends.

Starts ``rlses run`` of an endless scalar quadratic N times, kills its whole process group
at a varying moment, and checks that each of its four nodes (plant, estimator, controller,
recorder) has ended within 40 s (the stop watchdog of ``rlses_ros.nodes.main`` ends a node
30 s after its stop at the latest).  A node still alive is reported with its command line,
then killed; the run's logs (``$ROS_LOG_DIR/rlses_run_*``) hold the watchdog's stacks.
Not a test: it looks for a rare hang (one recorder in stop 19's CI; 0 in 380 runs here
since).  Run it in its own network namespace:

    ROS_LOG_DIR=/tmp/roslog_kill benchmarks/isolated.sh \
        .venv/bin/python benchmarks/kill_stress.py 100
"""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))

from conftest import alive, descendants, quadratic_scenario, write_scenario  # noqa: E402

RLSES = str(Path(sys.executable).with_name('rlses'))


def wait(condition, timeout):
    """Poll ``condition`` for at most ``timeout`` s; return its last value."""
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.1)
    return condition()


def main(argv=None):
    runs = int((argv if argv is not None else sys.argv[1:] or ['30'])[0])
    work = Path(tempfile.mkdtemp(prefix='kill_stress_'))
    path = write_scenario(work / 'endless.yaml', quadratic_scenario(duration=0.0))
    hung = 0
    for i in range(runs):
        run = subprocess.Popen([RLSES, 'run', str(path), '--quiet', '-o', str(work / 'k.mcap'),
                                '--domain-id', str(40 + i % 50)], start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait(lambda: len(descendants(run.pid)) >= 4, 30.0)
        children = descendants(run.pid)
        time.sleep(1.0 + (i % 7) * 0.13)             # (a varying moment in the run)
        os.killpg(run.pid, signal.SIGKILL)
        run.wait()
        start = time.monotonic()
        wait(lambda: not [p for p in children if alive(p)], 40.0)
        left = [p for p in children if alive(p)]
        if left:
            hung += 1
            for pid in left:
                cmd = Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ')[:120]
                print(f'run {i}: node {pid} still alive: {cmd.decode()}', flush=True)
                os.kill(pid, signal.SIGKILL)
        else:
            print(f'run {i}: every node ended in {time.monotonic() - start:.2f} s', flush=True)
    shutil.rmtree(work, ignore_errors=True)
    print(f'{hung} of {runs} runs left a node alive')
    return 1 if hung else 0


if __name__ == '__main__':
    sys.exit(main())
