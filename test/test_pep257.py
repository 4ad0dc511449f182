"""Docstring style: ament_pep257 over the package sources, as `colcon test` runs it."""

from pathlib import Path

from ament_pep257.main import main
import pytest

PACKAGE_ROOT = Path(__file__).resolve().parent.parent
# Checked explicitly, so that .venv, build, install and log beside them never are.
CHECKED = ['setup.py', 'rlses_ros', 'plant_sim_nodes', 'test', 'benchmarks', 'examples']
EXCLUDED = ['.venv', 'build', 'install', 'log']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch):
    monkeypatch.chdir(PACKAGE_ROOT)
    paths = [p for p in CHECKED if (PACKAGE_ROOT / p).exists()]
    rc = main(argv=paths + ['--exclude'] + EXCLUDED)
    assert rc == 0, 'Found code style errors / warnings'
