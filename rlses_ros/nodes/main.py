"""
The process main of every rlses_ros node: init, spin, stop on a signal, one-line errors.

:func:`run_node` is the ``main()`` of each executable.  SIGINT and SIGTERM only set a flag
that the spin loop checks every :data:`SPIN_PERIOD` s, so a node ends within that period
(plus the callback that is running) with exit code 0, also in the middle of a busy lockstep
run, and no exception is ever raised inside a callback or inside rclpy.
(EventsExecutor.spin() of Jazzy ignores signals altogether, a second reason for the loop.)

On start a node logs one line saying what it is (``start_line()``: role, mode, key
parameters).  A node whose ``run_complete()`` turns true (the lockstep ES nodes and the
recorder with ``exit_when_done``, once the last step of the run is through) ends the loop:
the process waits until every subscriber has acknowledged its publishers' messages (at most
:data:`ACK_TIMEOUT` s), so nothing it published is lost, and exits 0.

A stop is bounded: from the first signal (or the end of the run) on, the process has
:data:`STOP_TIMEOUT` s to finish (its last callback, ``shutdown()``, e.g. the recorder's
footer, destroying the node, rclpy's shutdown and the interpreter's exit).  If it is not gone
by then, faulthandler's watchdog thread (C, it needs no GIL, so it also fires in a deadlock
inside rclpy or the DDS layer) writes the stack of every thread to stderr (the node's log)
and exits 1: a node never outlives its run, and the log says where it hung.
"""

import faulthandler
import fnmatch
import signal
import sys

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions
from rlses_ros.core.errors import RlsesError
import yaml

__all__ = ['run_node', 'make_executor', 'node_overrides', 'namespaced_sections', 'wait_acked',
           'SPIN_PERIOD', 'ACK_TIMEOUT', 'STOP_TIMEOUT']

#: longest time (s) the spin loop waits before it looks at the stop flag again
SPIN_PERIOD = 0.1
#: s a node that completed its run waits for the acknowledgements of its messages at most
ACK_TIMEOUT = 5.0
#: s from the first signal (or the run's end) until the process is gone; then: stacks, exit 1
STOP_TIMEOUT = 30.0


def _bound_stop():
    """Arm the stop watchdog (once): stacks on stderr and exit 1 after STOP_TIMEOUT s."""
    faulthandler.dump_traceback_later(STOP_TIMEOUT, exit=True)


def wait_acked(node, timeout=ACK_TIMEOUT):
    """Wait until every subscriber acknowledged the messages of ``node``'s publishers."""
    for publisher in list(node.publishers):
        try:
            publisher.wait_for_all_acked(Duration(seconds=timeout))
        except Exception:  # noqa: BLE001 (a publisher being destroyed: nothing to wait for)
            pass


def make_executor(name, context=None):
    """Return the rclpy executor ``name`` ('events' or 'single_threaded')."""
    if name == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def _ros_arguments(argv):
    """Yield the tokens between ``--ros-args`` and ``--`` (or the end)."""
    inside = False
    for token in argv:
        if token == '--ros-args':
            inside = True
        elif token == '--':
            inside = False
        elif inside:
            yield token


def node_overrides(argv, fully_qualified_name):
    """
    Return the parameter names that ``argv`` gives this node specifically.

    That is every ``-p NAME:=VALUE`` and every key of a ``--params-file`` section whose
    name matches the node (``plant``, ``/plant``, ``/ns/plant``, or a wildcard other than
    ``/**``): those names must be declared by the node.  ``/**`` values reach every node of
    a run, so they are checked by ``rlses run``, which knows all the nodes.
    """
    names = []
    tokens = list(_ros_arguments(argv or []))
    fqn = fully_qualified_name
    bare = fqn.rsplit('/', 1)[-1]
    for flag, value in zip(tokens, tokens[1:]):
        if flag in ('-p', '--param') and ':=' in value:
            key = value.split(':=', 1)[0]
            if ':' in key:                           # 'node:name:=value' for one node only
                node, key = key.split(':', 1)
                if node.lstrip('/') not in (bare, fqn.lstrip('/')):
                    continue
            names.append(key)
        elif flag == '--params-file':
            data = _load_params_file(value)
            for section, body in data.items() if data is not None else ():
                section = str(section)
                pattern = section if section.startswith('/') else '/' + section
                if pattern == '/**' or not isinstance(body, dict):
                    continue
                if fnmatch.fnmatchcase(fqn, pattern.replace('/**', '*')) or section == bare:
                    names.extend((body.get('ros__parameters') or {}).keys())
    return names


def _load_params_file(path):
    """Return the parsed parameter file ``path`` (a dict), or None if unreadable or not a map."""
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError):
        return None                                  # rcl reports an unreadable file itself
    return data if isinstance(data, dict) else None


def _params_files(argv):
    """Yield the parsed ``--params-file`` files of ``argv`` in order (unreadable: skipped)."""
    tokens = list(_ros_arguments(argv or []))
    for flag, value in zip(tokens, tokens[1:]):
        if flag == '--params-file':
            data = _load_params_file(value)
            if data is not None:
                yield data


def namespaced_sections(argv, fully_qualified_name):
    """
    Return the values of the sections that name a namespaced node by its bare name.

    rcl applies a section ``plant:`` (read as ``/plant``) to the node ``/plant`` only, so a
    node started with ``-r __ns:=/a`` would silently lose the scenario's own section.  For
    a node outside the root namespace this returns {name: value} of every section named
    ``plant`` or ``/plant`` (files in order, later values win), without the names that a
    section of the node's full name (``/a/plant``) sets: such sections apply like the full
    name, above ``/**`` and below a section of the full name.  Empty in the root namespace.
    """
    bare = fully_qualified_name.rsplit('/', 1)[-1]
    if fully_qualified_name == '/' + bare:
        return {}
    values, own = {}, set()
    for data in _params_files(argv):
        for section, body in data.items():
            params = (body or {}).get('ros__parameters') if isinstance(body, dict) else None
            if not isinstance(params, dict):
                continue
            section = str(section)
            if section in (bare, '/' + bare):
                values.update(params)
            elif section == fully_qualified_name:
                own.update(params)
    return {k: v for k, v in values.items() if k not in own}


def run_node(node_class, args=None, errors=(RlsesError,), **kwargs):
    """
    Run a node class as the ``main()`` of an executable; return the process exit code.

    0 after SIGINT or SIGTERM, 2 with one line ``[<executable>] error: <node>.<parameter>:
    <value> ...: must be <range>`` on stderr for a parameter that cannot be used, 1 (with a
    traceback) for anything else, and 1 with every thread's stack when the process is not
    gone :data:`STOP_TIMEOUT` s after the stop began (the watchdog stays armed after this
    returns, to bound the interpreter's exit too: this is a process's main, not a library
    call).  ``errors``: the exception types reported as that one line (the recorder adds
    its own).

    A node with a ``drive(executor, stopped)`` method (the player: it publishes on its own
    schedule) is driven by it first; ``stopped()`` is true once a signal arrived, and the
    method spins the executor itself while it waits.  It returns True to go on spinning
    until a signal, False to end with exit code 0.
    """
    stop = []

    def on_signal(signum, frame):
        if not stop:
            _bound_stop()
        stop.append(signum)

    handlers = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    argv = sys.argv if args is None else args
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    code = 0
    try:
        node = node_class(argv=argv, **kwargs)
        executor = make_executor(getattr(node, 'p', {}).get('executor', 'single_threaded'))
        executor.add_node(node)
        start_line = getattr(node, 'start_line', None)
        if start_line is not None:
            node.get_logger().info(start_line())
        drive = getattr(node, 'drive', None)
        complete = getattr(node, 'run_complete', lambda: False)
        if drive is None or drive(executor, lambda: bool(stop)):
            while not stop and rclpy.ok():
                executor.spin_once(timeout_sec=SPIN_PERIOD)
                if complete():
                    node.get_logger().info('run complete: exiting (exit_when_done)')
                    wait_acked(node)
                    break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        print(f'[{node_class.kind}] error: {exc}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if not stop:
            _bound_stop()                # (the run's end, an error: bounded as well)
        if node is not None:
            try:
                node.shutdown()
            except errors as exc:        # (e.g. the recorder cannot finish a full disk)
                print(f'[{node_class.kind}] error: {exc}', file=sys.stderr, flush=True)
                code = 2
            if executor is not None:
                executor.remove_node(node)   # (the executor lets go before the node goes)
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    return code
