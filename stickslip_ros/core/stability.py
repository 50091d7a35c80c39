"""
Stability in the small of the trivial solution (sections 4, 5 and 8).

Permanent sliding obeys the smooth linear system eq. (8); the trivial solution (11) is stable in
the small when every root of its characteristic equation has a negative real part.  The element
2(D - D*) of the asymmetric damping matrix makes D* > D act as negative damping (law III).
"""

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from stickslip_ros.core.model import Parameters
from stickslip_ros.core.phase import ModeSystem, SLIP_FORWARD


def sliding_eigenvalues(params):
    """Eigenvalues of the sliding system eq. (8) (or its one-mass form), sorted by frequency."""
    lam = np.linalg.eigvals(ModeSystem(params, SLIP_FORWARD).A)
    return lam[np.lexsort((lam.real, np.abs(lam.imag)))]


def natural_frequencies(params):
    """Natural frequencies of the free system without friction and damping (D = D* = 0)."""
    if params.model == 'one_mass':
        return np.array([1.0])
    mu, sigma = params.mu, params.sigma
    # det(K - w^2 M) = 0 with M = diag(mu, 1), K = [[1 + sigma, -1], [-1, 1]]
    w2 = np.roots([mu, -(mu + 1.0 + sigma), sigma])
    return np.sqrt(np.sort(w2.real))


def growth_rate(params):
    """Largest real part of the sliding eigenvalues (> 0: unstable in the small)."""
    return float(np.max(sliding_eigenvalues(params).real))


def is_stable(params):
    """Whether the trivial solution is stable in the small."""
    return growth_rate(params) < 0.0


def critical_damping(D_star, params=None, D_max=10.0):
    """
    Return the smallest internal damping D at which the trivial solution turns stable.

    Returns 0.0 when it is stable already at D = 0 (D* <= 0 for the two-mass system).  The
    growth rate is not monotone in D (it has a minimum and rises again for large D, where the
    damper locks the masses together), so the root is bracketed at that minimum.
    """
    base = (params or Parameters()).replace(law='custom', D_star=float(D_star))

    def rate(D):
        return growth_rate(base.replace(D=D))
    if rate(0.0) < 0.0:
        return 0.0
    best = minimize_scalar(rate, bounds=(0.0, D_max), method='bounded',
                           options={'xatol': 1e-10})
    if best.fun >= 0.0:
        raise ValueError(f'unstable for every D up to {D_max} at D* = {D_star} '
                         f'(least growth rate {best.fun:.3g} at D = {best.x:.3g})')
    return brentq(rate, 0.0, best.x, xtol=1e-14)


def stability_boundary(D_star_values, params=None):
    """Curve D_crit(D*) where the trivial solution loses stability."""
    return np.array([critical_damping(ds, params) for ds in D_star_values])
