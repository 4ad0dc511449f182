"""
The plan of a run: which processes ``rlses run`` starts, with which arguments (pure).

:func:`node_commands` turns a scenario into one command per node: every node gets the
scenario file, then a second parameter file with what the run sets on top (mode, seed,
duration, ``--set`` overrides, every parameter the scenario gives the node, as resolved for
the offline simulator), so the nodes run with exactly the values of
:func:`rlses_ros.core.simulator.simulate`.  :func:`start_gates` computes every publisher's
``start_gate`` from the readers the run starts, so that nobody misses step 0.
"""

import os
import tempfile

from rlses_ros.core.limits import check_steps
from rlses_ros.core.params import parse_start_gate
from rlses_ros.core.registry import executable
from rlses_ros.core.scenario import check_names
from rlses_ros.core.simulator import build_cores, build_run
import yaml

from .procs import find_executable

__all__ = ['node_commands', 'work_folder', 'namespace_remaps', 'reader_counts', 'start_gates',
           'merge_gates', 'LOOP_TOPICS', 'SYSTEM_TOPICS']


def _write_overrides(path, section, params):
    """Write ``params`` as the ``section`` of a ROS 2 parameter file at ``path``."""
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump({section: {'ros__parameters': params}}, f, default_flow_style=None)
    return path


#: absolute topics of a run that move into its namespace with it
SYSTEM_TOPICS = ('/clock', '/diagnostics')


def namespace_remaps(namespace):
    """
    Return the ``--ros-args`` tokens that put a node into ``namespace`` with its run.

    ``-r __ns:=NS`` moves the node and its relative topics; ``/clock`` and ``/diagnostics``
    are absolute names, remapped to ``NS/clock`` and ``NS/diagnostics`` so that the clock
    and the health of one run never reach another.  Nothing in the root namespace.
    """
    if namespace in ('', '/'):
        return []
    out = ['-r', f'__ns:={namespace}']
    for topic in SYSTEM_TOPICS:
        out += ['-r', f'{topic}:={namespace}{topic}']
    return out


#: ES topics -> (publishing node, its readers inside the loop)
LOOP_TOPICS = {'theta': ('controller', 2), 'theta_hat': ('controller', 0),
               'dither': ('controller', 1), 'y': ('plant', 1), 'plant_state': ('plant', 0),
               '/clock': ('plant', 0), 'gradient': ('estimator', 1)}


def reader_counts(recorded=(), recorder_clock=False, watch=(), observers=()):
    """
    Return {topic: N}: the readers each publisher of the loop must have matched at the start.

    The nodes of the loop, the recorder (``recorded``: its topics; ``recorder_clock``: it
    also reads /clock as its time source), an in-process monitor (``watch``: its topics) and
    further observers (``observers``: one collection of topics per observer, e.g. the
    Foxglove bridge of ``rlses run --foxglove``).
    """
    recorded = {t.lstrip('/') for t in recorded}
    readers_of = [{t.lstrip('/') for t in group} for group in (watch, *observers)]
    counts = {}
    for topic, (_, readers) in LOOP_TOPICS.items():
        name = topic.lstrip('/')
        counts[topic] = readers + (name in recorded) + sum(name in g for g in readers_of) + (
            name == 'clock' and name in recorded and recorder_clock)
    return counts


def start_gates(recorded=(), recorder_clock=False, watch=()):
    """
    Return {node: ['TOPIC:N', ...]}: the ``start_gate`` of each node of a run.

    N from :func:`reader_counts`.  The controller's ``theta`` is gated by its
    ``wait_for_subscribers`` instead.
    """
    return _gates_of(reader_counts(recorded, recorder_clock, watch))


def _gates_of(counts):
    gates = {'plant': [], 'estimator': [], 'controller': []}
    for topic, n in counts.items():
        if n and topic != 'theta':
            gates[LOOP_TOPICS[topic][0]].append(f'{topic}:{n}')
    return gates


def merge_gates(node, *gate_lists):
    """Merge ``start_gate`` lists of ``node``: one 'TOPIC:N' per topic, the largest N."""
    merged = {}
    for gates in gate_lists:
        for topic, n in parse_start_gate(gates, node):
            merged[topic] = max(n, merged.get(topic, 0))
    return [f'{topic}:{n}' for topic, n in merged.items()]


def work_folder(scenario, workdir=None):
    """
    Return (workdir, scenario file) of a run.

    ``workdir`` (default a new temporary folder) is created; the scenario's file is its own,
    or written there if the scenario has none (a scenario given as text).
    """
    workdir = workdir or tempfile.mkdtemp(prefix='rlses_params_')
    os.makedirs(workdir, exist_ok=True)
    scenario_path = scenario.path
    if not scenario_path:
        scenario_path = os.path.join(workdir, f'{scenario.name}.yaml')
        with open(scenario_path, 'w', encoding='utf-8') as f:
            f.write(scenario.text)
    return workdir, scenario_path


def node_commands(scenario, mode, seed=None, duration=None, record=None, workdir=None,
                  watch=(), observers=(), namespace='/'):
    """
    Return ({node name: argv}, kinds, params) for the run of ``scenario``.

    Every node runs in ``namespace`` (:func:`namespace_remaps`); its section of the
    overrides file is named by its full name (``/NS/plant``), and the scenario's own
    sections (``plant:``) reach it there too
    (:func:`rlses_ros.nodes.main.namespaced_sections`).

    Every node gets the scenario file, then a second parameter file (in ``workdir``, default
    a new temporary folder) with a section for the node that holds what the run sets on
    top: mode, seed, duration, ``--set`` overrides, and every parameter the scenario gives
    the node, as resolved for the offline simulator.  A node-specific section of a later
    file wins over ``/**`` and over the scenario's own section (a ``-p`` argument would
    not beat a node section of the file), so the nodes run with exactly the values of
    :func:`rlses_ros.core.simulator.simulate`.  The run starts (theta_0) once every publisher
    of the loop has matched its readers (:func:`start_gates`): the nodes, the recorder
    (with ``record``), an in-process monitor that subscribes to the topics ``watch``
    (that of :func:`run_scenario`) and the ``observers`` (see :func:`reader_counts`), so
    none of them misses a step.  A scenario with ``rlses_run: plant: none`` is planned by
    :mod:`rlses_ros.tools.own_system` (real time).
    """
    if scenario.own_system:                 # rlses_run: plant: none (real time, adapters)
        from .own_system import node_commands as own_system_commands
        return own_system_commands(scenario, seed, duration, record, workdir, watch,
                                   observers, namespace)
    kinds, params = build_run(scenario, seed, duration)     # validates before any start
    build_cores(kinds, params)                             # (what the nodes build at start)
    if mode == 'realtime':
        check_steps(params['plant']['duration'], 1.0 / params['plant']['rate'], unit='1/rate')
    kinds['controller'] = 'es_controller'
    if record:
        kinds['recorder'] = 'mcap_recorder'
    execs = {node: executable(kind) for node, kind in kinds.items()}
    check_names(scenario, execs)                           # the recorder's section too
    workdir, scenario_path = work_folder(scenario, workdir)
    # The lockstep nodes work on the step stamps of the messages and stamp /diagnostics with
    # their step, so they do not need the ROS clock: without use_sim_time they do not each
    # take every /clock message (about half the CPU of a step).  The recorder keeps it.
    common = {'mode': mode, 'use_sim_time': False}
    recorded = ()
    if record:
        recorded = execs['recorder'].resolve(scenario.params('recorder'), 'recorder')['topics']
    counts = reader_counts(recorded, recorder_clock=mode == 'lockstep', watch=watch,
                           observers=observers)
    gates = _gates_of(counts)
    cmds = {}
    for node in ('plant', 'estimator', 'controller') + (('recorder',) if record else ()):
        exe = kinds[node]
        names = execs[node].names
        over = {p: v for (n, p, v) in scenario.overrides if n in ('/**', node) and p in names}
        resolved = params.get(node, {})
        over.update({k: resolved[k] for k in scenario.params(node) if k in resolved})
        over.update(common)
        over['exit_when_done'] = False      # the run stops its nodes once everything is in
        if node == 'plant':
            over['seed'] = params['plant']['seed']
            over['duration'] = params['plant']['duration']
        if node == 'controller':
            over['wait_for_subscribers'] = counts['theta']
        if node in gates:       # a gate of the scenario's own (its observers) is kept
            over['start_gate'] = merge_gates(node, scenario.params(node).get('start_gate', []),
                                             gates[node])
        if node == 'recorder':
            over['use_sim_time'] = mode == 'lockstep'
            over.update({'output': os.path.abspath(record), 'scenario_file': scenario.path,
                         'seed': params['plant']['seed']})
            if namespace not in ('', '/'):     # a run's own namespace: records say /y
                over['relative_names'] = True
        section = node if namespace in ('', '/') else f'{namespace}/{node}'
        extra = _write_overrides(os.path.join(workdir, f'{node}.params.yaml'), section, over)
        cmds[node] = find_executable(exe) + [
            '--ros-args', '--params-file', scenario_path, '--params-file', extra,
            '-r', f'__node:={node}'] + namespace_remaps(namespace)
    return cmds, kinds, params
