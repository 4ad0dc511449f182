"""
Step times: one integer-nanosecond timeline shared by the nodes and the simulator.

Step k has the stamp ``k * step_ns(T)`` nanoseconds and the time ``ns_to_time(stamp)``;
every process computes t_k with the same integer arithmetic and the same division, so the
float t_k (and with it the dither sin(w t_k)) is bit-identical everywhere.
"""

__all__ = ['step_ns', 'ns_to_time', 'stamp_ns', 'FINAL_FRAME']

#: ``header.frame_id`` of the last step of a run (duration reached or the wheel stopped);
#: in a run it carries the run's tag after a '#' (``rlses_ros.nodes.seal.frame_of``)
FINAL_FRAME = 'final'


def step_ns(sample_time):
    """Sample time in integer nanoseconds."""
    return int(round(float(sample_time) * 1e9))


def ns_to_time(ns):
    """Time in s of an integer-nanosecond stamp."""
    return int(ns) / 1e9


def stamp_ns(stamp):
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
