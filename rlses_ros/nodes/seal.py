"""
Samples that prove they come from the run: a keyed tag in every ES message of a run.

rclpy 7.1 (Jazzy) gives a subscription callback no publisher GID (its message info holds
timestamps and sequence numbers only), and the wheels' Fast DDS has no DDS-Security, so a
node cannot tell from DDS who sent a sample.  ``rlses run`` therefore gives every node of a
run a secret run key (environment variable :data:`KEY_VARIABLE`, 32 random bytes as hex;
never a ROS parameter, which anyone in the domain can read) and every ES sample carries a
tag: a keyed BLAKE2b digest of the topic, the stamp, the frame and the values, appended to
``header.frame_id`` as ``'#' + 24 hex digits`` (``'final#5c0e...'``).  A node with a key
takes a sample only if its tag is right (others: ``dropped/<topic>/foreign``); a node
without a key (started by hand, a replay) accepts every sample and reads the frame without
its tag (:func:`frame_of`).  The tag binds the values to their topic and step, so a
recorded or overheard sample cannot be replayed on another topic or step; a copy of a
genuine sample on its own topic and step is a duplicate, dropped as repeated.

What this does not stop is written in the README ("Guarantees"): a process of the same user
can read the key from ``/proc/<pid>/environ``; anyone in the domain can read every sample,
flood a topic (the nodes drop the flood at the cost of the CPU to check it) or take part in
discovery.
"""

import hashlib
import hmac
import os
import secrets
import struct

__all__ = ['KEY_VARIABLE', 'RUN_TOPICS', 'RunSeal', 'frame_of', 'new_key']

#: environment variable that carries the run key (hex) to the nodes of a run
KEY_VARIABLE = 'RLSES_RUN_KEY'
#: separator of the tag in ``header.frame_id``
SEPARATOR = '#'
#: the JointState topics the nodes of a run tag (relative to the run's namespace)
RUN_TOPICS = frozenset({'y', 'theta', 'theta_hat', 'gradient', 'plant_state', 'dither',
                        'theta_applied'})
_TAG_BYTES = 12
_STAMP = struct.Struct('<q')


def new_key():
    """Return a new run key (64 hex digits)."""
    return secrets.token_hex(32)


def frame_of(frame_id):
    """Return the frame of a ``header.frame_id`` without its tag ('final#ab12...' -> 'final')."""
    return frame_id.split(SEPARATOR, 1)[0]


def _values(values):
    values = tuple(values)
    return struct.pack(f'<I{len(values)}d', len(values), *values)


class RunSeal:
    """
    Tag the samples a node publishes and check those it receives, with the run's key.

    Parameters
    ----------
    key : str or None
        The run key (hex); default: :data:`KEY_VARIABLE` of the environment.  Without a
        key every sample is accepted and nothing is tagged.

    """

    def __init__(self, key=None):
        key = os.environ.get(KEY_VARIABLE, '') if key is None else key
        self.key = bytes.fromhex(key) if key else None

    @property
    def enabled(self):
        """Return True when the node has a run key."""
        return self.key is not None

    def _tag(self, topic, stamp, frame, position, velocity, effort):
        digest = hashlib.blake2b(digest_size=_TAG_BYTES, key=self.key)
        digest.update(topic.encode() + b'\0' + _STAMP.pack(int(stamp)) + frame.encode() + b'\0')
        digest.update(_values(position) + _values(velocity) + _values(effort))
        return digest.hexdigest()

    def frame(self, topic, stamp, frame, position, velocity=(), effort=()):
        """Return the ``frame_id`` of a sample to publish: ``frame`` and its tag."""
        if self.key is None:
            return frame
        return frame + SEPARATOR + self._tag(topic, stamp, frame, position, velocity, effort)

    def check(self, topic, stamp, frame_id, position, velocity=(), effort=()):
        """
        Return (frame, genuine) of a received sample.

        ``topic``: the topic's name in the run (``y``, relative); ``genuine`` is True without
        a key, else only for a sample whose tag is that of its topic, stamp and values.
        """
        frame, _, tag = frame_id.partition(SEPARATOR)
        if self.key is None:
            return frame, True
        expected = self._tag(topic, stamp, frame, position, velocity, effort)
        return frame, hmac.compare_digest(tag, expected)

    def seal(self, topic, msg):
        """Tag a JointState message in place (its frame_id) and return it."""
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        msg.header.frame_id = self.frame(topic, ns, msg.header.frame_id, msg.position,
                                         msg.velocity, msg.effort)
        return msg

    def unseal(self, topic, msg):
        """Return (frame, genuine) of a received JointState message (see :meth:`check`)."""
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        return self.check(topic, ns, msg.header.frame_id, msg.position, msg.velocity,
                          msg.effort)
