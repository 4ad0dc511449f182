r"""
Quarter-car ABS wheel with a slip controller (section VI-C of the paper).

The wheel of the paper's ABS example, eqs. (model), (wheel) and (krsticmu):

.. math::

    m \dot v = -N \mu(\lambda), \qquad
    I \dot\omega = -B \omega + N R \mu(\lambda) - \tau, \qquad
    \lambda = \frac{v - R\omega}{v}, \qquad
    \mu(\lambda) = 2 \mu_{max} \frac{\lambda^* \lambda}{\lambda^{*2} + \lambda^2},

with N = m g the normal force and a third state, the travelled distance, with
:math:`\dot s = v`.

Sign convention (a sign inconsistency in the paper). The paper writes eq. (model) as
:math:`m \dot v = N\mu`, :math:`I\dot\omega = -B\omega - NR\mu + \tau` and eq. (wheel)
as :math:`\lambda = (R\omega - v)/v`: a slip that is negative while braking, so with the
odd map (krsticmu) μ < 0 and the wheel is slowed only by a negative τ (a traction
convention), while the slip reference λ* > 0, μ_max > 0 and the braking plots of its
Fig. "ABS" use positive slip, friction and torque. This module uses the braking convention
of Ariyur & Krstić throughout: λ = (v − Rω)/v ≥ 0, μ ≥ 0 and τ ≥ 0 while
braking, with the signs of eq. (model) flipped accordingly (the two are the same physics
under λ → −λ, μ → −μ, τ → −τ).

Slip controller. The ES parameter θ (length 1) is the slip reference. Like the design of
Ariyur & Krstić that the paper reuses, the braking torque linearises the slip dynamics by
feedback. Differentiating eq. (wheel) with eq. (model) gives

.. math::

    \dot\lambda = -\frac{R}{v I}\left(-B\omega + N R \mu - \tau\right)
                   - (1 - \lambda) \frac{N \mu}{m v},

and the torque

.. math::

    \tau = -B\omega + N R \hat\mu + \frac{I N}{R m} (1 - \lambda) \hat\mu
            - \frac{v I}{R} c (\lambda - \theta)

gives :math:`\dot\lambda = -c(\lambda - \theta)` when :math:`\hat\mu = \mu`. Here
:math:`\hat\mu` is the *measured* friction coefficient
:math:`\hat\mu = -m \dot v_{meas} / N` of the last :meth:`ABSWheel.measure` call, held
over the sample (zero-order hold), so the acceleration noise enters the braking torque as
on a real car. Between two samples the slip obeys
:math:`\dot\lambda = -c(\lambda - \theta) - (R N/(v I) + (1-\lambda) g / v)
(\mu(\lambda) - \hat\mu)`; the designed rate c is reached when the sample time is short
against the wheel's own slip dynamics (about 1 ms at highway speed). τ is clipped at 0 (a
brake cannot drive the wheel), the slip reference at [0, 1], and a friction brake cannot
reverse the wheel either, so ω is clipped at 0 (wheel locked, λ = 1).

The measured output, the quantity the ES loop maximises, is the friction coefficient
estimated from the noisy longitudinal acceleration:
:math:`y = -m(\dot v + \sigma n)/N = \mu(\lambda) - \sigma n / g`, n standard normal.

Road presets (peak μ_max at slip λ*). They are the peaks of Burckhardt's tyre-road
friction model :math:`\mu_B(\lambda) = c_1 (1 - e^{-c_2 \lambda}) - c_3 \lambda`
with the coefficients tabulated by Burckhardt (1993) and reproduced in Kiencke & Nielsen,
*Automotive Control Systems* (Springer, 2005), table "friction curve parameters"; the peak
is at :math:`\lambda^* = \ln(c_1 c_2 / c_3)/c_2`:

=======  ==========================  =======  =======
road     (c1, c2, c3)                μ_max    λ*
=======  ==========================  =======  =======
dry      (1.2801, 23.99, 0.52)       1.17     0.170
wet      (0.857, 33.822, 0.347)      0.80     0.131
snow     (0.1946, 94.129, 0.0646)    0.19     0.060
=======  ==========================  =======  =======

The wet values (0.80 at 0.131) are the ones fixed for the paper's wet-road scenario.
"""

import math

import numpy as np
from rlses_ros.core.braking import G, ideal_distance
from rlses_ros.core.params import ParamSpec
from rlses_ros.core.registry import Executable
from rlses_ros.core.stacking import plain

from .plant import Plant, PLANT_PARAMS, PlantParameterError, stack_plants
from .wheel_model import (_clip_reference, _mu_scalar, _rk4_substep, _torque, _wheel,
                          abs_update, braking_torque, BURCKHARDT, friction, ROAD_PRESETS, slip,
                          V_MIN)

__all__ = [
    'ABSWheel', 'ABS_WHEEL_PLANT', 'ABS_PARAMS', 'BURCKHARDT', 'G', 'ROAD_PRESETS',
    'abs_update', 'braking_torque', 'build_abs_wheel', 'friction', 'ideal_distance', 'slip',
]


def _positive(name, value):
    value = _finite(name, value)
    if value <= 0.0:
        raise PlantParameterError(f'{name}: {value!r} is out of range: must be > 0')
    return value


def _finite(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise PlantParameterError(
            f'{name}: {value!r} is out of range: must be a finite number') from None
    if not math.isfinite(value):
        raise PlantParameterError(f'{name}: {value!r} is out of range: must be finite')
    return value


class ABSWheel(Plant):
    """
    Quarter-car braking wheel under slip control; θ = [slip reference], y = measured μ.

    Parameters
    ----------
    mass : float
        Quarter-car mass m in kg (> 0).
    radius : float
        Wheel radius R in m (> 0).
    inertia : float
        Wheel moment of inertia I in kg m^2 (> 0).
    bearing_friction : float
        Bearing friction coefficient B in kg m^2/s (>= 0).
    road : str
        Road preset, one of ``ROAD_PRESETS`` (dry, wet, snow).
    mu_max, lambda_star : float or None
        Peak friction and its slip; None takes the value of the road preset.
        mu_max > 0, 0 < lambda_star < 1.
    v0 : float
        Initial speed in m/s (> 0); the wheel starts free rolling (ω = v0/R, λ = 0).
    v_stop : float
        Speed at which the stop is declared and the state frozen (0 < v_stop < v0).
    noise_sigma : float
        Standard deviation of the noise on the measured acceleration v' in m/s^2 (>= 0).
    seed : int
        Seed of the noise stream.
    slip_gain : float
        Closed-loop slip rate c of the slip controller in 1/s (> 0).
    substeps : int
        Minimum number of RK4 substeps per sample (>= 1); more are taken automatically
        when the slip dynamics are stiff (low speed), so that h times the fastest slip rate
        stays below 1 and the integration cannot diverge.
    theta0 : list of float
        Initial slip reference (length 1), reported in :meth:`info` only.

    """

    state_fields = ('v', 'omega', 'slip', 'mu', 'distance', 'torque', 'done')

    def __init__(self, mass=400.0, radius=0.3, inertia=1.7, bearing_friction=0.01,
                 road='wet', mu_max=None, lambda_star=None, v0=30.0, v_stop=1.0,
                 noise_sigma=0.1, seed=0, slip_gain=50.0, substeps=20, theta0=(0.05,)):
        super().__init__(noise_sigma=noise_sigma, seed=seed, dimension=1)
        if road not in ROAD_PRESETS:
            raise PlantParameterError(
                f'road: {road!r} is out of range: must be one of {sorted(ROAD_PRESETS)}')
        self.road = road
        preset_mu, preset_lambda = ROAD_PRESETS[road]
        self.mass = _positive('mass', mass)
        self.radius = _positive('radius', radius)
        self.inertia = _positive('inertia', inertia)
        self.bearing_friction = _finite('bearing_friction', bearing_friction)
        if self.bearing_friction < 0.0:
            raise PlantParameterError(
                f'bearing_friction: {self.bearing_friction!r} is out of range: must be >= 0')
        self.mu_max = _positive('mu_max', preset_mu if mu_max is None else mu_max)
        self.lambda_star = _positive(
            'lambda_star', preset_lambda if lambda_star is None else lambda_star)
        if self.lambda_star >= 1.0:
            raise PlantParameterError(
                f'lambda_star: {self.lambda_star!r} is out of range: must be > 0 and < 1')
        self.v0 = _positive('v0', v0)
        self.v_stop = _positive('v_stop', v_stop)
        if self.v_stop >= self.v0:
            raise PlantParameterError(
                f'v_stop: {self.v_stop!r} is out of range: must be > 0 and < v0 ({self.v0!r})')
        self.slip_gain = _positive('slip_gain', slip_gain)
        if (isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer))
                or substeps < 1):
            raise PlantParameterError(
                f'substeps: {substeps!r} is out of range: must be an integer >= 1')
        self.substeps = int(substeps)
        try:
            theta0 = [float(value) for value in np.ravel(theta0)]
        except (TypeError, ValueError):
            raise PlantParameterError(
                f'theta0: {theta0!r} is out of range: must be a list of 1 number') from None
        if len(theta0) != 1 or not all(math.isfinite(value) for value in theta0):
            raise PlantParameterError(
                f'theta0: {theta0!r} is out of range: must be a list of 1 finite number')
        self.theta0 = theta0
        self.reset()

    # -- parameters ------------------------------------------------------------------------
    @property
    def params(self):
        """Model parameters as the ``params`` dict of :func:`abs_update`."""
        return {
            'mass': self.mass, 'radius': self.radius, 'inertia': self.inertia,
            'bearing_friction': self.bearing_friction, 'mu_max': self.mu_max,
            'lambda_star': self.lambda_star,
        }

    def reset(self, seed=None):
        """Restore the initial state (free rolling at v0) and restart the noise stream."""
        super().reset(seed)
        self.x = np.array([self.v0, self.v0 / self.radius, 0.0])  # [v, omega, distance]
        self.mu_meas = 0.0   # held friction estimate used by the slip controller
        self.time = None     # time of the state, set by measure()/advance()
        self._done = False

    def state(self):
        """Return the noise stream, [v, omega, distance], the held mu estimate and the stop."""
        return dict(super().state(), x=self.x.copy(), mu_meas=self.mu_meas, time=self.time,
                    done=self._done)

    def set_state(self, state):
        """Continue from :meth:`state`."""
        super().set_state(state)
        self.x = np.array(state['x'], dtype=float)
        self.mu_meas, self.time, self._done = state['mu_meas'], state['time'], state['done']

    @property
    def done(self):
        """Whether the wheel has stopped (v <= v_stop); the state is frozen from then on."""
        return self._done

    # -- lockstep semantics ----------------------------------------------------------------
    def _measure_true(self, t, theta):
        v, omega, distance = (plain(self.x[..., i]) for i in range(3))
        lam = slip(v, omega, self.radius)
        mu = _mu_scalar(lam, self.mu_max, self.lambda_star)
        done = np.where(self._done, 1.0, 0.0) if np.ndim(self._done) else float(self._done)
        return {
            'y_true': mu, 'v': v, 'omega': omega, 'slip': lam, 'mu': mu,
            'distance': distance, 'torque': 0.0 * done, 'done': done,
        }

    def steady_output(self, t, u):
        """Return mu(lambda = u): the friction the slip controller settles at for reference u."""
        return float(_mu_scalar(float(np.asarray(u).reshape(-1)[0]), self.mu_max,
                                self.lambda_star))

    def _add_noise(self, truth, noise):
        # v'_meas = v'_true + sigma n = -g mu + sigma n; y = mu_meas = -m v'_meas / N
        dv_meas = -G * truth['y_true'] + noise
        return plain(-self.mass * dv_meas / (self.mass * G))

    def measure(self, t, theta):
        """
        Return ``(mu_measured, truth)`` at time ``t``; theta is the slip reference.

        The measured μ is held as the controller's friction estimate until the next call.
        ``truth['torque']`` is the braking torque applied at t (0 once stopped).
        """
        theta = self._check_theta(theta)
        y, truth = super().measure(t, theta)
        self.mu_meas = y
        self.time = float(t)
        if np.ndim(self._done) or not self._done:
            torque = _torque(
                truth['v'], truth['omega'], self.mu_meas, _clip_reference(theta[..., 0]),
                self.mass, self.radius, self.inertia, self.bearing_friction, self.slip_gain)
            truth['torque'] = np.where(self._done, 0.0, torque) if np.ndim(self._done) \
                else torque
        return y, truth

    def advance(self, t, theta, dt):
        """Integrate from ``t`` to ``t + dt`` (RK4) with θ and the measured μ held."""
        theta = self._check_theta(theta)
        dt = float(dt)
        if not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f'dt: {dt!r} is out of range: must be > 0')
        self.time = float(t) + dt
        if np.ndim(self._done):
            self._advance_batch(_clip_reference(theta[..., 0]), dt)
            return
        if self._done:
            return
        ref = _clip_reference(theta[0])
        v, omega, s = (float(value) for value in self.x)
        h, n = self._step_size(v, dt)
        h, wheel = (0.5 * h, h, h / 6.0), self._wheel()
        for _ in range(n):
            v, omega, s = _rk4_substep(v, omega, s, h, self.mu_meas, ref, wheel, self.slip_gain)
            if v <= self.v_stop:
                self._done = True
                break
        self.x = np.array([v, omega, s])

    def _wheel(self):
        return _wheel(self.mass, self.radius, self.inertia, self.bearing_friction, self.mu_max,
                      self.lambda_star)

    def _advance_batch(self, ref, dt):
        """:meth:`advance` of B wheels: each its own number of substeps, frozen once stopped."""
        v, omega, s = (self.x[:, i].copy() for i in range(3))
        h, n = self._step_size(v, dt)
        h, wheel = (0.5 * h, h, h / 6.0), self._wheel()
        n = np.where(self._done, 0, n)
        done = self._done.copy()
        for j in range(int(n.max(initial=0))):
            on = j < n                                   # rows with substeps left
            step = _rk4_substep(v, omega, s, h, self.mu_meas, ref, wheel, self.slip_gain)
            if on.all():
                v, omega, s = step
            else:
                v, omega, s = (np.where(on, new, old) for new, old in zip(step, (v, omega, s)))
            stop = on & (v <= self.v_stop)
            if stop.any():
                done |= stop
                n = np.where(stop, 0, n)                 # a stopped wheel takes no more
        self._done = done
        self.x = np.stack([v, omega, s], axis=1)

    def _step_size(self, v, dt):
        """Return (h, n): n >= substeps RK4 steps of size h = dt/n with h * rate <= 1."""
        # fastest slip rate: c + (R N/(v I) + g/v) max|mu'| + B/I, max|mu'| = 2 mu_max/lambda*
        if np.ndim(v):
            ve = np.maximum(np.maximum(v - G * self.mu_max * dt, 0.5 * self.v_stop), V_MIN)
        else:
            ve = max(v - G * self.mu_max * dt, 0.5 * self.v_stop, V_MIN)
        rate = (self.slip_gain + self.bearing_friction / self.inertia
                + (self.radius * self.mass * G / (ve * self.inertia) + G / ve)
                * 2.0 * self.mu_max / self.lambda_star)
        if np.ndim(v):
            steps = np.ceil(np.nan_to_num(dt * rate, nan=0.0, posinf=1e9))
            n = np.maximum(self.substeps, np.minimum(steps, 100000)).astype(np.int64)
            return dt / n, n
        n = max(self.substeps, min(int(math.ceil(dt * rate)), 100000))
        return dt / n, n

    def batch_key(self):
        """Return the layout of this plant (every wheel stacks with every other)."""
        return ('ABSWheel',)

    @classmethod
    def stack(cls, wheels):
        """Return B wheels as one (state (B, 3), parameters (B,))."""
        out = stack_plants(wheels, arrays=(
            'mass', 'radius', 'inertia', 'bearing_friction', 'mu_max', 'lambda_star', 'v0',
            'v_stop', 'slip_gain', 'substeps', 'x', 'mu_meas'))
        out.substeps = out.substeps.astype(np.int64)
        out._done = np.array([w._done for w in wheels], dtype=bool)
        return out

    def _check_theta(self, theta):
        if np.ndim(self._done):                          # a batch of wheels: theta (B, 1)
            theta = np.asarray(theta, dtype=float)
            if theta.shape != (self._done.size, 1):
                raise ValueError(f'theta: expected shape ({self._done.size}, 1), got '
                                 f'{theta.shape}')
            return theta
        theta = np.ravel(np.asarray(theta, dtype=float))
        if theta.shape != (1,):
            raise ValueError(f'theta: expected 1 component (slip reference), got {theta.size}')
        return theta

    # -- reference values ------------------------------------------------------------------
    def ideal_distance(self):
        """Stop distance at constant μ_max: (v0² − v_stop²)/(2 g μ_max)."""
        return ideal_distance(self.v0, self.v_stop, self.mu_max)

    def optimum(self):
        """Return ``(array([lambda_star]), mu_max)``, the peak of eq. (krsticmu)."""
        return np.array([self.lambda_star]), self.mu_max

    def info(self):
        """Return the base info plus road, mu_max, lambda_star, v0, v_stop, g, ideal_distance."""
        info = super().info()
        info.update({
            'road': self.road, 'mu_max': self.mu_max, 'lambda_star': self.lambda_star,
            'v0': self.v0, 'v_stop': self.v_stop, 'g': G,
            'ideal_distance': self.ideal_distance(), 'slip_gain': self.slip_gain,
            'theta0': list(self.theta0),
        })
        return info

    def __repr__(self):
        """Return a short description with the road and the state."""
        return (f'ABSWheel(road={self.road!r}, mu_max={self.mu_max}, '
                f'lambda_star={self.lambda_star}, x={self.x.tolist()}, done={self._done})')


#: parameters of ``abs_wheel_plant`` (names are a contract; noise on the measured acceleration)
ABS_PARAMS = [s for s in PLANT_PARAMS if s.name != 'noise_sigma'] + [
    ParamSpec('noise_sigma', 0.1, 'noise on the measured acceleration dv/dt (m/s^2)', low=0.0),
    ParamSpec('mass', 400.0, 'quarter-car mass m (kg)', low=0.0, low_open=True),
    ParamSpec('radius', 0.3, 'wheel radius R (m)', low=0.0, low_open=True),
    ParamSpec('inertia', 1.7, 'wheel inertia I (kg m^2)', low=0.0, low_open=True),
    ParamSpec('bearing_friction', 0.01, 'bearing friction B', low=0.0),
    ParamSpec('road', 'wet', 'road preset (mu_max, lambda*)', 'string',
              choices=tuple(sorted(ROAD_PRESETS)), read_only=True),
    ParamSpec('mu_max', 0.0, 'peak friction (0: road preset)', low=0.0, high=2.0),
    ParamSpec('lambda_star', 0.0, 'slip at peak friction (0: road preset)', low=0.0, high=1.0),
    ParamSpec('v0', 30.0, 'initial speed (m/s)', low=0.0, low_open=True, high=100.0),
    ParamSpec('v_stop', 1.0, 'speed at which the stop is complete (m/s)', low=0.0,
              low_open=True),
    ParamSpec('slip_gain', 50.0, 'closed-loop rate c of the slip controller (1/s)', low=0.0,
              low_open=True),
    ParamSpec('substeps', 20, 'RK4 substeps per sample', 'int', low=1, high=10000,
              read_only=True),
]


def build_abs_wheel(p):
    """Build ``abs_wheel_plant`` from resolved parameters ``p`` (0: the road's value)."""
    return ABSWheel(mass=p['mass'], radius=p['radius'], inertia=p['inertia'],
                    bearing_friction=p['bearing_friction'], road=p['road'],
                    mu_max=p['mu_max'] or None, lambda_star=p['lambda_star'] or None,
                    v0=p['v0'], v_stop=p['v_stop'], noise_sigma=p['noise_sigma'],
                    seed=p['seed'], slip_gain=p['slip_gain'], substeps=p['substeps'],
                    theta0=p['theta0'])


ABS_WHEEL_PLANT = Executable(
    'abs_wheel_plant', 'plant', tuple(ABS_PARAMS), build_abs_wheel,
    'quarter-car wheel with slip controller, slip reference = theta (section VI-C)')
