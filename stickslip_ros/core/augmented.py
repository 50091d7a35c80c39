"""
The fallback phase solution: the augmented matrix exponential.

Where the modal form of ``modal_phase`` is ill-conditioned (a nearly defective matrix, near
critical damping, or a harmonic forcing in resonance with an undamped eigenvalue) the phase is
solved as z' = M z with z = [x; phi] and M = [[A, B], [0, G]] (phi' = G phi for the forcing basis),
so z(s) = expm(s M) z(0).  Exact too, but each evaluation costs a matrix exponential.
"""

import math
from typing import Tuple

import numpy as np
from scipy.linalg import expm


def basis_generator(alpha: float) -> np.ndarray:
    """Matrix G with phi' = G phi for phi = [1, s, s**2, sin(theta), cos(theta)]."""
    G = np.zeros((5, 5))
    G[1, 0] = 1.0
    G[2, 1] = 2.0
    G[3, 4] = alpha
    G[4, 3] = -alpha
    return G


class AugmentedPhase:
    """Phase solved by the augmented matrix exponential, z' = [[A, B], [0, G]] z, z = [x; phi]."""

    def __init__(self, A: np.ndarray, B: np.ndarray, Cx: np.ndarray, Dphi: np.ndarray,
                 x0: np.ndarray, theta0: float, alpha: float):
        n = A.shape[0]
        self.M = np.zeros((n + 5, n + 5))
        self.M[:n, :n] = A
        self.M[:n, n:] = B
        self.M[n:, n:] = basis_generator(alpha)
        self.C = np.hstack([Cx, Dphi])
        self.z0 = np.concatenate([np.asarray(x0, float),
                                  [1.0, 0.0, 0.0, math.sin(theta0), math.cos(theta0)]])
        self.n = n
        self.norm_A = float(np.linalg.norm(A, 2))
        self.abs_B = np.abs(B)

    def release(self) -> None:
        """Nothing to drop: an augmented phase caches no event functions."""

    def states(self, s) -> np.ndarray:
        """Return the augmented states z(s), shape (len(s), n + 5)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return expm(s[:, None, None] * self.M) @ self.z0

    def outputs(self, s, rows=slice(None)) -> np.ndarray:
        """Evaluate the outputs at local times s: array (rows, len(s))."""
        return self.C[rows] @ self.states(s).T

    def point(self, s: float) -> np.ndarray:
        """Evaluate all outputs at one local time s: array (N_OUT,)."""
        return self.outputs(s)[:, 0]

    def function(self, row: int, sign: float = 1.0, const: float = 0.0) -> 'AugmentedFunction':
        """Return the event function sign*y_row + const."""
        c = sign * self.C[row].copy()
        return AugmentedFunction(self, c, const)


class AugmentedFunction:
    """Event function c . z(s) + const of an AugmentedPhase (an ``EventFunction``)."""

    def __init__(self, phase: AugmentedPhase, c: np.ndarray, const: float):
        self.phase, self.c, self.const = phase, c, const
        self.dc = c @ phase.M
        self._rows = [c]     # c M^j, j = 0, 1, ...

    def _row(self, j: int) -> np.ndarray:
        rows = self._rows
        while len(rows) <= j:
            rows.append(rows[-1] @ self.phase.M)
        return rows[j]

    def values(self, s) -> Tuple[np.ndarray, np.ndarray]:
        """Vectorised g(s) and g'(s)."""
        z = self.phase.states(s)
        return z @ self.c + self.const, z @ self.dc

    def __call__(self, s: float) -> float:
        """Return g(s)."""
        return float(self.values([s])[0][0])

    def value_and_derivative(self, s: float) -> Tuple[float, float]:
        """Scalar g(s), g'(s)."""
        g, dg = self.values([s])
        return float(g[0]), float(dg[0])

    def derivative_at_zero(self, j: int) -> float:
        """Return g^(j)(0) = c M^j z(0) (+ const for j = 0)."""
        return float(self._row(j) @ self.phase.z0) + (self.const if j == 0 else 0.0)

    def derivative_bound(self, j: int, a: float, b: float) -> float:
        """Bound of |g^(j)| on one interval [a, b], as a float."""
        return float(np.max(self.derivative_bounds(j, a, b)))

    def derivative_bounds(self, j: int, a, b) -> np.ndarray:
        """
        Bound |g^(j)| on [a, b] (vectorised).

        g^(j)(s) = r . z(s) with r = c M^j, split into the state part and the forcing part.
        The forcing basis is explicit, |phi(s)| <= Phi = [1, m, m**2, 1, 1] with m = max |s|;
        the state obeys x' = A x + B phi, so on [a, b] of width w
        |x(s)| <= exp(|A| w) (|x(a)| + w | |B| Phi |).
        """
        a = np.atleast_1d(np.asarray(a, float))
        b = np.atleast_1d(np.asarray(b, float))
        phase, n = self.phase, self.phase.n
        row = self._row(j)
        width = b - a
        m = np.maximum(np.abs(a), np.abs(b))
        ones = np.ones_like(m)
        phi = np.array([ones, m, m * m, ones, ones])
        x_a = np.linalg.norm(phase.states(a)[:, :n], axis=1)
        forcing = np.linalg.norm(phase.abs_B @ phi, axis=0)
        x_bound = np.exp(phase.norm_A * width) * (x_a + width * forcing)
        bound = np.linalg.norm(row[:n]) * x_bound + np.abs(row[n:]) @ phi
        if j == 0:
            bound = bound + abs(self.const)
        return bound
