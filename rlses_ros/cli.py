"""
The ``rlses`` command: run, report, export, plot, replay, simulate, demo.

``rlses run`` starts the nodes of a scenario as processes (see :mod:`rlses_ros.runner`);
``report`` / ``export`` / ``plot`` read MCAP records (:mod:`rlses_ros.analysis`);
``replay`` republishes a record (:mod:`rlses_ros.replay`); ``simulate`` runs a scenario
in the offline simulator; ``demo`` runs the paper's comparisons (:mod:`rlses_ros.demo`).
"""

import sys

__all__ = ['main']

_USAGE = """usage: rlses COMMAND [ARGS]

commands:
  run SCENARIO.yaml [-o RUN.mcap] [--seed N] [--duration S] [--set NODE.PARAM=VALUE] [--realtime]
  report RUN.mcap [RUN.mcap ...] [--json]
  export RUN.mcap -o OUT.csv
  plot RUN.mcap [RUN.mcap ...] -o FIG.png
  replay RUN.mcap [--rate R] [--estimator rls|demod --params-file S.yaml -o OUT.mcap]
  simulate SCENARIO.yaml [--seed N] [--duration S] [--set ...] [--json]   (offline, no ROS)
  demo [--out DIR] [--offline]     the paper's comparisons, RLS against classical
  params [EXECUTABLE ...]          the declared parameters (defaults, ranges) as Markdown

`rlses COMMAND -h` shows the options of a command."""


def _command(name):
    if name == 'run':
        from .runner import run_main
        return run_main
    if name in ('report', 'export', 'plot'):
        from . import analysis
        return getattr(analysis, f'{name}_main')
    if name == 'replay':
        from .replay import replay_main
        return replay_main
    if name == 'simulate':
        from .demo import simulate_main
        return simulate_main
    if name == 'params':
        return params_main
    if name == 'demo':
        from .demo import demo_main
        return demo_main
    return None


def params_main(argv=None):
    """Print the parameter tables of the executables (all when none is named)."""
    from .factory import ALL_PARAMS
    from .params import COMMON
    names = argv or list(ALL_PARAMS)
    unknown = [n for n in names if n not in ALL_PARAMS]
    if unknown:
        print(f'rlses params: unknown executable {unknown[0]!r}: one of {sorted(ALL_PARAMS)}',
              file=sys.stderr)
        return 2
    common = {s.name for s in COMMON}
    rows = [('every node (put them under `/**`)', COMMON)]
    rows += [(f'`{n}`', [s for s in ALL_PARAMS[n] if s.name not in common]) for n in names]
    for title, specs in rows:
        print(f'\n{title}:\n\n| parameter | default | allowed | meaning |\n|---|---|---|---|')
        for s in specs:
            print(f'| `{s.name}` | `{s.default}` | {s.range_text()} | {s.description} |')
    return 0


def main(argv=None):
    """Entry point of ``rlses``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ('-h', '--help', 'help'):
        print(_USAGE)
        return 0 if argv else 1
    func = _command(argv[0])
    if func is None:
        print(f'rlses: unknown command {argv[0]!r}\n\n{_USAGE}', file=sys.stderr)
        return 2
    code = func(argv[1:])
    return 0 if code is None else int(code)


if __name__ == '__main__':
    sys.exit(main())
