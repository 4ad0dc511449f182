"""
The cases of benchmarks/tracking.py: a study's plant, changed by plant parameters only.

``held_out`` cases (names starting with ``H_``) were written before the design was tuned
and are kept out of every design decision; benchmarks/tracking.py reports them separately.
"""

__all__ = ['CASES', 'case']


QUAD = ['plant.map=quadratic']


def case(name, study, kind, plant, n=None, theta0=None, duration=None, held_out=False,
         shift_time=None, note=''):
    """Return one case: a study's plant with parameter overrides."""
    return {'name': name, 'study': study, 'kind': kind, 'plant': list(plant), 'n': n,
            'theta0': theta0, 'duration': duration, 'held_out': held_out,
            'shift_time': shift_time, 'note': note}


def _step(map_args, u_old, shift, t_step):
    return map_args + ['plant.optimum_shift_kind=step', f'plant.optimum_shift={shift}',
                       f'plant.optimum_shift_time={t_step}']


#: every case of the benchmark (tuning set first, then held-out)
CASES = [
    # -- optimum steps ----------------------------------------------------------------------
    case('quad_step_0.3', 'scalar', 'step', _step(QUAD + [
        'plant.u_star=[0.3]', 'plant.curvature=[100.0]', 'plant.y_star=1.0'], [0.3], [0.3],
        10.0), theta0=[0.3], duration=20.0, shift_time=10.0,
        note='quadratic c 100, theta* 0.3 -> 0.6 at 10 s (the issue)'),
    case('scalar_step_+0.1', 'scalar', 'step', _step([], None, [0.1], 10.0), duration=20.0,
         shift_time=10.0, note='paper map, theta* 0.167 -> 0.267 at 10 s'),
    case('vector_step', 'vector', 'step', _step([], None, [0.05, -0.05], 10.0),
         duration=20.0, shift_time=10.0, note='paper vector map, [0.2, 0.3] -> [0.25, 0.25]'),
    # -- moving optimum ---------------------------------------------------------------------
    case('quad_ramp', 'scalar', 'ramp', QUAD + [
        'plant.u_star=[0.3]', 'plant.curvature=[100.0]', 'plant.y_star=1.0',
        'plant.optimum_shift_kind=ramp', 'plant.optimum_shift=[0.02]',
        'plant.optimum_shift_time=5.0'], theta0=[0.3], duration=20.0, shift_time=5.0,
        note='quadratic c 100, theta* ramps 0.02/s from 5 s'),
    case('quad_sine', 'scalar', 'sine', QUAD + [
        'plant.u_star=[0.3]', 'plant.curvature=[100.0]', 'plant.y_star=1.0',
        'plant.optimum_shift_kind=sine', 'plant.optimum_shift=[0.1]',
        'plant.optimum_shift_frequency=0.5', 'plant.optimum_shift_time=5.0'], theta0=[0.3],
        duration=25.0, shift_time=5.0, note='quadratic c 100, theta* 0.3 + 0.1 sin(0.5 t)'),
    # -- output level -----------------------------------------------------------------------
    case('scalar_offset_+1', 'scalar', 'offset', [
        'plant.output_offset=1.0', 'plant.output_offset_time=10.0'], duration=20.0,
        note='paper map, y + 1 from 10 s (a sensor offset)'),
    case('scalar_drift_+0.2', 'scalar', 'drift', [
        'plant.output_drift=0.2', 'plant.output_offset_time=1.0'], duration=20.0,
        note='paper map, y drifts +0.2/s from 1 s'),
    # -- lag ----------------------------------------------------------------------------------
    case('lag_tau_0.02', 'dynamic', 'lag', ['plant.tau=0.02'], note='paper map behind tau'),
    case('lag_tau_0.1', 'dynamic', 'lag', ['plant.tau=0.1']),
    case('lag_tau_0.3', 'dynamic', 'lag', ['plant.tau=0.3']),
    case('lag_tau_1', 'dynamic', 'lag', ['plant.tau=1.0'], duration=30.0),
    # -- ABS ----------------------------------------------------------------------------------
    case('abs_dry', 'abs', 'road', ['plant.road=dry']),
    case('abs_wet', 'abs', 'road', ['plant.road=wet']),
    case('abs_snow', 'abs', 'road', ['plant.road=snow']),
    case('abs_snow_to_wet', 'abs', 'road_change', [
        'plant.road=snow', 'plant.road_after=wet', 'plant.road_change_distance=60.0'],
        note='lambda* 0.06 -> 0.131 after 60 m'),
    case('abs_wet_to_dry', 'abs', 'road_change', [
        'plant.road=wet', 'plant.road_after=dry', 'plant.road_change_distance=20.0'],
        note='lambda* 0.131 -> 0.17 after 20 m'),
    # ABS plants of the same kinds beyond the presets (issue 11 class checks, tuning set)
    case('abs_wet_v0_20', 'abs', 'road', ['plant.road=wet', 'plant.v0=20.0'],
         note='wet road from 20 m/s'),
    case('abs_custom_peak', 'abs', 'road', [
        'plant.road=dry', 'plant.mu_max=1.0', 'plant.lambda_star=0.22', 'plant.v0=35.0'],
        note='mu_max 1.0 at lambda* 0.22 from 35 m/s'),
    case('abs_dry_noisy', 'abs', 'road', ['plant.road=dry', 'plant.noise_sigma=0.2'],
         note='dry road, twice the acceleration noise'),
    case('abs_dry_to_custom', 'abs', 'road_change', [
        'plant.road=dry', 'plant.mu_max_after=0.9', 'plant.lambda_star_after=0.1',
        'plant.road_change_distance=20.0'], note='lambda* 0.17 -> 0.10 after 20 m'),
    case('abs_custom_rise', 'abs', 'road_change', [
        'plant.road=snow', 'plant.mu_max=0.5', 'plant.lambda_star=0.08',
        'plant.mu_max_after=1.0', 'plant.lambda_star_after=0.2',
        'plant.road_change_distance=30.0'], note='lambda* 0.08 -> 0.20 after 30 m'),
    # -- shape, size, level, start ------------------------------------------------------------
    case('flat_top', 'scalar', 'shape', [
        'plant.map=power', 'plant.exponent=4.0', 'plant.u_star=[1.0]',
        'plant.curvature=[1.0]'], theta0=[0.5], duration=30.0,
        note='y = -(u - 1)^4 from 0.5'),
    case('ill_conditioned', 'vector', 'shape', QUAD + [
        'plant.u_star=[0.3, 0.5]', 'plant.curvature=[1.0, 1000.0]', 'plant.y_star=1.0',
        'plant.noise_sigma=0.0'], theta0=[0.0, 0.2], duration=30.0,
        note='quadratic curvature [1, 1000], noise-free'),
    case('quad_n6', 'vector', 'shape', QUAD + [
        'plant.u_star=[0.3, -0.2, 0.5, 0.25, -0.4, 0.1]', 'plant.curvature=[100.0]',
        'plant.y_star=5.0'], theta0=[0.0, 0.1, 0.2, 0.0, -0.1, 0.3], duration=30.0,
        note='quadratic N 6, c 100'),
    case('quad_y*_1e6', 'scalar', 'shape', QUAD + [
        'plant.u_star=[0.3]', 'plant.curvature=[100.0]', 'plant.y_star=1000000.0'],
        theta0=[0.0], duration=10.0, note='quadratic c 100, y* = 1e6'),
    case('scalar_at_optimum', 'scalar', 'start', [], theta0=[0.16688], duration=10.0,
         note='paper map, started at theta*'),
    # == held out (never tuned on) ============================================================
    case('H_quad_step_-0.2', 'scalar', 'step', _step(QUAD + [
        'plant.u_star=[0.5]', 'plant.curvature=[30.0]', 'plant.y_star=2.0'], [0.5], [-0.2],
        8.0), theta0=[0.5], duration=16.0, shift_time=8.0, held_out=True,
        note='quadratic c 30, theta* 0.5 -> 0.3 at 8 s'),
    case('H_vector_step_big', 'vector', 'step', _step([], None, [-0.08, 0.1], 12.0),
         duration=24.0, shift_time=12.0, held_out=True,
         note='paper vector map, [0.2, 0.3] -> [0.12, 0.4]'),
    case('H_rotated_step', 'vector', 'step', _step([
        'plant.map=rotated_quadratic', 'plant.u_star=[0.2, -0.1]',
        'plant.curvature=[50.0, 200.0]', 'plant.rotation=0.7', 'plant.y_star=3.0'], None,
        [0.1, 0.05], 10.0), theta0=[0.2, -0.1], duration=20.0, shift_time=10.0,
        held_out=True, note='rotated quadratic [50, 200], step [0.1, 0.05]'),
    case('H_vector_ramp', 'vector', 'ramp', [
        'plant.optimum_shift_kind=ramp', 'plant.optimum_shift=[0.004, -0.006]',
        'plant.optimum_shift_time=8.0'], duration=24.0, shift_time=8.0, held_out=True,
        note='paper vector map, ramp [0.004, -0.006]/s from 8 s'),
    case('H_scalar_sine', 'scalar', 'sine', [
        'plant.optimum_shift_kind=sine', 'plant.optimum_shift=[0.03]',
        'plant.optimum_shift_frequency=1.0', 'plant.optimum_shift_time=4.0'],
        duration=24.0, shift_time=4.0, held_out=True,
        note='paper map, theta* + 0.03 sin(t) from 4 s'),
    case('H_vector_offset_-2', 'vector', 'offset', [
        'plant.output_offset=-2.0', 'plant.output_offset_time=12.0'], duration=24.0,
        held_out=True, note='paper vector map, y - 2 from 12 s'),
    case('H_vector_drift_-0.3', 'vector', 'drift', [
        'plant.output_drift=-0.3', 'plant.output_offset_time=2.0'], duration=24.0,
        held_out=True, note='paper vector map, y drifts -0.3/s from 2 s'),
    case('H_lag_vector_tau_0.15', 'dynamic', 'lag', [
        'plant.map=paper_vector', 'plant.tau=0.15'], theta0=[0.1, 0.1], held_out=True,
        note='paper vector map behind tau 0.15'),
    case('H_lag_tau_0.5', 'dynamic', 'lag', ['plant.tau=0.5'], duration=30.0, held_out=True),
    case('H_lag_tau_0.03', 'dynamic', 'lag', ['plant.tau=0.03'], held_out=True),
    case('H_lag_tau_0.35', 'dynamic', 'lag', ['plant.tau=0.35'], held_out=True),
    case('H_lag_tau_0.7', 'dynamic', 'lag', ['plant.tau=0.7'], duration=30.0, held_out=True),
    case('H_lag_quad_tau_0.2', 'dynamic', 'lag', QUAD + [
        'plant.u_star=[0.4]', 'plant.curvature=[50.0]', 'plant.y_star=1.0', 'plant.tau=0.2'],
        theta0=[0.0], held_out=True, note='quadratic c 50 behind tau 0.2'),
    case('H_abs_dry_to_wet', 'abs', 'road_change', [
        'plant.road=dry', 'plant.road_after=wet', 'plant.road_change_distance=15.0'],
        held_out=True, note='lambda* 0.17 -> 0.131 after 15 m'),
    case('H_abs_wet_to_snow', 'abs', 'road_change', [
        'plant.road=wet', 'plant.road_after=snow', 'plant.road_change_distance=25.0'],
        held_out=True, note='lambda* 0.131 -> 0.06 after 25 m'),
    case('H_abs_snow_to_dry', 'abs', 'road_change', [
        'plant.road=snow', 'plant.road_after=dry', 'plant.road_change_distance=40.0'],
        held_out=True, note='lambda* 0.06 -> 0.17 after 40 m'),
    case('H_abs_dry_to_snow', 'abs', 'road_change', [
        'plant.road=dry', 'plant.road_after=snow', 'plant.road_change_distance=10.0'],
        held_out=True, note='lambda* 0.17 -> 0.06 after 10 m'),
    case('H_flat_top_2d', 'vector', 'shape', [
        'plant.map=power', 'plant.exponent=4.0', 'plant.u_star=[1.0, -0.5]',
        'plant.curvature=[1.0, 2.0]'], theta0=[0.6, -0.2], duration=30.0, held_out=True,
        note='y = -(u1 - 1)^4 - 2 (u2 + 0.5)^4'),
    case('H_rotated_ill', 'vector', 'shape', [
        'plant.map=rotated_quadratic', 'plant.u_star=[0.3, 0.5]',
        'plant.curvature=[2.0, 1000.0]', 'plant.rotation=0.6', 'plant.y_star=1.0',
        'plant.noise_sigma=0.0'], theta0=[0.0, 0.3], duration=30.0, held_out=True,
        note='rotated quadratic [2, 1000], noise-free'),
    case('H_rotated_n4', 'vector', 'shape', [
        'plant.map=rotated_quadratic', 'plant.u_star=[0.1, 0.2, -0.3, 0.4]',
        'plant.curvature=[60.0, 100.0, 150.0, 300.0]', 'plant.rotation=0.4',
        'plant.y_star=2.0'], theta0=[0.3, 0.0, -0.1, 0.2], duration=30.0, held_out=True,
        note='rotated quadratic N 4'),
    case('H_vector_y*_1e9', 'vector', 'shape', QUAD + [
        'plant.u_star=[0.3, -0.2]', 'plant.curvature=[100.0, 200.0]',
        'plant.y_star=1000000000.0'], theta0=[0.0, 0.0], duration=15.0, held_out=True,
        note='quadratic [100, 200], y* = 1e9'),
    case('H_vector_at_optimum', 'vector', 'start', [], theta0=[0.2, 0.3], duration=10.0,
         held_out=True, note='paper vector map, started at theta*'),
]
