"""
The trivial solution (eq. 11) and its stability in the small (sections 4, 5 and 8).

Permanent sliding obeys the smooth linear system eq. (8); the trivial solution (11) is stable in
the small when every root of its characteristic equation has a negative real part.  The element
2(D - D*) of the asymmetric damping matrix makes D* > D act as negative damping (law III).
"""

from functools import lru_cache
from typing import Optional, Tuple

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from stickslip_ros.core.drive import DriveState
from stickslip_ros.core.equations import (equations, MODES, SLIP_BACKWARD, SLIP_FORWARD, STICK,
                                          XI1, XI1_DOT, XI2, XI2_DOT)
from stickslip_ros.core.modal_phase import mode_system
from stickslip_ros.core.model import Parameters


def trivial_solution(params: Parameters) -> np.ndarray:
    """
    Coefficients of the trivial solution eq. (11): xi_iP(tau) = c0 + c1 tau + c2 tau**2.

    Derived, not copied: it is the polynomial particular solution of the sliding system
    eq. (8) under the unperturbed drive (u = 0).  Returns a (4, 3) array for
    [xi1, xi2, xi1', xi2'] (for the one-mass model xi1 is the drive).
    """
    return np.array(_trivial_coefficients(params))


@lru_cache(maxsize=256)
def _trivial_coefficients(params: Parameters) -> tuple:
    """``trivial_solution`` as nested tuples, computed once per parameter set (every reset)."""
    p = params.replace(u=0.0)
    direction = SLIP_BACKWARD if p.v < 0 else SLIP_FORWARD
    system = mode_system(p, direction)
    eta, eta_dot = DriveState.initial(p).coefficients(0.0, 0.0)
    Q = system.particular_outputs(eta, eta_dot)
    return tuple(tuple(Q[row, :3].tolist()) for row in (XI1, XI2, XI1_DOT, XI2_DOT))


def initial_state(params: Parameters, drive: DriveState) -> Tuple[np.ndarray, int]:
    """
    State [xi1, xi2, xi1', xi2', eta] and mode at tau = 0: the trivial solution, eqs. (11)-(13).

    Sliding with the drive if it moves (v != 0), else at rest and sticking.
    """
    if params.v != 0.0:
        xi1, xi2, xi1_dot, xi2_dot = (row[0] for row in _trivial_coefficients(params))
        x = np.array([xi1, xi2, xi1_dot, xi2_dot, 0.0])
        mode = SLIP_FORWARD if params.v > 0 else SLIP_BACKWARD
    else:
        x, mode = np.zeros(5), STICK
    if params.model == 'one_mass':
        x[XI1] = 0.0
        x[XI1_DOT] = drive.velocity(0.0)
    return x, mode


def sliding_eigenvalues(params: Parameters) -> np.ndarray:
    """Eigenvalues of the sliding system eq. (8) (or its one-mass form), sorted by frequency."""
    lam = np.linalg.eigvals(equations(params, SLIP_FORWARD).A)
    return lam[np.lexsort((lam.real, np.abs(lam.imag)))]


def fastest_frequency(params: Parameters, modes=MODES) -> float:
    """
    Largest |eigenvalue| of the model's modes (sliding eq. 8, sticking eq. 9, or Fig. 12).

    The fastest rate of the motion, in 1/tau: it sets the integrator's scan step (half a period
    of max(fastest_frequency, alpha)) and so its work per tau, which grows in proportion to it
    (``budget.work_per_tau`` gives the scan steps and phases).  Two-mass sliding and sticking
    reach sqrt((1 + sigma) / mu) for a stiff light superstructure and 2 D / mu or 2 |D - D*|
    for strong damping.
    """
    fastest = 0.0
    for mode in modes:
        A = equations(params, mode).A
        if A.size:
            fastest = max(fastest, float(np.max(np.abs(np.linalg.eigvals(A)))))
    return fastest


def natural_frequencies(params: Parameters) -> np.ndarray:
    """Natural frequencies of the free system without friction and damping (D = D* = 0)."""
    if params.model == 'one_mass':
        return np.array([1.0])
    mu, sigma = params.mu, params.sigma
    # det(K - w^2 M) = 0 with M = diag(mu, 1), K = [[1 + sigma, -1], [-1, 1]]
    w2 = np.roots([mu, -(mu + 1.0 + sigma), sigma])
    return np.sqrt(np.sort(w2.real))


def growth_rate(params: Parameters) -> float:
    """Largest real part of the sliding eigenvalues (> 0: unstable in the small)."""
    return float(np.max(sliding_eigenvalues(params).real))


def is_stable(params: Parameters) -> bool:
    """Whether the trivial solution is stable in the small."""
    return growth_rate(params) < 0.0


def critical_damping(D_star: float, params: Optional[Parameters] = None,
                     D_max: float = 10.0) -> float:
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


def stability_boundary(D_star_values, params: Optional[Parameters] = None) -> np.ndarray:
    """Curve D_crit(D*) where the trivial solution loses stability."""
    return np.array([critical_damping(ds, params) for ds in D_star_values])
