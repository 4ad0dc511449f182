"""
Across machines: the plant in one network namespace, the ES nodes in another.

Two namespaces joined through a delaying bridge (:class:`rlses_ros.tools.netns.Link`) stand
for the robot and the computer that runs the estimator and the controller; DDS discovers
over the link (discovery range SUBNET, UDPv4 only), not over localhost, and no traffic
leaves the machine.  ``python -m rlses_ros.tools.netns run`` is ``rlses run`` with the plant
started in the other namespace.  Lockstep over the link equals the offline run (and so the
single-host run) bit for bit; real time converges with a link delay of 2 ms +- 1 ms.
"""

import json
import os
import sys

from conftest import quadratic_scenario, TIMEOUT, write_scenario
import numpy as np
import pytest
from rlses_ros.core.simulator import simulate
from rlses_ros.records.arrays import run_data
from rlses_ros.records.reader import read_run
from rlses_ros.tools import netns

pytestmark = pytest.mark.ros

UNAVAILABLE = netns.available()


def split_run(link, spawn_piped, path, output, *extra):
    """Run the scenario with the plant on side a, everything else on side b; the summary."""
    argv = link.prefix('b') + [sys.executable, '-m', 'rlses_ros.tools.netns', 'run', path,
                               '--plant-netns', link.namespaces['a'], '-o', str(output),
                               *extra]
    proc = spawn_piped(f'split{len(extra)}', argv)
    out, err = proc.communicate(timeout=4 * TIMEOUT)
    assert proc.returncode == 0, err.decode()[-3000:]
    summary = json.loads(out.decode().strip().splitlines()[-1])
    assert set(summary['exit_codes'].values()) == {0}, summary
    return summary


@pytest.mark.skipif(UNAVAILABLE is not None, reason=f'no network namespaces: {UNAVAILABLE}')
def test_plant_behind_a_delayed_link_lockstep_exact_realtime_converges(
        spawn_piped, tmp_path):
    sections = quadratic_scenario(noise_sigma=0.01, seed=4, duration=2.0,
                                  common={'rate': 100.0})
    path = write_scenario(tmp_path / 'split.yaml', sections)
    with netns.Link(name=f'rt{os.getpid() % 100000}', seed=3) as link:
        summary = split_run(link, spawn_piped, path, tmp_path / 'lockstep.mcap')
        recorded = run_data(read_run(str(tmp_path / 'lockstep.mcap')))
        offline = simulate(path)
        assert summary['steps'] == len(recorded) == len(offline.t)
        for key in ('theta_hat', 'theta', 'gradient', 'y', 'y_true'):
            np.testing.assert_allclose(getattr(recorded, key), getattr(offline, key),
                                       rtol=0, atol=1e-9, err_msg=key)

        link.set_delay(2.0, 1.0)                        # 2 ms +- 1 ms each way
        summary = split_run(link, spawn_piped, path, tmp_path / 'realtime.mcap',
                            '--realtime')
    realtime = run_data(read_run(str(tmp_path / 'realtime.mcap')))
    assert realtime.t[0] == 0.0 and len(realtime) == summary['steps']
    final = realtime.theta_hat[-1, 0]
    assert abs(final - 0.5) < 0.05, final                    # converged to u_star
    assert summary['theta_hat_final'] == [final]
    assert np.nanmin(realtime.theta_hat[:, 0]) > -0.05       # never the wrong way
