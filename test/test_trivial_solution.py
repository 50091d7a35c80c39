"""The trivial solution, eqs. (11)-(13), derived from eq. (8) and checked against it."""

import math

import numpy as np
import pytest

from stickslip_ros.core import Parameters, simulate, trivial_solution


def residual_eq8(p, c, tau):
    """Return the residual of eq. (8) for quadratic xi_i(tau) under eta = v tau + a tau^2/2."""
    x1, x2 = (np.polyval(c[i, ::-1], tau) for i in (0, 1))
    d1, d2 = (np.polyval(np.polyder(c[i, ::-1]), tau) for i in (0, 1))
    dd1, dd2 = (np.polyval(np.polyder(c[i, ::-1], 2), tau) for i in (0, 1))
    eta = p.v * tau + p.a * tau ** 2 / 2
    r1 = p.mu * dd1 + 2 * p.D * d1 - 2 * p.D * d2 + (1 + p.sigma) * x1 - x2 - p.sigma * eta
    r2 = dd2 - 2 * p.D * d1 + 2 * (p.D - p.D_star) * d2 - x1 + x2 + p.rho
    return r1, r2


@pytest.mark.parametrize('law', ['I', 'II', 'III', 'IV'])
def test_trivial_solution_satisfies_eq8(law):
    p = Parameters.paper(law=law)
    c = trivial_solution(p)
    tau = np.linspace(0, 300 * math.pi, 7)
    r1, r2 = residual_eq8(p, c, tau)
    assert np.max(np.abs(r1)) < 1e-9 and np.max(np.abs(r2)) < 1e-9
    # velocities are the derivatives of the positions
    assert c[2, 0] == pytest.approx(c[0, 1]) and c[3, 0] == pytest.approx(c[1, 1])
    # xi'' = a (section 5)
    assert 2 * c[0, 2] == pytest.approx(p.a) and 2 * c[1, 2] == pytest.approx(p.a)


@pytest.mark.parametrize('law', ['I', 'II', 'III', 'IV'])
def test_eq12_velocity_offset(law):
    p = Parameters.paper(law=law)
    c = trivial_solution(p)
    expected = 2 * (1 + p.sigma) * p.D_star * p.a / p.sigma   # eq. (12)
    assert c[3, 0] - p.v == pytest.approx(expected, abs=1e-15)
    assert c[3, 1] == pytest.approx(p.a)    # same slope as the drive: constant offset


def test_paper_formula_11_for_xi1():
    # xi1P of eq. (11) agrees with the derivation; it is printed legibly in the paper.
    for law in ('I', 'II', 'III', 'IV'):
        p = Parameters.paper(law=law)
        c = trivial_solution(p)
        a, v, s, mu, Ds, rho = p.a, p.v, p.sigma, p.mu, p.D_star, p.rho
        b1 = v + 2 * Ds * a / s
        c1 = -(1 / s) * ((1 + mu) * a + rho - 2 * Ds * (v + 2 * Ds * a * (1 + s) / s))
        assert c[0, 1] == pytest.approx(b1, abs=1e-14)
        assert c[0, 0] == pytest.approx(c1, abs=1e-13)


@pytest.mark.parametrize('law', ['I', 'II', 'IV'])
def test_trivial_motion_follows_the_drive_up_to_the_stop(law):
    # Fig. 4: for laws I, II, IV the velocity is identical to the drive (Fig. 3a) up to the stop
    p = Parameters.paper(law=law)
    tau_s = p.stop_time
    run = simulate(p, tau_s - 1.0, dt=1.0)
    smp = run.samples
    offset = 2 * (1 + p.sigma) * p.D_star * p.a / p.sigma
    assert np.max(np.abs(smp.xi2_dot - smp.eta_dot - offset)) < 1e-9
    assert not run.stick_events
    assert np.all(smp.mode == 1)


def test_paper_formula_11_for_xi2():
    for law in ('I', 'II', 'III', 'IV'):
        p = Parameters.paper(law=law)
        c = trivial_solution(p)
        a, v, s, mu, Ds, rho, D = p.a, p.v, p.sigma, p.mu, p.D_star, p.rho, p.D
        c2 = -(1 + s) / s * ((1 + s + mu) * a / (1 + s) + rho
                             - 2 * Ds * (v + 2 * a * (Ds * (1 + s) / s - D * s / (1 + s))))
        assert c[1, 0] == pytest.approx(c2, abs=1e-13)
