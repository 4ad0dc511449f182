"""Code style: ament_flake8 over the package sources, as `colcon test` runs it."""

from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

PACKAGE_ROOT = Path(__file__).resolve().parent.parent
# Checked explicitly, so that .venv, build, install and log beside them never are.
CHECKED = ['setup.py', 'rlses_ros', 'plant_sim_nodes', 'test', 'benchmarks', 'examples']
EXCLUDED = ['.venv', 'build', 'install', 'log', '__pycache__']


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(PACKAGE_ROOT)
    paths = [p for p in CHECKED if (PACKAGE_ROOT / p).exists()]
    rc, errors = main_with_errors(argv=paths + ['--exclude'] + EXCLUDED)
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
