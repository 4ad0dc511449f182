"""
Shared fixtures of the node tests: isolated ROS domains, node processes, a probe node.

Every test that starts node processes gets (fixture ``ros_env``) its own ``ROS_DOMAIN_ID``
(101..200, leased: an exclusive lock file per domain, held until the test ends, so that two
pytest runs on one machine never share a domain, see :func:`lease_domain`),
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_LOG_DIR``
in its tmp_path; the processes it starts through ``nodes`` (a
:class:`rlses_ros.tools.procs.NodeGroup`) are always stopped, also when the test fails.  The
``probe`` is the run monitor of ``rlses run`` (:class:`rlses_ros.tools.monitor.RunMonitor`)
in the test process, on its own context, spinning in a background thread: it keeps the
latest /diagnostics of every node, and publishes, listens and calls parameter services.
Every wait is a poll of a condition with a bounded deadline.
"""

import fcntl
import itertools
import os
from pathlib import Path
import signal
import tempfile
import threading
import time

import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.timebase import FINAL_FRAME, stamp_ns
from rlses_ros.nodes.qos import es_qos
from rlses_ros.nodes.seal import frame_of
from rlses_ros.tools.dds import discovery_env
from rlses_ros.tools.monitor import RunMonitor
from rlses_ros.tools.plan import node_commands
from rlses_ros.tools.procs import find_executable, NodeGroup, ros_env as make_ros_env, spawn
from sensor_msgs.msg import JointState
import yaml

#: bound of every wait for something a healthy node does within a second or two
TIMEOUT = 60.0
#: a service request not answered within this many s is sent again (see Probe._call)
RESEND = 5.0
#: sample time of the test scenarios (s) and of a step in ns
T = 0.01
STEP_NS = 10_000_000

_TEST_INDEX = itertools.count()

# Fast discovery for every DDS participant of the session (in this process and started
# from it), as `rlses run` uses it: see rlses_ros.runner.DISCOVERY_PROFILE.
discovery_env(os.environ, tempfile.mkdtemp(prefix='rlses_test_dds_'))


#: the lock files of the test domains (one per user, shared by every pytest session)
DOMAIN_LOCKS = os.path.join(tempfile.gettempdir(), f'rlses_test_domains_{os.getuid()}')
#: the test domains: ROS_DOMAIN_ID FIRST_DOMAIN .. FIRST_DOMAIN + DOMAINS - 1
FIRST_DOMAIN, DOMAINS = 101, 100


def lease_domain():
    """
    Return ``(domain, fd)``: a ROS_DOMAIN_ID in 101..200 that no other test holds.

    The domain is held through an exclusive ``flock`` on its file in DOMAIN_LOCKS until
    ``fd`` is closed (:func:`release_domain`, or the process's exit): two pytest sessions
    at once on one machine (two CI runs, a suite beside a benchmark's nodes) never share a
    domain, where the pid-derived choice alone had them meet now and then (a test then saw
    the other session's topics).  The search starts at the pid plus this session's test
    index, so that the sessions rarely even try the same file.  The descriptor is not
    inherited by the node processes (close-on-exec), which the test stops before it ends.
    """
    os.makedirs(DOMAIN_LOCKS, mode=0o700, exist_ok=True)
    start = os.getpid() + next(_TEST_INDEX)
    for k in range(DOMAINS):
        domain = FIRST_DOMAIN + (start + k) % DOMAINS
        fd = os.open(os.path.join(DOMAIN_LOCKS, f'{domain}.lock'), os.O_RDWR | os.O_CREAT,
                     0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return domain, fd
    raise RuntimeError(f'every test domain {FIRST_DOMAIN}..{FIRST_DOMAIN + DOMAINS - 1} is '
                       f'held by another test (locks in {DOMAIN_LOCKS})')


def release_domain(fd):
    """Release a domain of :func:`lease_domain` (its file stays, unlocked, for the next)."""
    os.close(fd)


# -- scenarios --------------------------------------------------------------------------
def quadratic_scenario(estimator='rls_estimator', u_star=0.5, noise_sigma=0.0, seed=3,
                       duration=3.0, plant=None, controller=None, estimator_params=None,
                       common=None):
    """
    Return the sections of a scalar quadratic-map scenario (y* = 0 at u_star, curvature 2).

    theta0 = 0, dither 0.05 sin(30 t); the estimator and controller settings converge to
    u_star within about 1.5 s of simulation time, noise-free.  Keyword dicts override or
    extend a section.
    """
    est = ({'model': 'quadratic', 'output': 'gradient', 'hessian': 'full', 'forgetting': 5.0,
            'initial_covariance': 1000.0, 'distance_forgetting': 0.0}
           if estimator == 'rls_estimator' else
           {'highpass_frequency': 5.0, 'lowpass_frequency': 5.0})
    est.update(estimator_params or {})
    shared = {'sample_time': T, 'theta0': [0.0], 'dither_amplitude': [0.05],
              'dither_frequency': [30.0], 'diagnostics_period': 0.2}
    shared.update(common or {})
    sections = {
        '/**': shared,
        'rlses_run': {'plant': 'static_map_plant', 'estimator': estimator},
        'plant': dict({'map': 'quadratic', 'u_star': [u_star], 'curvature': [2.0],
                       'noise_sigma': noise_sigma, 'seed': seed, 'duration': duration},
                      **(plant or {})),
        'estimator': est,
        'controller': dict({'gain': 2.0}, **(controller or {})),
    }
    return sections


def dither_message(step, dither, dt=T):
    """
    Return the ``dither`` JointState of ``step`` as the controller publishes it.

    ``dither``: a :class:`rlses_ros.core.dither.Dither`; position = u, velocity = t,
    effort = a at t = step * dt.
    """
    t = step * dt
    sample = dither.sample(t)
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(step * int(round(dt * 1e9)),
                                                            1_000_000_000)
    msg.name = [f'theta_{i}' for i in range(dither.n)]
    msg.position = sample.unit.tolist()
    msg.velocity = [t] * dither.n
    msg.effort = sample.amplitude.tolist()
    return msg


def write_scenario(path, sections):
    """Write scenario sections as a ROS 2 parameter file; return the path as str."""
    path = Path(path)
    path.write_text(yaml.safe_dump({k: {'ros__parameters': v} for k, v in sections.items()},
                                   default_flow_style=None))
    return str(path)


def node_argv(executable, name, *params_files, remaps=(), params=None):
    """
    Return the command of one node: parameter files, ``__node`` name, remaps, ``-p``.

    The node keeps running after the last step (``exit_when_done:=false``, as in ``rlses
    run``), so a test can look at it then; pass ``params={'exit_when_done': 'true'}`` for
    the default of a hand-started node.
    """
    params = dict({'exit_when_done': 'false'}, **(params or {}))
    argv = find_executable(executable) + ['--ros-args']
    for f in params_files:
        argv += ['--params-file', str(f)]
    argv += ['-r', f'__node:={name}']
    for remap in remaps:
        argv += ['-r', remap]
    for key, value in (params or {}).items():
        argv += ['-p', f'{key}:={value}']
    return argv


def start_loop(nodes, probe, path, mode='lockstep', remaps=None):
    """
    Start plant, estimator and controller of a scenario as ``rlses run`` would.

    ``remaps``: {node: [remap, ...]} added to that node's command.  The probe watches the
    processes (a wait fails early when one exits).  Return (processes, commands) by name.
    """
    cmds, _, _ = node_commands(load_scenario(path), mode, workdir=str(nodes.log_dir))
    procs = {}
    for name in ('plant', 'estimator', 'controller'):
        for remap in (remaps or {}).get(name, ()):
            cmds[name] = cmds[name] + ['-r', remap]
        procs[name] = nodes.start(name, cmds[name])
    probe.processes = list(procs.values())
    return procs, cmds


def logs(log_dir):
    """Return the tails of the process logs in ``log_dir`` (for failure messages)."""
    return '\n'.join(f'--- {p.name}\n{p.read_text(errors="replace")[-2500:]}'
                     for p in sorted(Path(log_dir).glob('*.log')))


# -- the probe --------------------------------------------------------------------------
class Stream:
    """What the probe received on one JointState topic: first values by stamp, all messages."""

    def __init__(self, on_message=None):
        self.lock = threading.Lock()
        self.by_stamp = {}
        self.messages = []
        self.final = None
        self.on_message = on_message

    def callback(self, msg):
        ns = stamp_ns(msg.header.stamp)
        values = list(msg.position)
        with self.lock:
            self.messages.append((ns, values, msg.header.frame_id))
            self.by_stamp.setdefault(ns, values)
            if frame_of(msg.header.frame_id) == FINAL_FRAME:
                self.final = ns
        if self.on_message is not None:
            self.on_message(ns, values, msg)

    def steps(self):
        """Sorted step indices received (stamps / STEP_NS)."""
        with self.lock:
            return sorted(ns // STEP_NS for ns in self.by_stamp)

    def values(self):
        """First values of every stamp, in stamp order, as a list of lists."""
        with self.lock:
            return [self.by_stamp[ns] for ns in sorted(self.by_stamp)]

    def last(self):
        """Values of the newest stamp, or None."""
        with self.lock:
            return self.by_stamp[max(self.by_stamp)] if self.by_stamp else None

    def count(self):
        """Return the number of distinct stamps received."""
        with self.lock:
            return len(self.by_stamp)


class Probe(RunMonitor):
    """
    The run monitor of ``rlses run`` as a test instrument, spun by a background thread.

    Besides what :class:`rlses_ros.tools.monitor.RunMonitor` keeps (every node's latest
    /diagnostics), it publishes, listens with callbacks and calls parameter services.
    """

    def __init__(self, domain, log_dir):
        super().__init__(topics=(), name='probe', domain_id=domain)
        self.log_dir = log_dir
        self.processes = []          # watched: a wait fails early when one of them exits
        self.start()

    # -- topics ---------------------------------------------------------------------------
    def listen(self, topic, mode='lockstep', on_message=None):
        """Subscribe to a JointState topic; return its :class:`Stream`."""
        stream = Stream(on_message)
        self.watch(topic, stream.callback, mode)
        return stream

    def publisher(self, topic, mode='lockstep'):
        """Return a JointState publisher with the QoS the nodes use in ``mode``."""
        return self.node.create_publisher(JointState, topic, es_qos(mode))

    def diagnostics_of(self, node):
        """Latest /diagnostics key/values of ``node`` (empty dict before the first)."""
        with self.lock:
            return dict(self.diagnostics.get(node, {}))

    def level_of(self, node):
        """Level of the latest /diagnostics status of ``node`` (0 OK .. 2 ERROR), or None."""
        with self.lock:
            level = self.diagnostics_levels.get(node)
        return None if level is None else level[0]

    def diagnostics_stamp(self, node):
        """Header stamp (ns) of the latest /diagnostics of ``node``, or None."""
        with self.lock:
            return self.diagnostics_stamps.get(node)

    # -- waiting --------------------------------------------------------------------------
    def wait_for(self, condition, what, timeout=TIMEOUT):
        """Poll ``condition()`` until it is true; fail after ``timeout`` s or on an exit."""
        deadline = time.monotonic() + timeout
        while True:
            value = condition()
            if value:
                return value
            if self.errors:
                raise self.errors[0]
            for process in self.processes:
                if process.poll() is not None:
                    pytest.fail(f'{process.name} exited ({process.returncode}) while waiting '
                                f'for {what}\n{logs(self.log_dir)}')
            if time.monotonic() > deadline:
                pytest.fail(f'timed out after {timeout:.0f} s waiting for {what}\n'
                            f'{logs(self.log_dir)}')
            time.sleep(0.02)

    def wait_diag(self, node, condition, what, timeout=TIMEOUT):
        """Wait until the latest /diagnostics of ``node`` satisfy ``condition(values)``."""
        return self.wait_for(lambda: (lambda d: d if d and condition(d) else None)(
            self.diagnostics_of(node)), f'{node} diagnostics: {what}', timeout)

    # -- parameter services ---------------------------------------------------------------
    def _call(self, node, srv_type, service, request, timeout=TIMEOUT):
        client = self.node.create_client(srv_type, f'/{node}/{service}')
        try:
            self.wait_for(lambda: client.service_is_ready(), f'service /{node}/{service}',
                          timeout)
            # A request can go unanswered for good when the server takes it before it has
            # matched this client's reply reader ("failed to send response (timeout)" in
            # rmw_fastrtps): ask again every RESEND s, within the same overall timeout.
            deadline = time.monotonic() + timeout
            while True:
                future = client.call_async(request)
                resend = min(deadline, time.monotonic() + RESEND)
                self.wait_for(lambda: future.done() or time.monotonic() > resend,
                              f'answer of /{node}/{service}', timeout)
                if future.done():
                    return future.result()
                client.remove_pending_request(future)
                if time.monotonic() > deadline:
                    pytest.fail(f'timed out after {timeout:.0f} s waiting for answer of '
                                f'/{node}/{service}\n{logs(self.log_dir)}')
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node, **values):
        """Set parameters of ``node`` through its service; return the SetParametersResults."""
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return self._call(node, SetParameters, 'set_parameters', request).results

    def get_parameters(self, node, *names):
        """Get parameter values of ``node`` through its service (Python values)."""
        from rclpy.parameter import parameter_value_to_python
        request = GetParameters.Request(names=list(names))
        reply = self._call(node, GetParameters, 'get_parameters', request)
        return [parameter_value_to_python(v) for v in reply.values]


# -- fixtures ---------------------------------------------------------------------------
@pytest.fixture
def ros_env(tmp_path, monkeypatch):
    """
    Yield the environment of this test's ROS processes (own domain, localhost, logs).

    The variables are also set in this process (for the probe and for
    :func:`rlses_ros.tools.run.run_scenario`) and restored afterwards.
    """
    domain, fd = lease_domain()
    env = make_ros_env(domain_id=domain, log_dir=str(tmp_path / 'ros_log'))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR'):
        monkeypatch.setenv(key, env[key])
    yield env
    release_domain(fd)


def descendants(pid):
    """Return the pids of every process below ``pid`` (children, their children, ...)."""
    children = {}
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            ppid = int(stat.read_text().rsplit(')', 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(stat.parent.name))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def alive(pid):
    """Return True if process ``pid`` exists and is not a zombie."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != 'Z'


def stop_pids(pids, timeout=2.0):
    """SIGINT, then SIGTERM, then SIGKILL to processes known by pid (started by a test)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        running = [p for p in pids if alive(p)]
        for pid in running:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + timeout
        while any(alive(p) for p in running) and time.monotonic() < deadline:
            time.sleep(0.02)


@pytest.fixture
def nodes(ros_env, tmp_path):
    """
    Return a NodeGroup for this test; every process started in it is stopped at the end.

    Processes that those started in turn (the nodes of an ``rlses run``) are stopped too,
    should their parent have failed to stop them.
    """
    group = NodeGroup(env=ros_env, log_dir=str(tmp_path / 'logs'))
    try:
        yield group
    finally:
        below = [pid for p in group.running() for pid in descendants(p.pid)]
        group.stop()
        stop_pids(below)


@pytest.fixture
def probe(ros_env, nodes, tmp_path):
    """Yield a :class:`Probe` in this test's domain (closed after the processes stop)."""
    p = Probe(int(ros_env['ROS_DOMAIN_ID']), tmp_path / 'logs')
    try:
        yield p
    finally:
        nodes.stop()
        p.close()


@pytest.fixture
def spawn_piped(nodes):
    """Return a function that starts a process with pipes, stopped with the NodeGroup."""
    def start(name, argv):
        process = spawn(name, argv, nodes.env)
        nodes.processes.append(process)
        return process
    return start
