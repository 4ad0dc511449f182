"""
Run records: MCAP files written and read the way rosbag2 does (see the modules).

- :mod:`~rlses_ros.records.writer`: :class:`RunWriter` (crash safe, ``ros2`` profile);
- :mod:`~rlses_ros.records.reader`: :func:`read_run` (no ROS needed: decodes from the
  schemas in the file);
- :mod:`~rlses_ros.records.arrays`: :func:`run_data`, the per-step arrays of a run;
- :mod:`~rlses_ros.records.msgdefs`, :mod:`~rlses_ros.records.cdr`: message definitions
  and CDR helpers.
"""
