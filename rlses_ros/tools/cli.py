"""
The ``rlses`` command: run, report, export, plot, replay, simulate, demo.

``rlses run`` starts the nodes of a scenario as processes (:mod:`rlses_ros.tools.run`);
``report`` / ``export`` / ``plot`` read MCAP records (:mod:`rlses_ros.analysis`);
``replay`` republishes a record (:mod:`rlses_ros.tools.replay`); ``simulate`` runs a
scenario in the offline simulator; ``sweep`` runs it over seeds and a parameter grid
(:mod:`rlses_ros.tools.sweep`); ``demo`` runs the paper's comparisons
(:mod:`rlses_ros.tools.demo`); ``params`` prints the parameter tables of the registry.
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
  sweep SCENARIO.yaml --seeds 1-20 [--grid NODE.PARAM=[v1,v2]]... [--engine local|ray] -o DIR
  demo [--out DIR] [--offline]     the paper's comparisons, RLS against classical
  params [EXECUTABLE ...]          the declared parameters (defaults, ranges) as Markdown
  launch-files [--check]           write launch/*.launch.xml from config/ (developers)
  foxglove-layout [-o FILE]        write the Foxglove layout config/foxglove/rlses.json

`rlses COMMAND -h` shows the options of a command."""


def _command(name):
    if name == 'run':
        from .run import run_main
        return run_main
    if name in ('report', 'export', 'plot'):
        import importlib
        return getattr(importlib.import_module(f'rlses_ros.analysis.{name}'), f'{name}_main')
    if name == 'replay':
        from .replay import replay_main
        return replay_main
    if name == 'simulate':
        from .demo import simulate_main
        return simulate_main
    if name == 'sweep':
        from .sweep import sweep_main
        return sweep_main
    if name == 'params':
        return params_main
    if name == 'demo':
        from .demo import demo_main
        return demo_main
    if name == 'foxglove-layout':
        from .foxglove_layout import foxglove_layout_main
        return foxglove_layout_main
    if name == 'launch-files':
        from .launchgen import launch_files_main
        return launch_files_main
    return None


#: the README block that ``rlses params --readme README.md`` rewrites
README_BEGIN = '<!-- rlses params: begin (generated: rlses params --readme README.md) -->'
README_END = '<!-- rlses params: end -->'


def params_main(argv=None):
    """Print the parameter tables of the executables (all when none is named)."""
    import argparse
    import contextlib
    import io
    ap = argparse.ArgumentParser(
        prog='rlses params', description='Print the declared parameters of the executables '
        '(defaults, allowed ranges, meaning) as Markdown tables.')
    ap.add_argument('executables', nargs='*', metavar='EXECUTABLE',
                    help='executables to show (default: every registered one)')
    ap.add_argument('--readme', metavar='README.md',
                    help='rewrite the generated parameter block of this file instead')
    args = ap.parse_args(argv)
    if args.readme:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            code = _print_params(args.executables)
        if code:
            return code
        with open(args.readme, encoding='utf-8') as f:
            text = f.read()
        if README_BEGIN not in text or README_END not in text:
            print(f'rlses params: {args.readme}: no generated block ({README_BEGIN})',
                  file=sys.stderr)
            return 2
        head, rest = text.split(README_BEGIN, 1)
        tail = rest.split(README_END, 1)[1]
        with open(args.readme, 'w', encoding='utf-8') as f:
            f.write(head + README_BEGIN + '\n' + out.getvalue() + '\n' + README_END + tail)
        return 0
    return _print_params(args.executables)


def _print_params(names):
    from rlses_ros.core.params import COMMON, NODE_MACHINERY
    from rlses_ros.core.registry import executables
    known = executables()
    names = names or list(known)
    unknown = [n for n in names if n not in known]
    if unknown:
        print(f'rlses params: unknown executable {unknown[0]!r}: one of {sorted(known)}',
              file=sys.stderr)
        return 2
    shared = COMMON + NODE_MACHINERY
    rows = [('every ES node (put them under `/**`)', COMMON),
            ('every ES node, the node process', NODE_MACHINERY)]
    for name in names:
        exe = known[name]           # its own specs, and the shared ones it declares its way
        own = [s for s in exe.all_specs if not (exe.es_node and s in shared)]
        rows.append((f'`{name}`', own))
    for title, specs in rows:
        print(f'\n{title}:\n\n| parameter | default | allowed | meaning |\n|---|---|---|---|')
        for s in specs:
            print(f'| `{s.name}` | `{s.default}` | {s.range_text()} | {s.description} |')
    return 0


def main(argv=None):
    """Entry point of ``rlses``: the command's exit code; 2 and one line for bad input."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ('-h', '--help', 'help'):
        print(_USAGE)
        return 0 if argv else 1
    func = _command(argv[0])
    if func is None:
        print(f'rlses: unknown command {argv[0]!r}\n\n{_USAGE}', file=sys.stderr)
        return 2
    from rlses_ros.core.errors import one_line, RlsesError
    try:
        code = func(argv[1:])
    except KeyboardInterrupt:
        return 130
    except (RlsesError, OSError) as exc:          # (each command reports its own first)
        print(f'rlses {argv[0]}: error: {one_line(exc)}', file=sys.stderr)
        return 2
    return 0 if code is None else int(code)


if __name__ == '__main__':
    sys.exit(main())
