"""
The plan of a run against your own system (``rlses_run: plant: none``; pure, like plan).

No plant is simulated: ``y_from_topic`` reads y from a topic of your running system and
``theta_to_params`` applies theta to parameters of one of its nodes.  Their node names take
the plant's place: the run starts ``y_from_topic``, ``theta_to_params``, the estimator, the
controller and (by default) the recorder, each with the scenario file and a second
parameter file, exactly as :func:`rlses_ros.tools.plan.node_commands` does for a plant.

Choices that differ from a simulated plant, and why:

- real time always (your system runs on its own clock), whatever mode was asked for;
- ``--duration`` is ``y_from_topic.duration`` (counted from the first y);
- the recorder records the ES topics, ``theta_applied`` (what the target accepted) and your
  topic (unless the scenario gives its own ``recorder.topics``), and the parameters of
  every node of the run, the adapters included; there is no ``plant_state`` or ``/clock``;
- the readers each publisher waits for are those of a plant run (``plan.LOOP_TOPICS``, the
  adapters reading what the plant would), plus ``theta_to_params`` reading ``theta_hat``
  and ``y_from_topic`` reading ``theta`` (it starts with the first theta, as a plant).  The
  controller's first theta therefore waits until ``theta_to_params`` has read the target;
- the run's nodes live in the run's namespace like those of any run (two runs never mix);
  your topic and your node are outside it, so a relative ``topic`` or ``target_node`` is
  taken from the root (``tracking_error`` is ``/tracking_error``), as you would write it
  for ``ros2 topic echo``.
"""

import os

from rlses_ros.core.registry import executable
from rlses_ros.core.scenario import check_names
from rlses_ros.nodes.tables import DEFAULT_TOPICS
from rlses_ros.nodes.y_from_topic import check_field, message_type
import yaml

from .plan import LOOP_TOPICS, merge_gates, namespace_remaps, reader_counts, work_folder
from .procs import find_executable

__all__ = ['STEP_NODE', 'ADAPTERS', 'PUBLISHERS', 'resolve_run', 'recorder_topics',
           'node_commands']

#: the node whose y are the steps of the run (the plant's role in a simulated run)
STEP_NODE = 'y_from_topic'
#: the adapters, in the order the run starts them
ADAPTERS = ('y_from_topic', 'theta_to_params')
#: who publishes each topic of the loop here (the plant's topics: y only)
_PUBLISHER = {'plant': STEP_NODE, 'estimator': 'estimator', 'controller': 'controller'}
_NOT_PUBLISHED = ('plant_state', 'plant_info', '/clock')
#: topics of the run -> the node of the run that publishes them (all others are foreign)
PUBLISHERS = {'y': STEP_NODE, 'theta': 'controller', 'theta_hat': 'controller',
              'dither': 'controller', 'gradient': 'estimator',
              'theta_applied': 'theta_to_params'}


class _Quoted(str):
    """A string value written in quotes: rcl's parser reads a bare ``y`` as a bool."""


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(_Quoted, lambda dumper, text: dumper.represent_scalar(
    'tag:yaml.org,2002:str', text, style="'"))


def _write(path, node, params):
    """Write ``params`` as the ``node`` section of a ROS 2 parameter file at ``path``."""
    quoted = {k: [_Quoted(v) for v in value] if isinstance(value, list) and value and all(
        isinstance(v, str) for v in value) else value for k, value in params.items()}
    with open(path, 'w', encoding='utf-8') as f:
        yaml.dump({node: {'ros__parameters': quoted}}, f, Dumper=_Dumper,
                  default_flow_style=None)
    return path


def resolve_run(scenario, duration=None):
    """
    Resolve and check every node's parameters; return (kinds, params).

    Each node's core is built once (the adapters' reading and mapping, the estimator, the
    controller), so an inconsistent scenario fails here with one line, before any start.
    """
    estimator = scenario.run_config()['estimator']
    kinds = {'y_from_topic': 'y_from_topic', 'theta_to_params': 'theta_to_params',
             'estimator': estimator, 'controller': 'es_controller'}
    execs = {'y_from_topic': executable('y_from_topic'),
             'theta_to_params': executable('theta_to_params'),
             'estimator': executable(estimator, 'estimator'),
             'controller': executable('es_controller')}
    check_names(scenario, execs)
    params = {}
    for node, exe in execs.items():
        over = scenario.params(node)
        over['mode'] = 'realtime'
        if node == STEP_NODE and duration is not None:
            over['duration'] = float(duration)
        params[node] = exe.resolve(over, node)
        core = dict(params[node], sample_time=1.0 / params[node]['rate'])
        try:
            built = exe.build(core)
            if node == STEP_NODE:                 # the type and the field, as the node will
                check_field(message_type(core['type']), built.path, core['field'],
                            core['type'])
        except ValueError as exc:
            text = str(exc)
            raise type(exc)(text if text.startswith(f'{node}.') else f'{node}.{text}') from None
    return kinds, params


def recorder_topics(params):
    """Return the topics recorded by default: the ES topics, theta_applied, your topic."""
    topics = [t for t in DEFAULT_TOPICS if t not in _NOT_PUBLISHED] + ['theta_applied']
    yours = _absolute(params[STEP_NODE]['topic'])
    return topics + ([yours] if yours not in topics else [])


def _gates(counts):
    """Return {node: [...]} start gates and the controller's wait_for_subscribers."""
    gates = {node: [] for node in ('y_from_topic', 'theta_to_params', 'estimator',
                                   'controller')}
    for topic, n in counts.items():
        if topic == 'theta_applied':
            if n:
                gates['theta_to_params'].append(f'{topic}:{n}')
            continue
        publisher = _PUBLISHER.get(LOOP_TOPICS[topic][0])
        if n and topic != 'theta' and topic not in _NOT_PUBLISHED:
            gates[publisher].append(f'{topic}:{n}')
    return gates


def node_commands(scenario, seed=None, duration=None, record=None, workdir=None, watch=(),
                  observers=(), namespace='/'):
    """
    Return ({node name: argv}, kinds, params) of a run against your own system.

    Arguments as :func:`rlses_ros.tools.plan.node_commands` (``seed`` only goes into the
    record's metadata: nothing here is random).
    """
    kinds, params = resolve_run(scenario, duration)
    execs = {node: executable(kind) for node, kind in kinds.items()}
    recorded = ()
    if record:
        kinds['recorder'] = 'mcap_recorder'
        execs['recorder'] = executable('mcap_recorder')
        check_names(scenario, execs)
        given = scenario.params('recorder')
        if 'topics' not in given:
            given['topics'] = recorder_topics(params)
        given.update(mode='realtime', node_names=list(ADAPTERS) + ['estimator', 'controller'])
        params['recorder'] = execs['recorder'].resolve(given, 'recorder')
        recorded = params['recorder']['topics']
    workdir, scenario_path = work_folder(scenario, workdir)
    counts = reader_counts(recorded, recorder_clock=False, watch=watch, observers=observers)
    counts['theta_hat'] += 1                                 # theta_to_params reads it
    counts['theta'] += 1                     # y_from_topic too (it starts with the loop)
    # the recorder gets theta_applied from the first sample on (the target's originals)
    counts['theta_applied'] = int('theta_applied' in {t.lstrip('/') for t in recorded})
    gates = _gates(counts)
    cmds = {}
    for node in tuple(ADAPTERS) + ('estimator', 'controller') + (
            ('recorder',) if record else ()):
        names = execs[node].names
        over = {p: v for (n, p, v) in scenario.overrides if n in ('/**', node) and p in names}
        given = scenario.params(node)
        over.update({k: params[node][k] for k in params[node] if k in given})
        over.update({'mode': 'realtime', 'use_sim_time': False})
        if node == STEP_NODE:
            over['duration'] = params[node]['duration']
            over['topic'] = _absolute(params[node]['topic'])
        if node == 'theta_to_params':
            over['target_node'] = _absolute(params[node]['target_node'])
        if node == 'controller':
            over['wait_for_subscribers'] = counts['theta']
        if node in gates:
            over['start_gate'] = merge_gates(node, given.get('start_gate', []), gates[node])
        if node == 'recorder':
            over.update({'output': os.path.abspath(record), 'scenario_file': scenario.path,
                         'seed': int(seed or 0), 'topics': params['recorder']['topics'],
                         'node_names': params['recorder']['node_names'],
                         'relative_names': namespace not in ('', '/')})
        section = node if namespace in ('', '/') else f'{namespace}/{node}'
        extra = _write(os.path.join(workdir, f'{node}.params.yaml'), section, over)
        cmds[node] = find_executable(kinds[node]) + [
            '--ros-args', '--params-file', scenario_path, '--params-file', extra,
            '-r', f'__node:={node}'] + namespace_remaps(namespace)
    return cmds, kinds, params


def _absolute(name):
    """Return a topic or node name of your system from the root ('a/b' -> '/a/b')."""
    return name if name.startswith(('/', '~')) else '/' + name
