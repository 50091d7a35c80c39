"""
A phase's outputs, compiled: at one local time, at the samples of an advance, Gauss nodes.

A phase's outputs are y(s) = R b(s) with b(s) = [1, s, s**2, sin(theta0 + alpha s),
cos(theta0 + alpha s), Re e^(lambda_0 s), Im e^(lambda_0 s), ...] (``phase.Phase``).  On a
uniform sample grid the exponentials advance by one complex product per sample, taken afresh
from exp every ``ANCHOR`` samples, so that rounding cannot accumulate.
"""

import cmath
import math

import numpy as np

from stickslip_ros.core.energy import _GAUSS_W, _GAUSS_X
from stickslip_ros.core.equations import (CONTACT_FORCE, ETA, ETA_DOT, N_OUT, XI1, XI1_DOT,
                                          XI2, XI2_DOT)
from stickslip_ros.core.kernel.jit import compiled

ANCHOR = 32
GAUSS_X = _GAUSS_X.copy()
GAUSS_W = _GAUSS_W.copy()


@compiled
def point(R, k, modes, theta0, alpha, s, y):
    """Fill y (N_OUT) with the outputs at local time s (``Phase.point``)."""
    theta = theta0 + alpha * s
    sn, cs = math.sin(theta), math.cos(theta)
    for r in range(N_OUT):
        y[r] = R[r, 0] + R[r, 1] * s + R[r, 2] * (s * s) + R[r, 3] * sn + R[r, 4] * cs
    for j in range(k):
        z = cmath.exp(modes[j] * s)
        for r in range(N_OUT):
            y[r] += R[r, 5 + 2 * j] * z.real + R[r, 6 + 2 * j] * z.imag
    return y


@compiled
def samples(R, k, modes, theta0, alpha, tau0_hi, tau0_lo, off_hi, off_lo, mode, sample_at,
            first, count, step, out, out_mode):
    """
    The samples first .. first + count - 1 of ``sample_at`` in this phase, into out[1:].

    ``step`` > 0: the taus are uniform with that step (``sampling.uniform_step``).
    """
    z = np.empty(k + 1, np.complex128)
    e = np.empty(k + 1, np.complex128)
    rates = np.empty(k + 1, np.complex128)
    rates[0] = complex(0.0, alpha)
    for j in range(k):
        rates[j + 1] = modes[j]
    for j in range(k + 1):
        e[j] = cmath.exp(rates[j] * step)
    for i in range(count):
        m = first + i
        s = (sample_at[m] - tau0_hi) - tau0_lo
        if step <= 0.0 or i % ANCHOR == 0:
            z[0] = cmath.exp(complex(0.0, theta0 + alpha * s))
            for j in range(k):
                z[j + 1] = cmath.exp(modes[j] * s)
        else:
            for j in range(k + 1):
                z[j] = z[j] * e[j]
        sn, cs = z[0].imag, z[0].real
        for r in range(N_OUT):
            y = R[r, 0] + R[r, 1] * s + R[r, 2] * (s * s) + R[r, 3] * sn + R[r, 4] * cs
            for j in range(k):
                y += R[r, 5 + 2 * j] * z[j + 1].real + R[r, 6 + 2 * j] * z[j + 1].imag
            out[1 + r, m] = y
        for r in (XI1, XI2, ETA):
            out[1 + r, m] = (out[1 + r, m] + off_lo) + off_hi
        out_mode[m] = mode


@compiled
def audit_stretch(R, k, modes, theta0, alpha, sa, sb, panel, one_mass, sigma, D, audit):
    """
    Add drive work, damper and friction dissipation over [sa, sb] to audit[0:3].

    ``energy.EnergyAccount.flush`` for one stretch: Gauss panels of at most ``panel``.
    """
    panels = max(1, int(math.ceil((sb - sa) / panel)))
    step = (sb - sa) / panels
    damping = 2.0 * D
    y = np.empty(N_OUT)
    for j in range(panels):
        left = sa + j * step
        right = sb if j == panels - 1 else left + step
        half = 0.5 * (right - left)
        centre = 0.5 * (right + left)
        for i in range(GAUSS_X.size):
            point(R, k, modes, theta0, alpha, centre + half * GAUSS_X[i], y)
            w = half * GAUSS_W[i]
            eta_dot = y[ETA_DOT]
            if one_mass:
                spring = (y[ETA] - y[XI2]) + damping * (eta_dot - y[XI2_DOT])
                damper = damping * (eta_dot - y[XI2_DOT]) ** 2
            else:
                spring = sigma * (y[ETA] - y[XI1])
                damper = damping * (y[XI1_DOT] - y[XI2_DOT]) ** 2
            audit[0] += w * (spring * eta_dot)
            audit[1] += w * damper
            audit[2] += w * (-y[CONTACT_FORCE] * y[XI2_DOT])
