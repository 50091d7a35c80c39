"""Parameters, friction-law presets and unit conversion (sections 2-4)."""

import math

import pytest

from stickslip_ros.core import LAWS, Parameters, PhysicalParameters, Scales


def test_presets_follow_sections_2_and_4():
    # rho = 1 for laws I and III (R_S = R_D), 0.75 otherwise; D* = 0, 0, +0.02, -0.02
    assert [(LAWS[n].rho, LAWS[n].D_star) for n in ('I', 'II', 'III', 'IV')] == [
        (1.0, 0.0), (0.75, 0.0), (1.0, 0.02), (0.75, -0.02)]
    p = Parameters.paper(law='IV')
    assert (p.rho, p.D_star) == (0.75, -0.02)


def test_naming_rho_makes_the_law_custom():
    p = Parameters.paper(law='II').replace(rho=0.5)
    assert p.law == 'custom' and p.rho == 0.5 and p.D_star == 0.0
    # Fig. 8: law IV with D* = +0.02
    q = Parameters.paper(law='IV').replace(D_star=0.02)
    assert (q.law, q.rho, q.D_star) == ('custom', 0.75, 0.02)


def test_paper_defaults():
    p = Parameters.paper()
    assert (p.mu, p.sigma, p.D, p.a, p.alpha) == (5.0, 10.0, 0.01, -0.001, 0.85)
    assert p.stop_time == pytest.approx(300 * math.pi)


@pytest.mark.parametrize('field, value, word', [
    ('rho', 1.2, 'rho'), ('mu', 0.0, 'mu'), ('sigma', -1.0, 'sigma'), ('D', math.nan, 'D'),
    ('v', math.inf, 'v'), ('a', 0.1, 'a'), ('u', -0.1, 'u'), ('alpha', -1.0, 'alpha'),
    ('law', 'V', 'law'), ('direction', 'sideways', 'direction'), ('model', 'three', 'model'),
    ('mu', 'five', 'mu')])
def test_validation_names_the_parameter(field, value, word):
    p = Parameters(**{field: value}) if field != 'rho' else Parameters(law='custom', rho=value)
    with pytest.raises(ValueError, match=word):
        p.validate()


def test_physical_round_trip():
    phys = PhysicalParameters(M=5.0, m=1.0, k=1e4, K=1e5, d=2.0, R_S=10.0, R_D=7.5, C=-4.0,
                              V=0.0942, A=-0.01, U=1e-4, Omega=85.0)
    p, scales = phys.to_dimensionless()
    assert scales.omega0 == pytest.approx(100.0)
    assert scales.X0 == pytest.approx(1e-3)
    # section 3 definitions
    assert p.mu == pytest.approx(5.0) and p.sigma == pytest.approx(10.0)
    assert p.D == pytest.approx(2.0 / (2 * 1.0 * 100.0))
    assert p.D_star == pytest.approx(-4.0 / 200.0)
    assert p.rho == pytest.approx(0.75)
    assert p.v == pytest.approx(0.0942 / (1e-3 * 100.0))
    assert p.a == pytest.approx(-0.01 / (1e-3 * 1e4))
    assert p.alpha == pytest.approx(0.85)
    back = PhysicalParameters.from_dimensionless(p, scales)
    for name in ('M', 'm', 'k', 'K', 'd', 'R_S', 'R_D', 'C', 'V', 'A', 'U', 'Omega'):
        assert getattr(back, name) == pytest.approx(getattr(phys, name), rel=1e-12), name


def test_physical_validation():
    with pytest.raises(ValueError, match='R_D'):
        PhysicalParameters(M=5, m=1, k=1, K=1, d=0, R_S=1, R_D=2, C=0, V=1,
                           A=-1).to_dimensionless()
    with pytest.raises(ValueError, match='m must'):
        Scales(m=0.0, k=1.0, R_S=1.0)


def test_scales_convert_units():
    s = Scales(m=1.0, k=1e4, R_S=10.0)
    assert s.time(100.0) == pytest.approx(1.0)
    assert s.position(2.0) == pytest.approx(2e-3)
    assert s.velocity(1.0) == pytest.approx(0.1)
    assert s.force(-0.75) == pytest.approx(-7.5)
