"""
``rlses run --foxglove PORT``: a Foxglove WebSocket client follows a run, lockstep and real time.

The client (``websockets``, protocol ``foxglove.sdk.v1``) subscribes to ``/y`` and to the
named view ``/rlses/plant_state`` while ``rlses run`` goes on, decodes the CDR payloads with
the schema the server advertised, and compares them with the run's record.  The shipped
layout names only topics the bridge serves.
"""

import json
from pathlib import Path
import signal
import socket
import struct
import time

from conftest import quadratic_scenario, TIMEOUT, write_scenario
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
import pytest
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.nodes.seal import frame_of
from rlses_ros.records.reader import read_run
from rlses_ros.tools.procs import find_executable
from websockets.sync.client import connect

REPO = Path(__file__).resolve().parent.parent


def free_port():
    """Return a TCP port that is free on the loopback now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def connect_when_up(port, process, deadline):
    """Connect to the bridge once it listens (fail if the run exits first)."""
    while True:
        try:
            return connect(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1'],
                           open_timeout=5, max_size=None)
        except OSError:
            assert process.poll() is None, f'rlses run exited ({process.returncode})'
            assert time.monotonic() < deadline, 'the Foxglove server did not come up'
            time.sleep(0.05)


def advertised(ws, topics, deadline):
    """Read control messages until every topic in ``topics`` is advertised; return them."""
    channels = {}
    while not set(topics) <= set(channels):
        assert time.monotonic() < deadline, f'advertised only {sorted(channels)}'
        message = ws.recv(timeout=TIMEOUT)
        if isinstance(message, str):
            body = json.loads(message)
            if body.get('op') == 'advertise':
                channels.update({c['topic']: c for c in body['channels']})
    return channels


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_websocket_client_decodes_y_while_the_run_goes_on(mode, ros_env, nodes, tmp_path):
    """
    Lockstep: the run waits for the client, which sees every step.

    Real time: nothing waits for the bridge's readers (each DDS match comes when it comes,
    seconds late on a loaded machine), so the run has no duration and is stopped (SIGINT)
    once the client has decoded 20 y and a plant_state view; every y it decoded is the
    record's, but for those after the record's last (the recorder stopped before them).
    """
    realtime = mode == 'realtime'
    path = write_scenario(tmp_path / 'fox.yaml',
                          quadratic_scenario(duration=0.0 if realtime else 2.0))
    output = tmp_path / 'fox.mcap'
    port = free_port()
    argv = find_executable('rlses') + ['run', path, '-o', str(output), '--foxglove', str(port),
                                       '--domain-id', ros_env['ROS_DOMAIN_ID']]
    if realtime:
        argv.append('--realtime')
    run = nodes.start('rlses', argv)
    deadline = time.monotonic() + TIMEOUT
    received, views = {}, []
    with connect_when_up(port, run, deadline) as ws:
        channels = advertised(ws, ['/y', '/rlses/plant_state', '/theta', '/gradient'],
                              deadline)
        y = channels['/y']
        assert (y['encoding'], y['schemaEncoding'], y['schemaName']) == (
            'cdr', 'ros2msg', 'sensor_msgs/msg/JointState')
        decode = DecoderFactory().decoder_for('cdr', Schema(
            id=1, name=y['schemaName'], encoding='ros2msg', data=y['schema'].encode()))
        ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': 1, 'channelId': y['id']},
            {'id': 2, 'channelId': channels['/rlses/plant_state']['id']}]}))
        final = False
        while not (final or realtime and len(received) >= 20 and views) and run.poll() is None:
            assert time.monotonic() < deadline, f'{len(received)} y messages so far'
            try:
                message = ws.recv(timeout=1.0)
            except TimeoutError:
                continue
            if not isinstance(message, bytes) or message[0] != 1:
                continue                                   # 1: MessageData
            subscription, log_time = struct.unpack_from('<IQ', message, 1)
            if subscription == 2:
                views.append(json.loads(message[13:]))
                continue
            msg = decode(message[13:])
            stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
            assert log_time == stamp                          # the record's time line
            received[stamp] = list(msg.position)
            final = frame_of(msg.header.frame_id) == FINAL_FRAME
    if realtime:
        run.send_signal(signal.SIGINT)
    run.wait(timeout=TIMEOUT)
    assert run.returncode == (128 + signal.SIGINT if realtime else 0), \
        Path(run.log_path).read_text()[-3000:]
    record = read_run(str(output))
    recorded = {m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec: list(m.position)
                for m in record.messages['/y']}
    assert received and recorded
    assert all(s > max(recorded) for s in set(received) - set(recorded))
    assert all(received[s] == recorded[s] for s in set(received) & set(recorded))  # decoded
    if not realtime:
        assert len(received) == len(recorded) == 200 and final   # the client saw every step
    else:
        assert len(set(received) & set(recorded)) >= 10, (len(received), len(recorded))
    assert views and {'y_true', 'theta_star_0', 'y_star'} <= set(views[-1])
    assert views[-1]['theta_star_0'] == pytest.approx(0.5)       # u_star of the scenario


def test_the_layout_uses_only_served_topics():
    from rlses_ros.tools.foxglove_layout import layout_json, served_topics
    shipped = (REPO / 'config' / 'foxglove' / 'rlses.json').read_text()
    assert json.loads(shipped) == json.loads(layout_json()), (
        'config/foxglove/rlses.json is stale: run `rlses foxglove-layout`')
    text = json.dumps(json.loads(shipped))
    used = {p.split('.')[0] for p in _paths(json.loads(shipped))}
    assert used and used <= served_topics(), used - served_topics()
    for needle in ('/theta.position[0]', '/theta_hat.position[0]', '/rlses/plant_state.theta_'
                   'star_0', '/y.position[0]', '/rlses/plant_state.y_star', '/gradient.position',
                   '/gradient.velocity', '/rlses/plant_state.slip', '/diagnostics'):
        assert needle in text, needle


def _paths(node):
    """Yield every message path (a string starting with '/') in a layout."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key in ('value', 'topicPath') and isinstance(value, str) and value.startswith('/'):
                yield value
            else:
                yield from _paths(value)
    elif isinstance(node, list):
        for item in node:
            yield from _paths(item)
