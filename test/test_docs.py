"""The README's parameter reference is the parameter table the nodes declare."""

import contextlib
import io
import os

from rlses_ros.cli import params_main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_readme_parameter_tables_match_the_declared_parameters():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert params_main([]) == 0
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    rows = [line for line in out.getvalue().splitlines() if line.startswith('| `')]
    assert len(rows) > 40
    missing = [row for row in rows if row not in readme]
    assert not missing, f'README parameter tables are stale (rlses params): {missing[:3]}'


def test_readme_gives_the_two_commands():
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    assert 'make demo' in readme and 'make test' in readme
    with open(os.path.join(ROOT, '.ci', 'run'), encoding='utf-8') as f:
        assert 'make test' in f.read()
