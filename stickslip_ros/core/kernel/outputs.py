"""
A phase's outputs, compiled: at one local time, at the samples of an advance, Gauss nodes.

A phase's outputs are y(s) = R b(s) with b(s) = [1, s, s**2, sin(theta0 + alpha s),
cos(theta0 + alpha s), Re e^(lambda_0 s), Im e^(lambda_0 s), ...] (``modal_phase.Phase``).  On a
uniform sample grid the exponentials at a sample are those at the phase's first sample times
two entries of a table of powers of exp(lambda step) (``fill_powers``, kept per mode system
and step), so that rounding cannot accumulate; at the Gauss nodes of the energy audit they are
the panel centre's times the nodes' fixed offsets.
"""

import cmath
import math

import numpy as np

from stickslip_ros.core.energy import _GAUSS_W, _GAUSS_X
from stickslip_ros.core.equations import (CONTACT_FORCE, ETA, ETA_DOT, N_OUT, XI1, XI1_DOT,
                                          XI2, XI2_DOT)
from stickslip_ros.core.jit import compiled
from stickslip_ros.core.kernel.layout import MAX_COLUMNS, MAX_N

ANCHOR = 32        # samples from one anchor's exponentials (a table of powers of the step)
COARSE = 128       # anchors reached from the first sample by a table (beyond: exp)
BLOCK = 64         # samples evaluated together
SCRATCH = MAX_COLUMNS * BLOCK + 2 * (MAX_N + 1)     # a block's basis, the first exponentials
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
def point_tuple(R, k, modes, theta0, alpha, s):
    """Return the outputs at local time s as a tuple (``point`` for a snapshot)."""
    y = point(R, k, modes, theta0, alpha, s, np.empty(N_OUT))
    return y[0], y[1], y[2], y[3], y[4], y[5], y[6]


@compiled
def _rates(k, modes, alpha):
    """Return the rates of a phase's exponentials: the harmonic's i alpha, then the modes."""
    rates = np.empty(k + 1, np.complex128)
    rates[0] = complex(0.0, alpha)
    for j in range(k):
        rates[j + 1] = modes[j]
    return rates


@compiled
def _outputs(R, ncol, basis, count, out, column, offset_hi, offset_lo):
    """out[1 + r, column + i] = R[r] . basis[:, i] for i < count (positions offset)."""
    total = np.empty(BLOCK)
    for r in range(N_OUT):
        first = R[r, 0]
        for i in range(count):
            total[i] = first
        for c in range(1, ncol):
            rc = R[r, c]
            row = basis[c]
            for i in range(count):
                total[i] += rc * row[i]
        target = out[1 + r]
        if r == XI1 or r == XI2 or r == ETA:
            for i in range(count):
                target[column + i] = (total[i] + offset_lo) + offset_hi
        else:
            for i in range(count):
                target[column + i] = total[i]


@compiled
def fill_powers(k, modes, alpha, step, count, table):
    """
    Fill table[j] with exp(rate_j step m) (m < ANCHOR), exp(rate_j step ANCHOR q) at ANCHOR + q.

    rate_0 = i alpha (the harmonic), rate_j = modes[j - 1]; table[j, 0] the real parts,
    table[j, 1] the imaginary ones; what ``count`` samples need of it (count < 0: all).
    """
    fine = ANCHOR if count < 0 else min(ANCHOR, count)
    coarse = COARSE if count < 0 else min(COARSE, (count + ANCHOR - 1) // ANCHOR)
    for j in range(k + 1):
        rate = complex(0.0, alpha) if j == 0 else modes[j - 1]
        for m in range(fine):
            e = cmath.exp(rate * (step * m))
            table[j, 0, m], table[j, 1, m] = e.real, e.imag
        for q in range(coarse):
            e = cmath.exp(rate * (step * (ANCHOR * q)))
            table[j, 0, ANCHOR + q], table[j, 1, ANCHOR + q] = e.real, e.imag


@compiled
def samples(R, k, modes, theta0, alpha, tau0_hi, tau0_lo, off_hi, off_lo, mode, sample_at,
            first, count, step, out, out_mode):
    """Evaluate samples as ``sampled`` does, with the powers of step they need made here."""
    table = np.empty((k + 1, 2, ANCHOR + COARSE))
    if step > 0.0:
        fill_powers(k, modes, alpha, step, count, table)
    sampled(R, k, modes, theta0, alpha, tau0_hi, tau0_lo, off_hi, off_lo, mode, sample_at,
            first, count, step, out, out_mode, table, np.empty(SCRATCH))


@compiled
def sampled(R, k, modes, theta0, alpha, tau0_hi, tau0_lo, off_hi, off_lo, mode, sample_at,
            first, count, step, out, out_mode, table, scratch):
    """
    Evaluate the samples first .. first + count - 1 of ``sample_at`` into out[1:], mode too.

    ``step`` > 0: the taus are uniform with that step (``sampling.uniform_step``) and
    ``table`` holds its powers (``fill_powers``): the exponentials at a sample are those at
    the call's first sample times the table's, from exp again past COARSE anchors.  Evaluated
    in blocks: the basis of a block's samples (one flat array, indexed in place), then its
    product with R; ``scratch`` (SCRATCH entries) holds them.
    """
    ncol = 5 + 2 * k
    basis = scratch
    zr = scratch[MAX_COLUMNS * BLOCK:]
    zi = scratch[MAX_COLUMNS * BLOCK + MAX_N + 1:]
    if step > 0.0:
        s0 = (sample_at[first] - tau0_hi) - tau0_lo
        for j in range(k + 1):
            z = _exp_rate(j, modes, theta0, alpha, s0)
            zr[j], zi[j] = z.real, z.imag
    for block in range(0, count, BLOCK):
        size = min(BLOCK, count - block)
        for i in range(size):
            s = (sample_at[first + block + i] - tau0_hi) - tau0_lo
            basis[BLOCK + i] = s
            basis[2 * BLOCK + i] = s * s
        if step <= 0.0:
            for i in range(size):
                s = basis[BLOCK + i]
                for j in range(k + 1):
                    z = _exp_rate(j, modes, theta0, alpha, s)
                    re_row, im_row = (4, 3) if j == 0 else (3 + 2 * j, 4 + 2 * j)
                    basis[re_row * BLOCK + i] = z.real
                    basis[im_row * BLOCK + i] = z.imag
        else:
            for a in range(0, size, ANCHOR):
                q = (block + a) // ANCHOR
                m_count = min(ANCHOR, size - a)
                for j in range(k + 1):
                    if q < COARSE:
                        cr, ci = table[j, 0, ANCHOR + q], table[j, 1, ANCHOR + q]
                        ar = zr[j] * cr - zi[j] * ci
                        ai = zr[j] * ci + zi[j] * cr
                    else:
                        z = _exp_rate(j, modes, theta0, alpha, basis[BLOCK + a])
                        ar, ai = z.real, z.imag
                    re_row, im_row = (4, 3) if j == 0 else (3 + 2 * j, 4 + 2 * j)
                    re0 = re_row * BLOCK + a
                    im0 = im_row * BLOCK + a
                    for m in range(m_count):
                        pr, pi = table[j, 0, m], table[j, 1, m]
                        basis[re0 + m] = ar * pr - ai * pi
                        basis[im0 + m] = ar * pi + ai * pr
        _products(R, ncol, basis, size, out, first + block, off_hi, off_lo)
    for i in range(count):
        out_mode[first + i] = mode


@compiled
def _exp_rate(j, modes, theta0, alpha, s):
    """exp(i (theta0 + alpha s)) for j = 0, else exp(modes[j - 1] s)."""
    if j == 0:
        return cmath.exp(complex(0.0, theta0 + alpha * s))
    return cmath.exp(modes[j - 1] * s)


@compiled
def _products(R, ncol, basis, count, out, column, offset_hi, offset_lo):
    """
    out[1 + r, column + i] = R[r] . basis[:, i] (basis flat, rows of BLOCK; positions offset).

    The sum over the columns in their order, written out for the column counts of one and
    two modes so that it stays in registers; the basis rows and the targets as views, so that
    the loops index them from 0.
    """
    b1, b2 = basis[BLOCK:2 * BLOCK], basis[2 * BLOCK:3 * BLOCK]
    b3, b4 = basis[3 * BLOCK:4 * BLOCK], basis[4 * BLOCK:5 * BLOCK]
    b5, b6 = basis[5 * BLOCK:6 * BLOCK], basis[6 * BLOCK:7 * BLOCK]
    b7, b8 = basis[7 * BLOCK:8 * BLOCK], basis[8 * BLOCK:9 * BLOCK]
    for r in range(N_OUT):
        lo, hi = (offset_lo, offset_hi) if r == XI1 or r == XI2 or r == ETA else (0.0, 0.0)
        r0, r1, r2, r3, r4 = R[r, 0], R[r, 1], R[r, 2], R[r, 3], R[r, 4]
        target = out[1 + r, column:column + count]
        if ncol == 9:
            r5, r6, r7, r8 = R[r, 5], R[r, 6], R[r, 7], R[r, 8]
            for i in range(count):
                target[i] = ((r0 + r1 * b1[i] + r2 * b2[i] + r3 * b3[i] + r4 * b4[i]
                              + r5 * b5[i] + r6 * b6[i] + r7 * b7[i] + r8 * b8[i]) + lo) + hi
        elif ncol == 7:
            r5, r6 = R[r, 5], R[r, 6]
            for i in range(count):
                target[i] = ((r0 + r1 * b1[i] + r2 * b2[i] + r3 * b3[i] + r4 * b4[i]
                              + r5 * b5[i] + r6 * b6[i]) + lo) + hi
        else:
            for i in range(count):
                total = r0 + r1 * b1[i] + r2 * b2[i] + r3 * b3[i] + r4 * b4[i]
                for c in range(5, ncol):
                    total += R[r, c] * basis[c * BLOCK + i]
                target[i] = (total + lo) + hi


@compiled
def uniform_step(taus):
    """``sampling.uniform_step``, compiled: the step of a uniform grid, else 0.0."""
    n = taus.size
    if n < 16:
        return 0.0
    step = (taus[n - 1] - taus[0]) / (n - 1)
    tolerance = 8.0 * np.finfo(np.float64).eps * max(abs(taus[0]), abs(taus[n - 1]), step)
    for i in range(n):
        if abs(taus[i] - (taus[0] + step * i)) > tolerance:
            return 0.0
    return step


@compiled
def audit_stretch(R, k, modes, theta0, alpha, sa, sb, panel, one_mass, sigma, D, audit):
    """
    Add drive work, damper and friction dissipation over [sa, sb] to audit[0:3].

    ``energy.EnergyAccount.flush`` for one stretch: Gauss panels of at most ``panel``; the
    exponentials at a panel's nodes from one exp at its centre and the nodes' offsets.
    """
    panels = max(1, int(math.ceil((sb - sa) / panel)))
    step = (sb - sa) / panels
    damping = 2.0 * D
    nodes = GAUSS_X.size
    ncol = 5 + 2 * k
    rates = _rates(k, modes, alpha)
    shift = np.empty((k + 1, nodes), np.complex128)
    for j in range(k + 1):
        for i in range(nodes):
            shift[j, i] = cmath.exp(rates[j] * (0.5 * step * GAUSS_X[i]))
    basis = np.empty((ncol, nodes))
    y = np.empty((1 + N_OUT, nodes))
    z = np.empty(k + 1, np.complex128)
    for p in range(panels):
        left = sa + p * step
        right = sb if p == panels - 1 else left + step
        half = 0.5 * (right - left)
        centre = 0.5 * (right + left)
        z[0] = cmath.exp(complex(0.0, theta0 + alpha * centre))
        for j in range(k):
            z[j + 1] = cmath.exp(modes[j] * centre)
        for i in range(nodes):
            s = centre + half * GAUSS_X[i]
            basis[1, i] = s
            basis[2, i] = s * s
            h = z[0] * shift[0, i]
            basis[3, i] = h.imag
            basis[4, i] = h.real
            for j in range(k):
                m = z[j + 1] * shift[j + 1, i]
                basis[5 + 2 * j, i] = m.real
                basis[6 + 2 * j, i] = m.imag
        _outputs(R, ncol, basis, nodes, y, 0, 0.0, 0.0)
        for i in range(nodes):
            w = half * GAUSS_W[i]
            eta_dot = y[1 + ETA_DOT, i]
            if one_mass:
                spring = (y[1 + ETA, i] - y[1 + XI2, i]) + damping * (eta_dot - y[1 + XI2_DOT, i])
                damper = damping * (eta_dot - y[1 + XI2_DOT, i]) ** 2
            else:
                spring = sigma * (y[1 + ETA, i] - y[1 + XI1, i])
                damper = damping * (y[1 + XI1_DOT, i] - y[1 + XI2_DOT, i]) ** 2
            audit[0] += w * (spring * eta_dot)
            audit[1] += w * damper
            audit[2] += w * (-y[1 + CONTACT_FORCE, i] * y[1 + XI2_DOT, i])
