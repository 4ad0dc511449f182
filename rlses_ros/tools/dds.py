"""
The DDS set-up of a run: the Fast DDS profile every process of ``rlses run`` uses.

Participants announce themselves every 0.25 s instead of every 3 s: with discovery on
localhost only (unicast), a participant that starts before another learns of it at its next
periodic announcement (1 to 3.5 s by default, 0.1 s with this profile; the in-process
monitor starts before the nodes, and the controller waits for it).  Reliable writers send a
heartbeat every 50 ms instead of every 3 s: a reliable reader delivers in order, so one
sample lost in transit holds back everything after it until a heartbeat lets the reader ask
for it again; with the default that is up to 3 s, longer than a short or interrupted run
(docs/design.md, "Start").
"""

import os

__all__ = ['DISCOVERY_PROFILE', 'discovery_env']

DISCOVERY_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rlses_participant" is_default_profile="true">
    <rtps>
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
_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def discovery_env(env, directory):
    """Add :data:`DISCOVERY_PROFILE` (written to ``directory``) to ``env`` unless it has one."""
    if not any(env.get(v) for v in _PROFILE_VARS):
        path = os.path.join(directory, 'fastdds_profile.xml')
        with open(path, 'w', encoding='utf-8') as f:
            f.write(DISCOVERY_PROFILE)
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    return env
