#!/bin/sh
# Run a command in a private network namespace with only the loopback up (needs root, or
# `unshare -rn` rights): its DDS traffic cannot meet, nor be slowed by, any other ROS
# process on the machine. The benchmarks' documented commands run under it, e.g.
#   benchmarks/isolated.sh .venv/bin/python benchmarks/realtime_study.py --out /tmp/rt ...
# (test/check_guards.py starts its runs the same way).
set -e
if [ "$#" -eq 0 ]; then
    echo "usage: benchmarks/isolated.sh COMMAND [ARG...]" >&2
    exit 2
fi
exec unshare -n sh -c 'ip link set lo up && exec "$@"' isolated "$@"
