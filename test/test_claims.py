"""
Table 1 of the report: the statements of sections 4-8, checked against numbers computed here.

The report's rows come from ``stickslip_ros.studies.evidence`` and ``claims``; each test below
computes the row's number another way (eq. (8) written out as a state matrix, a run of the core
set up by hand, the paper's own formulas) and checks the row's text and verdict against it.
"""

import math
import re

import numpy as np
import pytest

from stickslip_ros.core import Parameters, Perturbation, simulate, Stop
from stickslip_ros.studies.claims import build_claims, tally
from stickslip_ros.studies.evidence import EVIDENCE
from stickslip_ros.studies.outcome import classify
from stickslip_ros.studies.runs import run_scenario
from stickslip_ros.studies.scenarios import list_scenarios, load_scenario

PI = math.pi
MU, SIGMA = 5.0, 10.0


@pytest.fixture(scope='module')
def claims():
    """Every row of table 1, from the evidence and the outcomes of the shipped scenarios."""
    evidence = {name: fn() for name, fn in EVIDENCE.items()}
    outcomes, checks = {}, {}
    for path in list_scenarios():
        result = run_scenario(load_scenario(path), samples=False, audit_energy=False)
        outcomes.update({(result.scenario.name, r.case.key, r.law): r.stats
                         for r in result.runs})
        checks.update({result.scenario.name: c for c in result.group_checks})
    return {c.key: c for c in build_claims(evidence, outcomes, checks)}


def sliding_matrix(D=0.01, D_star=0.0):
    """Eq. (8) as x' = A x + b eta with x = (xi1, xi2, xi1', xi2')."""
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-(1 + SIGMA) / MU, 1 / MU, -2 * D / MU, 2 * D / MU],
                  [1, -1, 2 * D, -2 * (D - D_star)]], dtype=float)
    b = np.array([0, 0, SIGMA / MU, 0], dtype=float)
    return A, b


def numbers(text):
    return [float(x) for x in re.findall(r'-?\d+\.?\d*(?:e-?\d+)?', text)]


def stats_of(params, tau_end, window_start, **kwargs):
    run = simulate(params, tau_end, dt=0.0, audit_energy=False, **kwargs)
    return classify(run.events, params, window_start, 0.05)


def test_every_row_has_a_verdict_and_the_paper_order(claims):
    rows = list(claims.values())
    assert [c.section for c in rows] == sorted(c.section for c in rows)
    assert tally(rows)['reproduced'] + tally(rows)['differs'] + \
        tally(rows)['not checkable'] == len(rows) >= 30
    for c in rows:
        assert c.statement and c.paper and c.ours
        if c.verdict == 'differs':
            assert len(c.why) > 40, c.key


def test_natural_frequencies(claims):
    w = np.sort(np.sqrt(np.linalg.eigvals(np.diag([1 / MU, 1.0])
                                          @ np.array([[1 + SIGMA, -1], [-1, 1]])).real))
    c = claims['natural_frequency']
    assert f'{w[0]:.4f}' in c.ours and f'{w[1]:.4f}' in c.ours and c.verdict == 'reproduced'


def test_alpha_085_is_near_resonance(claims):
    A, b = sliding_matrix()
    alpha, u = 0.85, 0.1
    x = np.linalg.solve(1j * alpha * np.eye(4) - A, b * u)
    ratio = abs(x[3]) / (u * alpha)     # |xi2' amplitude| / |eta' amplitude|
    # measured: Fig. 9's law I sliding well before its first stick
    p = Parameters.paper(law='I', u=u, v=2.4 * PI)
    start = 2000 * PI
    s = simulate(p, start + 30 * PI, dt=0.01, t_out_start=start, audit_energy=False).samples
    ripple = 0.5 * np.ptp(s.xi2_dot - (p.v + p.a * s.tau))
    assert ripple / (u * alpha) == pytest.approx(ratio, rel=2e-3)
    c = claims['resonance']
    assert f'by {ratio:.2f}' in c.ours and c.verdict == 'differs' and ratio > 9


def test_eq12_offset_of_law_IV(claims):
    offset = 2 * (1 + SIGMA) * -0.02 * -0.001 / SIGMA
    assert 'IV: 4.4e-05' in claims['eq12'].ours and offset == pytest.approx(4.4e-5)
    assert claims['eq12'].verdict == 'reproduced'


def test_law_III_growth_rate(claims):
    A, _ = sliding_matrix(D_star=0.02)
    rate = max(np.linalg.eigvals(A).real)
    assert f'{rate:+.5f}' in claims['law3_growth'].ours
    assert claims['law3_growth'].verdict == 'reproduced'


def test_fig5_the_jump_at_the_stop_is_a(claims):
    p = Parameters.paper(law='II')
    ts = p.stop_time
    run = simulate(p, ts + 30.0, dt=0.01, t_out_start=ts - 2.0, audit_energy=False)
    active = run.samples.contact_force[run.samples.tau < ts - 0.01][-1]
    (rest,) = [e for e in run.events if e.kind == 'stick']
    assert rest.snapshot.contact_force - active == pytest.approx(-p.a, abs=1e-9)
    c = claims['fig5_jump']
    assert f'II: {active:.4f} -> {rest.snapshot.contact_force:.4f}' in c.ours
    assert c.verdict == 'differs' and '|a| = 0.001' in c.why


def test_fig6_the_stop_forces_a_stick_except_for_law_I(claims):
    c = claims['forced_stick']
    eta0 = 0.15 * PI
    for law in ('I', 'II', 'III', 'IV'):
        p = Parameters.paper(law=law)
        xi2_dot = eta0 + 2 * (1 + SIGMA) * p.D_star * p.a / SIGMA        # eq. (12)
        needed = -p.rho - p.a - 2 * (p.D - p.D_star) * xi2_dot           # eqs. (8), (10)
        sticks = needed > -1.0
        assert f'{law}: {needed:.4f} ({"sticks" if sticks else "no stick"})' in c.ours
        run = simulate(p, 300 * PI, dt=0.0, disturbances=[Stop(drive_velocity=eta0)],
                       audit_energy=False)
        forced = [e for e in run.events if e.kind == 'stick' and e.info.get('cause') == 'stop']
        assert bool(forced) == sticks == (law != 'I'), law
    assert c.verdict == 'differs'
    # the scenario's note says so too (law III sticks: it was said not to)
    note = load_scenario('fig06_sudden_stop').note
    assert '-0.9896 and sticks' in note and 'law I (rho = 1, D* = 0) needs -1.0084' in note


def test_law_II_stick_slip_ends_at_the_reported_eta0(claims):
    c = claims['eta0_law2']
    threshold = float(re.search(r"last stick-slip at eta0' = ([\d.]+) pi", c.ours).group(1))
    p = Parameters.paper(law='II')
    below, above = (Stop(drive_velocity=(threshold + d) * PI) for d in (-0.003, 0.003))
    low = stats_of(p, p.stop_time, 0.0, disturbances=[below])
    high = stats_of(p, p.stop_time, 0.0, disturbances=[above])
    assert (low.outcome, high.outcome) == ('stick_slip', 'sliding')
    assert c.verdict == 'reproduced'


def test_coulomb_stick_slips_after_a_slow_stop_too(claims):
    p = Parameters.paper(law='I')
    s = stats_of(p, p.stop_time, 0.0, disturbances=[Stop(drive_velocity=0.06 * PI)])
    assert s.n_cycles > 0
    c = claims['low_velocity']
    assert c.verdict == 'differs' and '0.06' in c.ours and 'homogeneous' in c.why


def _fig9(law='I', **changes):
    return Parameters.paper(law=law, u=0.1, v=2.4 * PI).replace(**changes)


@pytest.mark.parametrize('key, name, value', [('deceleration', 'a', -0.002),
                                              ('amplitude', 'u', 0.05)])
def test_section8_trend_rows_hold_the_counts_of_direct_runs(claims, key, name, value):
    changes = {name: value} if name == 'u' else {'a': value, 'v': -value * 2400 * PI}
    p = _fig9(**changes)
    s = stats_of(p, p.stop_time, p.stop_time - 300 * PI)
    text = claims[key].ours
    values = numbers(text.split(':')[0])
    counts = numbers(text.split(':')[1].split('(')[0])
    assert counts[values.index(value)] == s.n_stick
    assert claims[key].verdict == 'reproduced'


def test_alpha_trend_peaks_at_the_natural_frequencies(claims):
    A, b = sliding_matrix()
    alphas = np.linspace(0.5, 2.0, 3001)
    gain = [abs(np.linalg.solve(1j * w * np.eye(4) - A, b)[3]) for w in alphas]
    peaks = [alphas[i] for i in range(1, len(alphas) - 1)
             if gain[i] > gain[i - 1] and gain[i] > gain[i + 1]]
    c = claims['frequency']
    listed = numbers(c.ours.split('alpha =')[1].split(';')[0])
    for w in peaks:
        assert min(abs(w - x) for x in listed) <= 0.1, (w, listed)
    # far from both, the region is small: at alpha = 0.6 the first cycle comes late
    s = stats_of(_fig9(alpha=0.6), 2400 * PI, 2100 * PI)
    assert -s.cycle_onset < 0.5 * 300 * PI and c.verdict == 'reproduced'


def test_start_of_motion_row(claims):
    p = _fig9(v=2.5 * PI)
    s = stats_of(p, p.stop_time, p.stop_time - 300 * PI)
    assert f'{s.n_stick} ({s.n_cycles}) started 100 pi earlier' in claims['start_of_motion'].ours


def test_damping_rows(claims):
    assert claims['damping_element'].ours == '2(D - D*) = -0.02'
    assert claims['damping_element'].verdict == 'differs'
    # the boundary, bisected here on eq. (8)'s own matrix

    def rate(D):
        return max(np.linalg.eigvals(sliding_matrix(D, 0.02)[0]).real)
    lo, hi = 0.01, 0.05
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rate(mid) > 0 else (lo, mid)
    assert claims['transition'].ours == f'{lo:.5f} (eigenvalues)'
    # the undisturbed law III keeps stick-slipping a little below the reported D, not above
    c = claims['damping_sweep']
    end = float(re.search(r'D = ([\d.]+) \(kick 1e-04\)', c.ours).group(1))
    kick = Perturbation(size=1e-4, seed=0)
    for D, outcome in ((end - 0.0005, 'stick_slip'), (end + 0.0005, 'sliding')):
        p = Parameters.paper(law='III', D=D)
        assert stats_of(p, p.stop_time, 0.0, perturbation=kick).outcome == outcome
    assert end < lo and c.verdict == 'differs'
