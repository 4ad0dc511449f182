r"""
A mass on a spring, position-controlled by a PID, tracking a square wave (numpy only).

This is the model behind ``mass_spring_pid.py``, the example of a user's own system that
``rlses run config/tune_parameters.yaml`` tunes; it is not one of the package's plants.

The loop.  Mass :math:`m`, damping :math:`c`, stiffness :math:`k`, position :math:`x`,
reference :math:`r(t)` a square wave of amplitude :math:`R` and half period :math:`H`.  The
controller is a PID with the derivative on the measurement (no kick at the edges of the
square wave) and the spring force fed forward:

.. math::

    u = k_p (r - x) + k_i q - k_d \dot x + k r, \qquad \dot q = r - x,

    m \ddot x + (c + k_d) \dot x + (k + k_p) x = (k + k_p) r + k_i q.

The performance signal is the RMS tracking error over the last period :math:`2H`,
:math:`y = \sqrt{\frac{1}{2H}\int_{t-2H}^{t} e^2\,d\tau}` with :math:`e = r - x`.

Its minimiser.  With :math:`k_i = 0` the loop is the standard second-order system,
:math:`\omega_n^2 = (k + k_p)/m`, :math:`2 \zeta \omega_n = (c + k_d)/m`, and the integral
of :math:`e^2` after a step of size :math:`S` is :math:`S^2 (1 + 4\zeta^2)/(4 \zeta \omega_n)`,
smallest at :math:`\zeta = 1/2`: :math:`k_d^* = \sqrt{m (k + k_p)} - c`.  A square wave
restarts the response every :math:`H` before it has fully settled, so the exact optimum
differs from that by terms of order :math:`e^{-2 \zeta \omega_n H}`; :func:`optimum` finds
it from the exact periodic steady state (below) for any gains, :math:`k_i` included, and
:func:`certificate` checks it.

Exactness.  The state :math:`z = (x, \dot x, q)` with :math:`r` held over a step is a linear
system :math:`\dot w = M w`, :math:`w = (z, r)`; over a step :math:`\Delta` it moves by
:math:`w \leftarrow e^{M\Delta} w` and :math:`\int e^2 = w^T G w` with
:math:`G = \int_0^\Delta e^{M^T s} h^T h\, e^{M s} ds` (Van Loan's block exponential,
:math:`e = h w`).  So :class:`MassSpringPID` advances exactly (no integration error) and
its RMS signal in steady state equals :func:`periodic_rms`, which solves the periodic
steady state directly: the input is anti-periodic, so :math:`z(H) = -z(0)`.
"""

import argparse
import json
import math

import numpy as np

__all__ = ['DEFAULTS', 'expm', 'stable', 'why_unstable', 'MassSpringPID', 'periodic_rms',
           'optimum', 'analytic_optimum', 'certificate']

#: the example's physics and gains (SI units); kd is what the example tunes
DEFAULTS = {'mass': 0.25, 'damping': 1.0, 'stiffness': 100.0, 'amplitude': 0.1,
            'half_period': 0.25, 'kp': 300.0, 'ki': 0.0, 'kd': 9.0}


def expm(a):
    """Return the matrix exponential of a small matrix (scaling and squaring, Taylor)."""
    a = np.asarray(a, dtype=float)
    norm = np.linalg.norm(a, 1)
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = a / 2.0 ** squarings
    result = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for n in range(1, 20):                     # ||scaled|| <= 1/2: 2^-20/20! is far below eps
        term = term @ scaled / n
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def why_unstable(mass, damping, stiffness, kp, ki, kd):
    """
    Return why gains are not allowed ('' if they are), by the Routh-Hurwitz criterion.

    The closed loop's characteristic polynomial is
    m s^3 + (c + kd) s^2 + (k + kp) s + ki; every gain must be finite and >= 0.
    """
    for name, value in (('kp', kp), ('ki', ki), ('kd', kd)):
        if not math.isfinite(value) or value < 0.0:
            return f'{name}: {value!r} must be finite and >= 0'
    a2, a1, a0 = damping + kd, stiffness + kp, ki
    if a2 <= 0.0 or a1 <= 0.0 or a2 * a1 <= mass * a0:
        return (f'gains kp={kp:g}, ki={ki:g}, kd={kd:g} make the closed loop unstable '
                f'(Routh-Hurwitz: (c + kd)(k + kp) > m ki required)')
    return ''


def stable(mass, damping, stiffness, kp, ki, kd):
    """Return True if the gains are allowed (see :func:`why_unstable`)."""
    return not why_unstable(mass, damping, stiffness, kp, ki, kd)


def _system(mass, damping, stiffness, kp, ki, kd):
    """Return (M, h): w' = M w with w = (x, v, q, r), e = h w."""
    m = np.zeros((4, 4))
    m[0, 1] = 1.0                                                    # x' = v
    m[1, :] = [-(stiffness + kp), -(damping + kd), ki, stiffness + kp]
    m[1, :] /= mass                                                  # m v' = ...
    m[2, 0], m[2, 3] = -1.0, 1.0                                     # q' = r - x
    h = np.array([[-1.0, 0.0, 0.0, 1.0]])                            # e = r - x
    return m, h


def _step_matrices(system, delta):
    """
    Return (E, G): w(delta) = E w(0), integral of e^2 over the step = w0' G w0.

    Van Loan's block exponential over delta / 2^n (short enough that exp(-M' t) stays
    well conditioned for stiff gains), then n doublings:
    E_2t = E_t E_t, G_2t = G_t + E_t' G_t E_t.
    """
    m, h = system
    n = m.shape[0]
    halvings = max(0, int(math.ceil(math.log2(max(np.linalg.norm(m, 1) * delta, 1e-300)))) + 4)
    t = delta / 2.0 ** halvings
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = -m.T
    block[:n, n:] = h.T @ h
    block[n:, n:] = m
    f = expm(block * t)                                              # Van Loan
    e = f[n:, n:]
    g = e.T @ f[:n, n:]
    for _ in range(halvings):
        g = g + e.T @ g @ e
        e = e @ e
    return e, 0.5 * (g + g.T)


class MassSpringPID:
    """
    The loop advanced exactly in steps of ``step`` s, with its RMS tracking error signal.

    ``half_period`` must be a whole number of steps; gains change between steps
    (:meth:`set_gains`), as a PID's gains do when someone sets its parameters.
    """

    def __init__(self, mass, damping, stiffness, amplitude, half_period, kp, ki, kd,
                 step=0.001):
        self.physics = (float(mass), float(damping), float(stiffness))
        self.amplitude = float(amplitude)
        self.step = float(step)
        self.half_steps = int(round(half_period / step))
        if self.half_steps < 1 or abs(self.half_steps * step - half_period) > 1e-9:
            raise ValueError(f'half_period: {half_period!r} must be a whole number of '
                             f'steps of {step!r} s')
        self.half_period = self.half_steps * self.step
        self.z = np.zeros(3)
        self.k = 0                                                   # steps done
        self.window = np.zeros(2 * self.half_steps)                  # integral of e^2
        self.set_gains(kp, ki, kd)

    def set_gains(self, kp, ki, kd):
        """Use new gains from the next step on; raise ValueError for unstable ones."""
        why = why_unstable(*self.physics, kp, ki, kd)
        if why:
            raise ValueError(why)
        self.gains = (float(kp), float(ki), float(kd))
        self.e_step, self.g_step = _step_matrices(_system(*self.physics, *self.gains),
                                                  self.step)

    def reference(self, k=None):
        """Return the reference during step ``k`` (default: the next step)."""
        k = self.k if k is None else k
        return self.amplitude if (k // self.half_steps) % 2 == 0 else -self.amplitude

    @property
    def time(self):
        """Return the simulated time in s."""
        return self.k * self.step

    def advance(self):
        """Advance one step exactly; keep its integral of e^2 for the RMS window."""
        w = np.append(self.z, self.reference())
        self.window[self.k % self.window.size] = float(w @ self.g_step @ w)
        self.z = (self.e_step @ w)[:3]
        self.k += 1

    @property
    def ready(self):
        """Return True once a whole period has been simulated."""
        return self.k >= self.window.size

    def rms(self):
        """Return the RMS tracking error over the last period (2 half periods)."""
        return math.sqrt(max(0.0, float(np.sum(self.window))) / (2.0 * self.half_period))


def periodic_rms(mass, damping, stiffness, amplitude, half_period, kp, ki, kd):
    """
    Return the exact RMS tracking error of the periodic steady state.

    The input is anti-periodic (r(t + H) = -r(t)), so z(H) = -z(0): with
    [z(H); R] = E_H [z(0); R], z(0) = -(I + Phi)^-1 gamma R, and the mean of e^2 over a
    period is the integral over one half period divided by H (e^2 repeats).
    """
    why = why_unstable(mass, damping, stiffness, kp, ki, kd)
    if why:
        raise ValueError(why)
    e, g = _step_matrices(_system(mass, damping, stiffness, kp, ki, kd), half_period)
    phi, gamma = e[:3, :3], e[:3, 3]
    z0 = -np.linalg.solve(np.eye(3) + phi, gamma * amplitude)
    w0 = np.append(z0, amplitude)
    return math.sqrt(float(w0 @ g @ w0) / half_period)


def analytic_optimum(mass, damping, stiffness, kp, **_):
    """Return kd* = sqrt(m (k + kp)) - c, the ISE-optimal damping zeta = 1/2 (ki = 0)."""
    return math.sqrt(mass * (stiffness + kp)) - damping


def optimum(mass, damping, stiffness, amplitude, half_period, kp, ki, tol=1e-10, **_):
    """
    Return (kd*, rms*): the kd that minimises :func:`periodic_rms`, by golden section.

    Searched over kd in [0, 20 sqrt(m (k + kp))] (zeta up to 10); the RMS is unimodal there
    (:func:`certificate` checks the bracket and both neighbours).
    """
    def cost(kd):
        return periodic_rms(mass, damping, stiffness, amplitude, half_period, kp, ki, kd)

    lo, hi = 0.0, 20.0 * math.sqrt(mass * (stiffness + kp))
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = cost(a), cost(b)
    while hi - lo > tol * max(1.0, abs(hi)):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - ratio * (hi - lo)
            fa = cost(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + ratio * (hi - lo)
            fb = cost(b)
    kd = 0.5 * (lo + hi)
    return kd, cost(kd)


def certificate(params, grid=2001):
    """
    Return a dict that certifies :func:`optimum` for the example's ``params``.

    ``kd``, ``rms``: the optimum; ``analytic_kd``: sqrt(m (k + kp)) - c (exact for an
    infinitely long half period and ki = 0); ``grid_kd``: the best of ``grid`` points of
    the search interval (it must lie next to kd); ``left``/``right``: the RMS one part in
    10^4 of kd to either side (both larger); ``simulated_rms``: the RMS signal of
    :class:`MassSpringPID` after 20 periods at kd (equal to ``rms``: the stepping is exact).
    """
    p = dict(DEFAULTS, **params)
    kd, rms = optimum(**p)
    physics = {k: p[k] for k in ('mass', 'damping', 'stiffness', 'amplitude', 'half_period')}
    hi = 20.0 * math.sqrt(p['mass'] * (p['stiffness'] + p['kp']))
    kds = np.linspace(0.0, hi, grid)
    costs = [periodic_rms(**physics, kp=p['kp'], ki=p['ki'], kd=v) for v in kds]
    loop = MassSpringPID(**physics, kp=p['kp'], ki=p['ki'], kd=kd)
    for _ in range(20 * loop.window.size):
        loop.advance()
    step = 1e-4 * max(1.0, kd)
    return {'kd': kd, 'rms': rms,
            'analytic_kd': analytic_optimum(**p) if p['ki'] == 0.0 else None,
            'grid_kd': float(kds[int(np.argmin(costs))]), 'grid_step': float(kds[1]),
            'left': periodic_rms(**physics, kp=p['kp'], ki=p['ki'], kd=kd - step),
            'right': periodic_rms(**physics, kp=p['kp'], ki=p['ki'], kd=kd + step),
            'simulated_rms': loop.rms()}


def main(argv=None):
    """Print the certified optimum kd* of the example (``--json`` for every number)."""
    ap = argparse.ArgumentParser(description='The optimal derivative gain of the example.')
    for name, value in DEFAULTS.items():
        if name != 'kd':
            ap.add_argument(f'--{name.replace("_", "-")}', type=float, default=value)
    ap.add_argument('--json', action='store_true', help='print the whole certificate')
    args = ap.parse_args(argv)
    cert = certificate({k: getattr(args, k) for k in DEFAULTS if k != 'kd'})
    if args.json:
        print(json.dumps(cert, indent=2))
    else:
        print(f"kd* = {cert['kd']:.6f}  (RMS tracking error {cert['rms']:.6f} m; "
              f"sqrt(m (k + kp)) - c = {cert['analytic_kd']})")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
