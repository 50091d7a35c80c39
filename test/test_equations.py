"""The matrices of each model and mode against the paper's equations written out (8)-(10)."""

import numpy as np
import pytest

from stickslip_ros.core import LAWS, Parameters
from stickslip_ros.core.equations import (CONTACT_FORCE, equations, ETA, ETA_DOT, N_OUT,
                                          SLIP_BACKWARD, SLIP_FORWARD, STICK, XI1, XI1_DOT, XI2,
                                          XI2_DOT)

P = Parameters(law='custom', mu=3.0, sigma=7.0, D=0.04, rho=0.6, D_star=0.03)


def _apply(eq, x, eta, eta_dot, star):
    """Return (x', y) of the matrices at state x and forcing (eta, eta', xi2*)."""
    dx = eq.A @ x + eq.b_eta * eta + eq.b_eta_dot * eta_dot + eq.b_const + eq.b_star * star
    y = eq.Cx @ x + eq.d_eta * eta + eq.d_eta_dot * eta_dot + eq.d_const + eq.d_star * star
    return dx, y


def _paper(model, mode, p, x1, x2, v1, v2, eta, eta_dot, star):
    """Return the right-hand sides and outputs as the paper writes them: [x'], [y]."""
    mu, sigma, D, Ds, rho = p.mu, p.sigma, p.D, p.D_star, p.rho
    if model == 'two_mass' and mode != STICK:
        F = -rho * mode + 2 * Ds * v2                                        # eq. (1)
        a1 = (sigma * (eta - x1) - (x1 - x2) - 2 * D * (v1 - v2)) / mu       # eq. (8)
        a2 = (x1 - x2) + 2 * D * (v1 - v2) + F
        return [v1, v2, a1, a2], [x1, x2, v1, v2, F, eta, eta_dot]
    if model == 'two_mass':
        a1 = (sigma * (eta - x1) - (x1 - star) - 2 * D * v1) / mu            # eq. (9)
        F = -(x1 - star) - 2 * D * v1                                        # eq. (10)
        return [v1, a1], [x1, star, v1, 0.0, F, eta, eta_dot]
    if mode != STICK:                                # Fig. 12: xi1 = eta
        F = -rho * mode + 2 * Ds * v2
        a2 = (eta - x2) + 2 * D * (eta_dot - v2) + F
        return [v2, a2], [eta, x2, eta_dot, v2, F, eta, eta_dot]
    F = -(eta - star) - 2 * D * eta_dot
    return [], [eta, star, eta_dot, 0.0, F, eta, eta_dot]


@pytest.mark.parametrize('model', ['two_mass', 'one_mass'])
@pytest.mark.parametrize('mode', [SLIP_FORWARD, STICK, SLIP_BACKWARD])
def test_matrices_are_the_papers_equations(model, mode):
    p = P.replace(model=model)
    eq = equations(p, mode)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x1, x2, v1, v2, eta, eta_dot, star = rng.normal(0.0, 2.0, 7)
        if model == 'one_mass':
            x1, v1 = eta, eta_dot
        if mode == STICK:
            x2, v2 = star, 0.0
        full = {XI1: x1, XI2: x2, XI1_DOT: v1, XI2_DOT: v2}
        x = np.array([full[row] for row in eq.state_rows])
        dx, y = _apply(eq, x, eta, eta_dot, star)
        want_dx, want_y = _paper(model, mode, p, x1, x2, v1, v2, eta, eta_dot, star)
        np.testing.assert_allclose(dx, want_dx, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(y, want_y, rtol=1e-13, atol=1e-13)
    sizes = {('two_mass', True): 4, ('two_mass', False): 2, ('one_mass', True): 2,
             ('one_mass', False): 0}
    assert eq.n == sizes[model, mode != STICK] and eq.Cx.shape == (N_OUT, eq.n)


def test_the_friction_law_enters_only_the_sliding_force():
    # eq. (1): laws differ only in rho and D*; the sticking matrices do not see them
    base = Parameters.paper(law='I')
    for name in ('II', 'III', 'IV'):
        other = Parameters.paper(law=name)
        stick_a, stick_b = equations(base, STICK), equations(other, STICK)
        assert all(np.array_equal(u, v) for u, v in zip(stick_a[:-1], stick_b[:-1]))
        slide = equations(other, SLIP_FORWARD)
        assert slide.d_const[CONTACT_FORCE] == -LAWS[name].rho
        assert slide.Cx[CONTACT_FORCE, 3] == 2 * LAWS[name].D_star
        assert slide.d_eta[ETA] == slide.d_eta_dot[ETA_DOT] == 1.0


def test_mode_must_be_known():
    with pytest.raises(ValueError, match='mode'):
        equations(P, 2)
