"""
Parameter tables of the ROS executables that are not ES nodes: recorder and player.

Kept apart from the node code (which needs rclpy) so that ``rlses params``, the README
generator and the run plan read them without ROS; each is registered as an
:class:`~rlses_ros.core.registry.Executable` through the entry point group
``rlses_ros.nodes``, like any plug-in.
"""

import dataclasses

from rlses_ros.core.params import ParamSpec
from rlses_ros.core.registry import Executable

__all__ = ['DEFAULT_TOPICS', 'RECORDER_PARAMS', 'PLAYER_PARAMS', 'RECORDER', 'PLAYER']


def _read_only(specs):
    return [dataclasses.replace(s, read_only=True) for s in specs]


#: topics recorded by default
DEFAULT_TOPICS = ['y', 'theta', 'theta_hat', 'dither', 'gradient', 'plant_state',
                  'plant_info', '/clock', '/diagnostics']
#: parameters of ``mcap_recorder`` (read-only: fixed for the whole recording)
RECORDER_PARAMS = _read_only([
    ParamSpec('output', 'run.mcap', 'MCAP file to write (its folder is created)', 'string'),
    ParamSpec('topics', DEFAULT_TOPICS, 'topics to record', 'string_array'),
    ParamSpec('mode', 'lockstep', "QoS of the ES topics: 'lockstep' or 'realtime'", 'string',
              choices=('lockstep', 'realtime')),
    ParamSpec('scenario_file', '', "scenario whose text goes into the metadata ('': none)",
              'string'),
    ParamSpec('seed', 0, 'seed of the run, stored in the metadata', 'int'),
    ParamSpec('node_names', ['plant', 'estimator', 'controller'],
              'nodes whose parameters go into the metadata', 'string_array'),
    ParamSpec('relative_names', False, 'record each topic under its name relative to the '
              "recorder's namespace ('/ns/y' as '/y'; `rlses run` sets true: the namespace of "
              'a run only keeps runs apart)', 'bool'),
    ParamSpec('param_timeout', 10.0, 's to wait for those parameters and plant_info before '
              'the metadata is written', low=0.0),
    ParamSpec('exit_when_done', True, "lockstep: finish the file and exit 0 once the 'final' "
              'step of every recorded y, plant_state and gradient is in (false: record until '
              'stopped; `rlses run` sets false and stops the recorder itself)', 'bool'),
])

#: parameters of ``mcap_player``
PLAYER_PARAMS = _read_only([
    ParamSpec('input', '', 'MCAP file to replay', 'string'),
    ParamSpec('rate', 1.0, 'time factor of the replay (0: as fast as possible)', low=0.0),
    ParamSpec('topics', [], 'recorded topics to replay (empty: all but /diagnostics)',
              'string_array'),
    ParamSpec('publish_clock', True, 'publish /clock from the log times', 'bool'),
    ParamSpec('mode', 'lockstep', "QoS of the ES topics: 'lockstep' or 'realtime'", 'string',
              choices=('lockstep', 'realtime')),
    ParamSpec('exit_when_done', True, 'exit after the last message is acknowledged', 'bool'),
    ParamSpec('wait_subscribers', 0, 'subscribers every waiting topic needs before the start',
              'int', low=0),
    ParamSpec('wait_topics', [], 'topics that wait for subscribers (empty: all and /clock)',
              'string_array'),
    ParamSpec('wait_timeout', 10.0, 's to wait for subscribers at most', low=0.0),
    ParamSpec('ack_timeout', 5.0, 's to wait for acknowledgements per publisher at most',
              low=0.0),
    ParamSpec('pace_topic', '', 'after each step with every pace_inputs topic, wait for a '
              'JointState with the stamp of the step on this topic (empty: do not wait)',
              'string'),
    ParamSpec('pace_inputs', ['y', 'theta', 'dither'], 'topics whose step is answered on '
              'pace_topic',
              'string_array'),
    ParamSpec('pace_timeout', 5.0, 's to wait for one answer on pace_topic at most', low=0.0),
])

RECORDER = Executable('mcap_recorder', 'recorder', tuple(RECORDER_PARAMS), None,
                      'records every ES topic, /clock and /diagnostics to MCAP', es_node=False)
PLAYER = Executable('mcap_player', 'player', tuple(PLAYER_PARAMS), None,
                    'republishes a record on its timeline with /clock', es_node=False)
