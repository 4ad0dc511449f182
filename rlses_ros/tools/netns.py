"""
Two machines on one: network namespaces joined by a delaying link (``ip netns``, root only).

The deployment users make is the plant (the robot) on one computer and the ES nodes on
another.  :class:`Link` builds that on one machine: namespaces ``<name>_a`` and
``<name>_b`` (the two computers: loopback and one veth each, 10.x.y.1/24 and 10.x.y.2/24,
a multicast route for DDS discovery) and ``<name>_m``, the wire between them: the other
ends of both veth pairs, joined by :func:`bridge`, a user-space Ethernet bridge that holds
every frame for ``delay`` +- ``jitter`` ms (uniform, seeded; frames may overtake each other,
as with ``tc netem delay D J``).  Nothing else is in those namespaces, so no traffic leaves
the machine.  ``tc netem`` is not used because kernels without the ``sch_netem`` module (as
the one this was written on: 'Specified qdisc kind is unknown') cannot run it; the bridge
behaves the same everywhere.

A command runs on a side behind :meth:`Link.prefix` (``ip netns exec``); the processes
there find each other by DDS discovery over the link (:func:`udp_env`: the discovery range
SUBNET and a Fast DDS profile with the UDPv4 transport only, so that the data really
crosses the link instead of shared memory).

    python -m rlses_ros.tools.netns bridge DEV1 DEV2 [--delay-ms D] [--jitter-ms J]
    python -m rlses_ros.tools.netns run SCENARIO --plant-netns NS [--realtime] [...]

``run`` is ``rlses run`` with the plant started in namespace NS (run it in the other one:
its monitor, the recorder, the estimator and the controller stay there) and the summary
printed as JSON.
"""

import argparse
import heapq
import os
import random
import select
import shutil
import signal
import socket
import subprocess
import sys
import time

__all__ = ['Link', 'available', 'bridge', 'udp_env', 'UDP_PROFILE']

_ETH_P_ALL = 0x0003
_PACKET_OUTGOING = 4

#: Fast DDS profile of a two-namespace run: UDPv4 only, and the timing of tools.dds
UDP_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_only</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="rlses_participant" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>udp_only</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>10</sec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="rlses_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""


def available():
    """Return None if network namespaces can be made here, else the reason why not."""
    if shutil.which('ip') is None:
        return "the 'ip' command (iproute2) is not installed"
    if os.geteuid() != 0:
        return 'ip netns needs root'
    name = f'rlses_probe_{os.getpid()}'
    made = subprocess.run(['ip', 'netns', 'add', name], capture_output=True, text=True)
    if made.returncode != 0:
        return f'ip netns add failed: {made.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', name], capture_output=True)
    return None


def udp_env(env, directory):
    """Set discovery over the link and :data:`UDP_PROFILE` (written to ``directory``)."""
    path = os.path.join(directory, 'fastdds_udp_profile.xml')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(UDP_PROFILE)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    env.pop('ROS_STATIC_PEERS', None)
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    return env


class Link:
    """
    Sides ``a`` and ``b`` joined through a delaying bridge in ``m``; all removed on exit.

    Parameters
    ----------
    name : str, optional
        Prefix of the namespaces (unique on the machine: namespaces are global).
    delay_ms, jitter_ms : float
        The link's one-way delay and its jitter (see :func:`bridge`).
    seed : int
        Seed of the jitter.

    """

    def __init__(self, name=None, delay_ms=0.0, jitter_ms=0.0, seed=1):
        tag = os.getpid() % 100_000
        self.name = name or f'rlses{tag}'
        subnet = f'10.{200 + tag % 50}.{tag % 250}'
        self.namespaces = {side: f'{self.name}_{side}' for side in 'abm'}
        self.devices = {side: f'{self.name}{side}'[-15:] for side in 'ab'}
        self.wire = {side: f'{self.name}m{side}'[-15:] for side in 'ab'}
        self.addresses = {'a': f'{subnet}.1', 'b': f'{subnet}.2'}
        self.delay_ms, self.jitter_ms, self.seed = delay_ms, jitter_ms, seed
        self.process = None

    def _ip(self, *args, side=None):
        cmd = ['ip'] + (['-n', self.namespaces[side]] if side else []) + list(args)
        subprocess.run(cmd, check=True, capture_output=True, text=True)

    def __enter__(self):
        """Create the namespaces and the link; start the bridge."""
        try:
            for ns in self.namespaces.values():
                self._ip('netns', 'add', ns)
            self._ip('link', 'set', 'lo', 'up', side='m')
            for side in 'ab':
                dev, wire = self.devices[side], self.wire[side]
                self._ip('link', 'add', dev, 'netns', self.namespaces[side], 'type', 'veth',
                         'peer', 'name', wire, 'netns', self.namespaces['m'])
                self._ip('link', 'set', 'lo', 'up', side=side)
                self._ip('addr', 'add', f'{self.addresses[side]}/24', 'dev', dev, side=side)
                self._ip('link', 'set', dev, 'up', side=side)
                self._ip('route', 'add', '224.0.0.0/4', 'dev', dev, side=side)
                self._ip('link', 'set', wire, 'up', side='m')
            self.set_delay(self.delay_ms, self.jitter_ms)
        except (subprocess.CalledProcessError, RuntimeError) as err:
            self.__exit__()
            detail = err.stderr.strip() if isinstance(err, subprocess.CalledProcessError) \
                else str(err)
            raise RuntimeError(f'cannot build the link: {detail}') from None
        return self

    def __exit__(self, *exc):
        """Stop the bridge and remove the namespaces (and with them the veth pairs)."""
        self._stop_bridge()
        for ns in self.namespaces.values():
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)

    def _stop_bridge(self):
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.process = None

    def set_delay(self, delay_ms, jitter_ms=0.0):
        """(Re)start the bridge with a one-way delay of ``delay_ms`` +- ``jitter_ms``."""
        self._stop_bridge()
        self.delay_ms, self.jitter_ms = delay_ms, jitter_ms
        self.process = subprocess.Popen(
            self.prefix('m') + [sys.executable, '-m', 'rlses_ros.tools.netns', 'bridge',
                                self.wire['a'], self.wire['b'], '--delay-ms', str(delay_ms),
                                '--jitter-ms', str(jitter_ms), '--seed', str(self.seed)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        line = self.process.stdout.readline()          # the bridge says when it is bound
        if line.strip() != b'ready':
            raise RuntimeError(f'the bridge did not start: {self.process.stderr.read()!r}')

    def prefix(self, side):
        """Return the command prefix that runs a command on side ``'a'``, ``'b'``, ``'m'``."""
        return ['ip', 'netns', 'exec', self.namespaces[side]]


def _zero_udp_checksum(frame):
    """
    Return an IPv4/UDP frame with its checksum set to 0 ('none', valid for IPv4).

    A veth leaves the checksum to an offload that never comes for a frame forwarded from
    user space; without a checksum the receiver accepts the datagram as it is.
    """
    if len(frame) < 34 or frame[12:14] != b'\x08\x00' or frame[23] != 17:
        return frame
    ihl = (frame[14] & 0x0F) * 4
    if frame[20] & 0x1F or frame[21]:                   # a later fragment: no UDP header
        return frame
    at = 14 + ihl + 6
    return frame[:at] + b'\x00\x00' + frame[at + 2:]


def bridge(dev1, dev2, delay_ms=0.0, jitter_ms=0.0, seed=1, ready=None):
    """
    Forward every Ethernet frame between ``dev1`` and ``dev2``, each held for its delay.

    The delay of a frame is ``delay_ms`` + uniform(-``jitter_ms``, ``jitter_ms``) (at least
    0), drawn from a stream seeded with ``seed``; frames leave in the order of their due
    times.  Runs until SIGTERM / SIGINT.  ``ready()`` is called once both are bound.
    """
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *a: stop.append(1))
    rng = random.Random(seed)
    socks = {}
    for dev in (dev1, dev2):
        sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(_ETH_P_ALL))
        sock.bind((dev, 0))
        sock.setblocking(False)
        socks[dev] = sock
    other = {socks[dev1]: socks[dev2], socks[dev2]: socks[dev1]}
    queue, count = [], 0
    if ready is not None:
        ready()
    while not stop:
        now = time.monotonic()
        while queue and queue[0][0] <= now:
            _, _, out, frame = heapq.heappop(queue)
            try:
                out.send(frame)
            except OSError:
                pass                                     # (the far end went down)
        timeout = max(0.0, queue[0][0] - now) if queue else 0.2
        try:
            readable, _, _ = select.select(list(other), [], [], timeout)
        except InterruptedError:
            continue
        for sock in readable:
            while True:
                try:
                    frame, address = sock.recvfrom(65536)
                except (BlockingIOError, InterruptedError):
                    break
                if address[2] == _PACKET_OUTGOING:      # our own sends on this device
                    continue
                delay = max(0.0, delay_ms + rng.uniform(-jitter_ms, jitter_ms)) / 1e3
                count += 1
                heapq.heappush(queue, (time.monotonic() + delay, count, other[sock],
                                       _zero_udp_checksum(frame)))


def run_split(argv):
    """``run``: ``rlses run`` with the plant in another namespace; print the summary JSON."""
    import json
    import tempfile
    from rlses_ros.core.scenario import load_scenario
    from .run import run_scenario, summarize
    ap = argparse.ArgumentParser(prog='rlses_ros.tools.netns run')
    ap.add_argument('scenario')
    ap.add_argument('--plant-netns', required=True, help='namespace of the plant')
    ap.add_argument('-o', '--output')
    ap.add_argument('--seed', type=int)
    ap.add_argument('--duration', type=float)
    ap.add_argument('--set', action='append', default=[])
    ap.add_argument('--realtime', action='store_true')
    ap.add_argument('--domain-id', type=int)
    args = ap.parse_args(argv)
    udp_env(os.environ, tempfile.mkdtemp(prefix='rlses_netns_'))
    scenario = load_scenario(args.scenario).with_overrides(args.set)
    result = run_scenario(scenario, args.output, args.seed, args.duration, args.realtime,
                          record=args.output is not None, progress=False,
                          domain_id=args.domain_id,
                          prefixes={'plant': ['ip', 'netns', 'exec', args.plant_netns]})
    print(json.dumps(summarize(result)))
    return 0


def main(argv=None):
    """``python -m rlses_ros.tools.netns bridge|run ...``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ['run']:
        return run_split(argv[1:])
    ap = argparse.ArgumentParser(prog='rlses_ros.tools.netns', description=__doc__.split(
        '\n\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    sub.add_parser('run', help='rlses run with the plant in another namespace')
    br = sub.add_parser('bridge', help='forward frames between two devices with a delay')
    br.add_argument('dev1')
    br.add_argument('dev2')
    br.add_argument('--delay-ms', type=float, default=0.0)
    br.add_argument('--jitter-ms', type=float, default=0.0)
    br.add_argument('--seed', type=int, default=1)
    args = ap.parse_args(argv)
    bridge(args.dev1, args.dev2, args.delay_ms, args.jitter_ms, args.seed,
           ready=lambda: print('ready', flush=True))
    return 0


if __name__ == '__main__':
    sys.exit(main())
