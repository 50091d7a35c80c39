"""
Event functions: what the switching-point search (``root_search``) asks of a function g(s).

An event function is one output of a phase, shifted and signed so that it is positive while
the phase is admissible (the sliding velocity, or the passive force's distance to the static
threshold); the phase ends at its first zero.  ``EventFunction`` is the interface the search
uses; both the modal phases (``ScalarFunction``) and the augmented ones
(``augmented.AugmentedFunction``) provide it.
"""

import cmath
import math
from typing import Protocol, runtime_checkable, Sequence, Tuple

import numpy as np


@runtime_checkable
class EventFunction(Protocol):
    """
    g(s) on the local time s >= 0 of one phase, with the derivatives and bounds the search needs.

    The bounds must be rigorous: ``derivative_bound(j, a, b)`` >= max |g^(j)| on [a, b].  The
    search's guarantee (no double crossing or grazing touch missed) rests on them.
    """

    def __call__(self, s: float) -> float:
        """Return g(s) (what the root finder evaluates)."""

    def value_and_derivative(self, s: float) -> Tuple[float, float]:
        """Return g(s), g'(s) at one s."""

    def values(self, s: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return g and g' at many s (the block scan)."""

    def derivative_at_zero(self, j: int) -> float:
        """Return g^(j)(0), j = 0 .. ``root_search.TAYLOR_ORDER`` (a phase starting on zero)."""

    def derivative_bound(self, j: int, a: float, b: float) -> float:
        """Return an upper bound of |g^(j)| on one interval [a, b]."""

    def derivative_bounds(self, j: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Return ``derivative_bound`` of many intervals [a_i, b_i] (the block scan)."""


@runtime_checkable
class GridEventFunction(EventFunction, Protocol):
    """An event function that the grid search evaluates by one product with a ``ScanGrid``."""

    def scan_coefficients(self) -> np.ndarray:
        """Return the rows [c; c'; m] that give g, g' and the |g''| bound on the grid."""


class ScalarFunction:
    """
    The event function of a modal phase, g(s) = q . phi(s) + Re sum gamma_k exp(lambda_k s).

    phi(s) = [1, s, s**2, sin(theta0 + alpha s), cos(theta0 + alpha s)] is the forcing basis.
    The grid search uses ``scan_coefficients``; ``values`` and ``derivative_bounds`` serve the
    block scan, which modal phases use only as the reference the grid search is tested against.
    """

    def __init__(self, q: Sequence[float], gamma: Sequence[complex], lam: np.ndarray,
                 theta0: float, alpha: float, rates=None):
        """
        Build from q (5,) and gamma (len(lam),), arrays or lists; ``rates``: lam as a list.

        Kept as Python floats (the scalar evaluation inside root finding, and the one scan
        per phase, run on them); the arrays ``q`` and ``gamma`` are made when asked for.
        """
        self.lam = lam
        self.theta0, self.alpha = theta0, alpha
        q_list = q.tolist() if isinstance(q, np.ndarray) else list(q)
        gamma = gamma.tolist() if isinstance(gamma, np.ndarray) else gamma
        self._terms = list(zip(gamma, lam.tolist() if rates is None else rates))
        self._scalar = (q_list, [term for term in self._terms if term[0] != 0])
        self._harm = math.hypot(q_list[3], q_list[4])
        self._bound_terms = None    # built on first use
        self._at_zero = {}
        self._scan = None

    @property
    def q(self) -> np.ndarray:
        """Coefficients of phi(s) (array (5,))."""
        return np.array(self._scalar[0])

    @property
    def gamma(self) -> np.ndarray:
        """Modal coefficients (complex array, one per lambda)."""
        return np.array([g for g, _ in self._terms], dtype=complex)

    def scan_coefficients(self) -> np.ndarray:
        """
        Return the rows [c; c'; m] with which ``ScanGrid.extended`` gives g, g' and |g''|.

        On the grid g = c @ table and g' = c' @ table, the harmonic re-expressed from
        sin/cos(theta0 + alpha s) by the angle sum; m @ [growth; 1] = w @ growth + w0 bounds
        |g''| on each interval.
        """
        block = self._scan
        if block is None:
            q = self._scalar[0]
            sn, cs = math.sin(self.theta0), math.cos(self.theta0)
            a_cos = q[3] * sn + q[4] * cs
            a_sin = q[3] * cs - q[4] * sn
            alpha = self.alpha
            c = [q[0], q[1], q[2], a_cos, a_sin]
            dc = [q[1], 2.0 * q[2], 0.0, alpha * a_sin, -alpha * a_cos]
            m = [0.0] * len(c)
            for g, la in self._terms:
                gl = g * la
                c += (g.real, -g.imag)
                dc += (gl.real, -gl.imag)
                m += (0.0, 0.0)
            m += [abs(g) * abs(la) ** 2 for g, la in self._terms]
            m.append(2.0 * abs(q[2]) + self._harm * alpha ** 2)
            pad = [0.0] * (len(self._terms) + 1)
            block = self._scan = np.array([c + pad, dc + pad, m])
        return block

    def values(self, s: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Vectorised g(s) and g'(s)."""
        s = np.asarray(s, dtype=float)
        theta = self.theta0 + self.alpha * s
        sn, cs = np.sin(theta), np.cos(theta)
        q0, q1, q2, q3, q4 = self._scalar[0]
        g = q0 + s * (q1 + s * q2) + q3 * sn + q4 * cs
        dg = q1 + 2.0 * q2 * s + self.alpha * (q3 * cs - q4 * sn)
        if self.lam.size:
            e = np.exp(self.lam[:, None] * s)
            g = g + (self.gamma @ e).real
            dg = dg + ((self.gamma * self.lam) @ e).real
        return g, dg

    def __call__(self, s: float) -> float:
        """Return g(s)."""
        q, terms = self._scalar
        theta = self.theta0 + self.alpha * s
        g = q[0] + s * (q[1] + s * q[2]) + q[3] * math.sin(theta) + q[4] * math.cos(theta)
        for gam, la in terms:
            g += (gam * cmath.exp(la * s)).real
        return g

    def value_and_derivative(self, s: float) -> Tuple[float, float]:
        """Scalar g(s), g'(s)."""
        q, terms = self._scalar
        theta = self.theta0 + self.alpha * s
        sn, cs = math.sin(theta), math.cos(theta)
        g = q[0] + s * (q[1] + s * q[2]) + q[3] * sn + q[4] * cs
        dg = q[1] + 2.0 * q[2] * s + self.alpha * (q[3] * cs - q[4] * sn)
        for gam, la in terms:
            e = gam * cmath.exp(la * s)
            g += e.real
            dg += (e * la).real
        return g, dg

    def derivative_at_zero(self, j: int) -> float:
        """Return g^(j)(0) alone (the search mostly needs only j = 0)."""
        value = self._at_zero.get(j)
        if value is None:
            q, terms = self._scalar
            # j-th derivative of q3 sin(theta) + q4 cos(theta) is the same rotated by j pi/2
            angle = self.theta0 + 0.5 * math.pi * j
            poly = (q[0], q[1], 2.0 * q[2])
            value = (poly[j] if j < 3 else 0.0) + self.alpha ** j * (
                q[3] * math.sin(angle) + q[4] * math.cos(angle))
            for gam, la in terms:
                value += (gam * la ** j).real
            self._at_zero[j] = value
        return value

    def derivative_bound(self, j: int, a: float, b: float) -> float:
        """Upper bound of |g^(j)| on one interval [a, b], as a float (no arrays)."""
        if self._bound_terms is None:
            self._bound_terms = ([abs(v) for v in self._scalar[0]],
                                 [(abs(g), abs(la), la.real) for g, la in self._terms])
        q, terms = self._bound_terms
        m = max(abs(a), abs(b))
        if j == 0:
            poly = q[0] + m * (q[1] + q[2] * m)
        elif j == 1:
            poly = q[1] + 2.0 * q[2] * m
        elif j == 2:
            poly = 2.0 * q[2]
        else:
            poly = 0.0
        bound = poly + self._harm * self.alpha ** j
        for abs_gamma, abs_lam, re in terms:
            bound += abs_gamma * abs_lam ** j * math.exp(max(re * a, re * b))
        return bound

    def derivative_bounds(self, j: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Upper bound of |g^(j)| on each [a_i, b_i] (vectorised)."""
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        q = self.q
        if j == 0:
            poly = abs(q[0]) + np.maximum(abs(a), abs(b)) * (abs(q[1]) + abs(q[2]) * np.maximum(
                abs(a), abs(b)))
        elif j == 1:
            poly = abs(q[1]) + 2.0 * abs(q[2]) * np.maximum(abs(a), abs(b))
        elif j == 2:
            poly = 2.0 * abs(q[2]) + 0.0 * a
        else:
            poly = 0.0 * a
        bound = poly + self._harm * self.alpha ** j
        if self.lam.size:
            re = self.lam.real[:, None]
            growth = np.exp(np.maximum(re * a, re * b))
            bound = bound + (np.abs(self.gamma) * np.abs(self.lam) ** j) @ growth
        return bound
