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
from typing import NamedTuple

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


class _Wheel(NamedTuple):
    """The constant products of the model, each formed as the equations form it."""

    radius: object
    inertia: object
    mass: object
    neg_bearing: object        # -B
    normal_radius: object      # N R
    slip_torque: object        # I N / (R m)
    neg_normal: object         # -N
    mu_peak: object            # 2 mu_max lambda*
    lambda_sq: object          # lambda*^2


def _wheel(mass, radius, inertia, bearing, mu_max, lambda_star):
    normal = mass * G                                                    # N = m g
    return _Wheel(radius, inertia, mass, -bearing, normal * radius,
                  inertia * normal / (radius * mass), -normal, 2.0 * mu_max * lambda_star,
                  lambda_star * lambda_star)


def _slip_terms(w, v, omega):
    """Return (max(v, V_MIN), slip lambda) (eq. wheel)."""
    ve = _maximum(v, V_MIN)
    return ve, (v - w.radius * omega) / ve                               # (wheel)


def _torque_of(w, ve, lam, bw, mu_term, mu_hat, ref, c):
    # lambda' = -(R/(vI))(-Bw + N R mu - tau) - (1 - lambda) N mu/(m v) := -c (lambda - theta)
    # => tau = -Bw + N R mu + (I N/(R m))(1 - lambda) mu - (v I/R) c (lambda - theta)
    tau = (bw + mu_term + w.slip_torque * (1.0 - lam) * mu_hat
           - ve * w.inertia / w.radius * c * (lam - ref))
    return _maximum(tau, 0.0)                                            # a brake cannot drive


def _accelerations(w, lam, bw, tau):
    """Return (v', omega', mu) for slip lam, -B omega = bw and torque tau (eq. model)."""
    mu = w.mu_peak * lam / (w.lambda_sq + lam * lam)                     # (krsticmu)
    dv = w.neg_normal * mu / w.mass                                      # m v' = -N mu (model)
    domega = (bw + w.normal_radius * mu - tau) / w.inertia               # I w' = -Bw + NR mu - tau
    return dv, domega, mu


def _derivatives(v, omega, tau, mass, radius, inertia, bearing, mu_max, lambda_star):
    """Return (v', omega', s', mu) of the wheel for a braking torque tau."""
    w = _wheel(mass, radius, inertia, bearing, mu_max, lambda_star)
    _, lam = _slip_terms(w, v, omega)
    dv, domega, mu = _accelerations(w, lam, w.neg_bearing * omega, tau)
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
    w = _wheel(mass, radius, inertia, bearing, 1.0, 1.0)
    ve, lam = _slip_terms(w, v, omega)
    return _torque_of(w, ve, lam, w.neg_bearing * omega, w.normal_radius * mu_hat, mu_hat, ref,
                      c)


def _rk4_substep(v, omega, s, h, mu_hat, ref, w, c):
    """
    One classical RK4 step of size h on x = [v, omega, s], tau recomputed at every stage.

    ``h`` is (h/2, h, h/6); ``w`` the wheel's :class:`_Wheel`.
    """
    half, h, sixth = h
    mu_term = w.normal_radius * mu_hat

    def rhs(v, omega):
        ve, lam = _slip_terms(w, v, omega)
        bw = w.neg_bearing * omega
        dv, domega, _ = _accelerations(w, lam, bw, _torque_of(w, ve, lam, bw, mu_term, mu_hat,
                                                              ref, c))
        return dv, domega

    k1 = rhs(v, omega)
    v2, omega2 = v + half * k1[0], omega + half * k1[1]
    k2 = rhs(v2, omega2)
    v3, omega3 = v + half * k2[0], omega + half * k2[1]
    k3 = rhs(v3, omega3)
    v4, omega4 = v + h * k3[0], omega + h * k3[1]
    k4 = rhs(v4, omega4)
    s = s + sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)                       # s' = v
    omega = omega + sixth * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    v = v + sixth * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    return v, _maximum(omega, 0.0), s                # a friction brake cannot reverse the wheel
