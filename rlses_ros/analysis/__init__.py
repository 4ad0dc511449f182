"""
Offline analysis of run records: ``rlses report``, ``rlses export`` and ``rlses plot``.

Each command reads its runs with :func:`rlses_ros.records.reader.read_run`, so a file cut
short or never finished (a recorder killed with SIGKILL) is read as far as it is intact; a
line on stderr says so.  The entry points take the arguments after the sub-command, e.g.
``report_main(['run.mcap', '--json'])``, and return the exit status.
"""
