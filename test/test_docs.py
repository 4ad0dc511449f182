"""The README's parameter reference is the parameter table the nodes declare."""

import contextlib
import io
import os

from rlses_ros.tools.cli import params_main, README_BEGIN, README_END

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_readme_parameter_tables_are_the_declared_parameters():
    """The README block is what ``rlses params --readme README.md`` writes, exactly."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert params_main([]) == 0
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    block = readme.split(README_BEGIN, 1)[1].split(README_END, 1)[0]
    rows = [line for line in out.getvalue().splitlines() if line.startswith('| `')]
    assert len(rows) > 60 and '`mcap_recorder`' in out.getvalue()
    assert block.strip() == out.getvalue().strip(), (
        'README parameter tables are stale: run `rlses params --readme README.md`')


def test_readme_gives_the_two_commands():
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    assert 'make demo' in readme and 'make test' in readme
    with open(os.path.join(ROOT, '.ci', 'run'), encoding='utf-8') as f:
        assert 'make test' in f.read()


def test_every_subcommand_and_option_has_help(capsys):
    """``rlses COMMAND --help`` works for every command and describes every option."""
    import pytest
    from rlses_ros.tools.cli import _USAGE, main
    commands = [line.split()[0] for line in _USAGE.split('commands:')[1].splitlines()
                if line.startswith('  ') and line.split()]
    assert {'run', 'report', 'export', 'plot', 'replay', 'simulate', 'demo', 'params',
            'launch-files', 'foxglove-layout'} <= set(commands)
    for command in commands:
        with pytest.raises(SystemExit) as done:
            main([command, '--help'])
        assert done.value.code == 0, command
        text = capsys.readouterr().out
        assert text.startswith(f'usage: rlses {command}'), command
        options = text.split('options:', 1)[1].splitlines()
        for i, line in enumerate(options):
            if line.startswith('  -') and '-h, --help' not in line:
                spec, _, rest = line.strip().partition('  ')
                described = rest.strip() or (i + 1 < len(options) and options[i + 1].startswith(
                    ' ' * 10) and options[i + 1].strip())
                assert described, f'rlses {command}: {spec} has no help'
