"""The tracking RLS-ES after a detected change: the fresh fit starts like a first fit."""

import numpy as np
import pytest
from rlses_ros.analysis.metrics import optimum_track
from rlses_ros.core.simulator import simulate

A = 0.02                                     # the vector study's dither amplitude


def anisotropic_step(sigma, seed, t_step):
    """
    paper_vector, u* (0.09, 0.2) with m* (0.15, 19): component 2 about 130x as curved as 1.

    Started at u*, the optimum steps by (0.16, -0.01) at ``t_step``; 6 s more.
    """
    u = [0.09, 0.2]
    return simulate('config/vector_rls.yaml', seed=seed, duration=t_step + 6.0, overrides=[
        'plant.map=paper_vector', f'plant.u_star={u}', 'plant.m_star=[0.15, 19.0]',
        f'plant.noise_sigma={sigma}', 'plant.optimum_shift_kind=step',
        'plant.optimum_shift=[0.16, -0.01]', f'plant.optimum_shift_time={t_step}',
        f'/**.theta0={u}']), np.asarray(u)


@pytest.mark.parametrize('sigma, seed, t_step', [(0.0, 1, 8.0), (0.001, 2, 6.0)])
def test_a_fresh_fit_after_a_change_does_not_run_downhill(sigma, seed, t_step):
    """
    After the optimum step theta_hat climbs to the new optimum, never downhill.

    The new optimum of component 1 is 8 a above the old one; its gradient is weak beside
    component 2's curvature, whose signal enters g over the fresh fit's first samples.
    Without the start-up check after the restart, theta_hat_1 ran 76-94 a downhill (to
    the far side of the map's minimum) and never came back; with it, it never goes below
    the old optimum by more than 0.04 a and ends within a dither amplitude of the new
    one (0.17-0.24 a).
    """
    r, u_old = anisotropic_step(sigma, seed, t_step)
    after = r.t >= t_step
    assert r.run_info['parameters']['estimator']['model'] == 'tracking'
    drop = (r.theta_hat[after, 0] - u_old[0]) / A
    assert drop.min() > -1.0                                  # measured -0.04 / 0.10
    star = optimum_track(r)[-1]
    assert abs(star[0] - 0.25) < 1e-9                         # the step as specified
    err = np.abs(r.theta_hat[-1] - star) / A
    assert err[0] < 0.6 and err[1] < 0.5                      # measured 0.24 / 0.17, 0.04
