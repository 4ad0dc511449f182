r"""
The quarter-car wheel of the paper's ABS study as pure functions (python-control style).

Eqs. (model), (wheel) and (krsticmu) of section VI-C in the braking convention (see
:mod:`plant_sim_nodes.abs_wheel` for the sign convention and the slip controller): the
friction map, the slip, the right-hand side :func:`abs_update` and the feedback-linearising
braking torque :func:`braking_torque`, with the road presets they are evaluated for.

The private helpers take floats (one wheel) or arrays (a batch of wheels, one per run)
alike: :func:`_maximum` is the builtin ``max`` for floats (fast) and ``numpy.maximum`` for
arrays, which give the same IEEE result, so a batch row is computed exactly as one wheel.
"""

import math

import numpy as np
from rlses_ros.core.braking import G

__all__ = ['BURCKHARDT', 'ROAD_PRESETS', 'V_MIN', 'abs_update', 'braking_torque', 'friction',
           'slip']


#: Burckhardt coefficients (c1, c2, c3) the road presets are derived from
BURCKHARDT = {
    'dry': (1.2801, 23.99, 0.52),
    'wet': (0.857, 33.822, 0.347),
    'snow': (0.1946, 94.129, 0.0646),
}

#: road name -> (mu_max, lambda_star): the rounded Burckhardt peaks (see the module docstring)
ROAD_PRESETS = {
    'dry': (1.17, 0.170),
    'wet': (0.80, 0.131),
    'snow': (0.19, 0.060),
}

#: speed floor in m/s below which the slip is evaluated as if v were this value
V_MIN = 1e-3


def friction(slip_ratio, mu_max, lambda_star):
    """
    Friction coefficient of the approximation model, eq. (krsticmu).

    Parameters
    ----------
    slip_ratio : float or array_like
        Braking slip λ (odd map: negative slip gives negative μ).
    mu_max : float
        Peak friction coefficient μ_max.
    lambda_star : float
        Slip λ* at which the peak is reached.

    Returns
    -------
    float or numpy.ndarray
        μ(λ) = 2 μ_max λ* λ / (λ*² + λ²).

    """
    lam = np.asarray(slip_ratio, dtype=float)
    # mu = 2 mu_max lambda* lambda / (lambda*^2 + lambda^2)                (krsticmu)
    mu = 2.0 * mu_max * lambda_star * lam / (lambda_star ** 2 + lam ** 2)
    return float(mu) if mu.ndim == 0 else mu


def _maximum(a, b):
    """Return max(a, b): builtin for floats, elementwise for arrays (the same values)."""
    return max(a, b) if type(a) is float else np.maximum(a, b)


def slip(v, omega, radius):
    """
    Braking slip λ = (v − R ω)/v, eq. (wheel) in the braking convention.

    The speed is floored at ``V_MIN`` so that the slip stays finite as v → 0.
    """
    # lambda = (v - R omega) / v                                           (wheel)
    return (v - radius * omega) / _maximum(v, V_MIN)


def _mu_scalar(lam, mu_max, lambda_star):
    # mu = 2 mu_max lambda* lambda / (lambda*^2 + lambda^2)                (krsticmu)
    return 2.0 * mu_max * lambda_star * lam / (lambda_star * lambda_star + lam * lam)


def _derivatives(v, omega, tau, mass, radius, inertia, bearing, mu_max, lambda_star):
    """Return (v', omega', s', mu) of the wheel for a braking torque tau (floats)."""
    normal = mass * G                                                    # N = m g
    mu = _mu_scalar(slip(v, omega, radius), mu_max, lambda_star)         # (wheel), (krsticmu)
    dv = -normal * mu / mass                                             # m v' = -N mu (model)
    domega = (-bearing * omega + normal * radius * mu - tau) / inertia   # I w' = -Bw + NR mu - tau
    return dv, domega, v, mu                                             # s' = v


def abs_update(t, x, u, params):
    """
    Right-hand side of the wheel, eq. (model), in the python-control style.

    Parameters
    ----------
    t : float
        Time (unused, the wheel is time invariant).
    x : array_like
        State ``[v, omega, distance]`` (m/s, rad/s, m).
    u : array_like
        Input ``[tau]``, the braking torque in N m.
    params : dict
        ``mass``, ``radius``, ``inertia``, ``bearing_friction``, ``mu_max``,
        ``lambda_star``.

    Returns
    -------
    numpy.ndarray
        ``[v', omega', distance']``.

    """
    v, omega = float(x[0]), float(x[1])
    tau = float(np.ravel(u)[0])
    dv, domega, ds, _ = _derivatives(
        v, omega, tau, params['mass'], params['radius'], params['inertia'],
        params['bearing_friction'], params['mu_max'], params['lambda_star'])
    return np.array([dv, domega, ds])


def braking_torque(v, omega, mu_hat, reference, params, slip_gain):
    """
    Feedback-linearising slip controller: τ so that λ' = −c (λ − θ) when μ̂ = μ.

    Parameters
    ----------
    v, omega : float
        Vehicle speed (m/s) and wheel speed (rad/s).
    mu_hat : float
        Friction coefficient estimate used by the controller (measured, held).
    reference : float
        Slip reference θ, clipped to [0, 1] (NaN releases the brake: θ = 0).
    params : dict
        ``mass``, ``radius``, ``inertia``, ``bearing_friction``.
    slip_gain : float
        Closed-loop rate c in 1/s.

    Returns
    -------
    float
        Braking torque τ ≥ 0 in N m.

    """
    return _torque(v, omega, mu_hat, _clip_reference(reference), params['mass'],
                   params['radius'], params['inertia'], params['bearing_friction'], slip_gain)


def _clip_reference(reference):
    if np.ndim(reference):
        ref = np.asarray(reference, dtype=float)
        return np.where(np.isnan(ref), 0.0, np.minimum(np.maximum(ref, 0.0), 1.0))
    ref = float(reference)
    if math.isnan(ref):
        return 0.0
    return min(max(ref, 0.0), 1.0)


def _torque(v, omega, mu_hat, ref, mass, radius, inertia, bearing, c):
    ve = _maximum(v, V_MIN)
    lam = (v - radius * omega) / ve                                      # (wheel)
    normal = mass * G
    # lambda' = -(R/(vI))(-Bw + N R mu - tau) - (1 - lambda) N mu/(m v) := -c (lambda - theta)
    # => tau = -Bw + N R mu + (I N/(R m))(1 - lambda) mu - (v I/R) c (lambda - theta)
    tau = (-bearing * omega + normal * radius * mu_hat
           + inertia * normal / (radius * mass) * (1.0 - lam) * mu_hat
           - ve * inertia / radius * c * (lam - ref))
    return _maximum(tau, 0.0)                                            # a brake cannot drive


def _rk4_substep(v, omega, s, h, mu_hat, ref, mass, radius, inertia, bearing, mu_max,
                 lambda_star, c):
    """One classical RK4 step of size h on x = [v, omega, s], tau recomputed at every stage."""
    def rhs(v, omega):
        tau = _torque(v, omega, mu_hat, ref, mass, radius, inertia, bearing, c)
        dv, domega, ds, _ = _derivatives(v, omega, tau, mass, radius, inertia, bearing,
                                         mu_max, lambda_star)
        return dv, domega, ds

    k1 = rhs(v, omega)
    k2 = rhs(v + 0.5 * h * k1[0], omega + 0.5 * h * k1[1])
    k3 = rhs(v + 0.5 * h * k2[0], omega + 0.5 * h * k2[1])
    k4 = rhs(v + h * k3[0], omega + h * k3[1])
    v = v + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    omega = omega + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    s = s + h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
    return v, _maximum(omega, 0.0), s                # a friction brake cannot reverse the wheel
