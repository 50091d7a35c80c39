"""Parameters, friction-law presets, parameter ranges and unit conversion (sections 2-4)."""

import math

import pytest

from stickslip_ros.core import LAW_NAMES, LAWS, Parameters, PhysicalParameters, RANGES, Scales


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


@pytest.mark.parametrize('law', ['I', 'II', 'III', 'IV'])
@pytest.mark.parametrize('name', ['rho', 'D_star'])
def test_a_named_law_refuses_another_rho_or_slope(law, name):
    preset = getattr(LAWS[law], name)
    with pytest.raises(ValueError) as err:
        Parameters(law=law, **{name: preset + 0.125})
    text = str(err.value)
    assert f'law {law} ' in text and name in text and f'{preset!r}' in text and '\n' not in text
    assert getattr(Parameters(law=law, **{name: preset}), name) == preset    # the same: fine


def test_replace_keeps_law_rho_and_slope_consistent():
    p = Parameters.paper(law='II')
    assert p.replace(rho=0.5).law == 'custom'
    assert p.replace(rho=0.75).law == 'II'                  # unchanged value: still law II
    q = p.replace(rho=0.5).replace(law='I')                 # a preset takes its values
    assert (q.law, q.rho, q.D_star) == ('I', 1.0, 0.0)
    assert p.replace(law='III').D_star == 0.02
    assert p.replace(mu=2.0).law == 'II'
    with pytest.raises(ValueError, match='rho'):
        p.replace(law='I', rho=0.5)
    c = p.replace(law='custom')                              # custom keeps what is in force
    assert (c.law, c.rho, c.D_star) == ('custom', 0.75, 0.0)
    assert Parameters.from_dict(p.as_dict()) == p


@pytest.mark.parametrize('law', LAW_NAMES)
def test_physical_round_trip_keeps_the_laws_name(law):
    extra = {'rho': 0.6, 'D_star': 0.031} if law == 'custom' else {}
    p = Parameters(law=law, **extra)
    for scales in (Scales(m=1.0, k=1e4, R_S=10.0), Scales(m=0.3, k=7.0, R_S=0.9)):
        q, back = PhysicalParameters.from_dimensionless(p, scales).to_dimensionless()
        assert q.law == law and back == scales
        assert q.rho == pytest.approx(p.rho, rel=1e-12)
        assert q.D_star == pytest.approx(p.D_star, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize('name', sorted(RANGES))
def test_validation_enforces_the_range_table(name):
    lo, hi, meaning = RANGES[name]
    law = {'law': 'custom'} if name in ('rho', 'D_star') else {}
    for inside in (lo, hi, 0.5 * (lo + hi)):
        assert getattr(Parameters(**law, **{name: inside}).validate(), name) == inside
    for outside in (lo - max(1.0, abs(lo)), hi + max(1.0, abs(hi))):
        with pytest.raises(ValueError) as err:
            Parameters(**law, **{name: outside}).validate()
        text = str(err.value)
        assert text.startswith(name) and meaning in text and '\n' not in text


def test_the_node_ranges_are_the_table():
    # the ranges the rig adopts as the model's (issue 9)
    assert {n: (r.lo, r.hi) for n, r in RANGES.items()} == {
        'mu': (1e-6, 1e6), 'sigma': (1e-6, 1e6), 'D': (0.0, 100.0), 'v': (-1e4, 1e4),
        'a': (-1e3, 0.0), 'u': (0.0, 1e4), 'alpha': (0.0, 1e3), 'setpoint': (-1e4, 1e4),
        'rho': (0.0, 1.0), 'D_star': (-100.0, 100.0)}


def test_friction_law_gives_the_sliding_force_and_threshold():
    law = LAWS['IV']
    # eq. (1): F = -rho sgn(xi2') + 2 D* xi2'; breakaway at the static threshold R_S = 1
    assert (law.constant(1), law.constant(-1), law.slope, law.static) == (-0.75, 0.75, -0.04, 1.0)
    assert Parameters.paper(law='IV').friction_law == law
