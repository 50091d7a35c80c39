"""
The numbers behind the report's statements of sections 4-8 (``stickslip_ros.studies.claims``).

Each entry of :data:`EVIDENCE` is a function without arguments that runs what one group of
statements needs (eigenvalues, a few short runs, or a small sweep) and returns plain numbers
in a dict, so that ``stickslip figures`` can compute them in worker processes next to the
figures.  The figure runs themselves give the outcomes; nothing here reads them.
"""

import dataclasses
import math
from typing import Callable, Dict

import numpy as np

from stickslip_ros.core import (critical_damping, growth_rate, natural_frequencies, Parameters,
                                Perturbation, run_features, simulate)
from stickslip_ros.studies.outcome import stick_stats
from stickslip_ros.studies.scenarios import load_scenario
from stickslip_ros.studies.stability_study import velocity_amplification
from stickslip_ros.studies.sweep_exec import run_sweep

PI = math.pi
ETA0_SCAN = tuple(x * PI for x in (0.02, 0.04, 0.06, 0.08, 0.1, 0.15, 0.2, 0.25))
A_VALUES = (-0.0005, -0.001, -0.002, -0.004)
U_VALUES = (0.025, 0.05, 0.1, 0.15, 0.2)
ALPHA_VALUES = (0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.2, 1.3, 1.4, 1.45, 1.5,
                1.55, 1.6, 1.7, 1.8)
KICKS = (1e-4, 1e-2)
TREND_LAW = 'I'     # the permanent-disturbance trends of section 8, on Coulomb's law


def _case(name, key=''):
    scenario = load_scenario(name)
    return scenario, next(c for c in scenario.cases if c.key == key)


def setup() -> dict:
    """Return the set-up numbers of sections 5 and 7 as the scenario files hold them."""
    out = {}
    for name in ('fig04_05_undisturbed', 'fig07_law_iv_low_velocity',
                 'fig08_law_iv_positive_slope', 'fig09_10_permanent'):
        scenario = load_scenario(name)
        case = scenario.paper_cases[0]
        p = case.parameters(scenario.laws[0])
        out[name] = {'v': p.v, 'a': p.a, 'u': p.u, 'tau_stop': p.stop_time,
                     'window': list(case.window), 'output_start': case.output_start,
                     'disturbance': (case.disturbance.time(p) - p.stop_time
                                     if case.disturbance is not None else None)}
    return out


def stability() -> dict:
    """Eigenvalue numbers of sections 4, 5 and 8."""
    w = natural_frequencies(Parameters())
    rates = {law: growth_rate(Parameters.paper(law=law)) for law in ('I', 'II', 'III', 'IV')}
    damping = (0.001, 0.005, 0.01, 0.02, 0.03, 0.05, 0.1)
    by_damping = {law: [growth_rate(Parameters.paper(law=law, D=D)) for D in damping]
                  for law in ('I', 'II', 'III', 'IV')}
    p3 = Parameters.paper(law='III')
    return {'natural_frequencies': [float(x) for x in w], 'growth_rates': rates,
            'damping_values': list(damping), 'growth_by_damping': by_damping,
            'critical_damping': critical_damping(0.02),
            'growth_at_003': growth_rate(Parameters.paper(law='III', D=0.03)),
            'damping_element': 2.0 * (p3.D - p3.D_star)}


def resonance() -> dict:
    """Section 4's alpha = 0.85: forced response of sliding, predicted and measured (Fig. 9)."""
    _, case = _case('fig09_10_permanent')
    p = case.parameters(TREND_LAW)
    start = 2000 * PI             # sliding still: stick-slip begins some 255 pi before the stop
    run = simulate(p, start + 20 * PI, dt=0.02, t_out_start=start, audit_energy=False)
    s = run.samples
    mean_drive = p.v + p.a * s.tau                  # eq. (12): xi2P' = eta' for law I
    ripple = 0.5 * float(np.ptp(s.xi2_dot - mean_drive))
    return {'alpha': p.alpha, 'u': p.u, 'drive_ripple': p.u * p.alpha,
            'xi2_ripple': ripple, 'measured_ratio': ripple / (p.u * p.alpha),
            'predicted_ratio': velocity_amplification(p),
            'sticks_in_span': sum(e.kind == 'stick' for e in run.events),
            'stop_displacement': p.v ** 2 / (2.0 * abs(p.a))}


def undisturbed() -> dict:
    """Figs. 4 and 5: eq. (12), the contact force at the stop, law III's exponential growth."""
    _, case = _case('fig04_05_undisturbed')
    out = {}
    for law in ('I', 'II', 'IV'):
        p = case.parameters(law)
        ts = p.stop_time
        slide = simulate(p, ts, dt=1.0, audit_energy=False).samples
        before = slide.tau < ts - 1.0
        offset = slide.xi2_dot[before] - slide.eta_dot[before]
        near = simulate(p, ts + 60.0, dt=0.01, t_out_start=ts - 5.0, audit_energy=False)
        (rest,) = [e for e in near.events if e.kind == 'stick']
        s = near.samples
        active = s.contact_force[s.tau < ts - 1e-6][-1]
        after = s.contact_force[s.tau > rest.tau]
        out[law] = {'offset_mean': float(np.mean(offset)), 'offset_spread': float(np.ptp(offset)),
                    'offset_eq12': 2 * (1 + p.sigma) * p.D_star * p.a / p.sigma,
                    'active_force': float(active), 'passive_force': rest.snapshot.contact_force,
                    'rest_after_stop': rest.tau - ts, 'after_min': float(after.min()),
                    'after_max': float(after.max()), 'rho': p.rho, 'a': p.a}
    p = case.parameters('III')
    run = simulate(p, p.stop_time, dt=0.25, perturbation=case.perturbation_for('III'),
                   audit_energy=False)
    first = next(e.tau for e in run.events if e.kind == 'stick')
    s = run.samples
    sliding = (s.tau < first - 20.0) & (s.tau > 50.0)
    deviation = np.abs(s.xi2_dot - (s.eta_dot + 2 * (1 + p.sigma) * p.D_star * p.a / p.sigma))
    period = 2 * PI / natural_frequencies(p)[0]
    edges = np.arange(s.tau[sliding][0], s.tau[sliding][-1], period)
    peaks = [(lo + 0.5 * period, deviation[(s.tau >= lo) & (s.tau < lo + period)].max())
             for lo in edges[:-1]]
    tau, env = np.array(peaks).T
    out['III'] = {'fitted_growth': float(np.polyfit(tau, np.log(env), 1)[0]),
                  'eigen_growth': growth_rate(p), 'first_stick': first - p.stop_time,
                  'kick': case.perturbation_for('III').size}
    return out


def sudden_stop() -> dict:
    """Fig. 6: the passive force the stop needs per law, and whether a forced stick follows."""
    _, case = _case('fig06_sudden_stop')
    out = {}
    for law in ('I', 'II', 'III', 'IV'):
        p = case.parameters(law)
        run = simulate(p, case.disturbance.time(p) + 1.0, dt=0.0, audit_energy=False,
                       disturbances=[case.disturbance])
        hit = next(e for e in run.events if e.kind == 'disturbance')
        x = hit.snapshot
        forced = any(e.kind == 'stick' and e.info.get('cause') == 'stop' for e in run.events)
        out[law] = {'needed_force': x.xi2 - x.xi1 - 2 * p.D * x.xi1_dot,
                    'formula': -p.rho - p.a - 2 * (p.D - p.D_star) * x.xi2_dot,
                    'xi2_dot_before': x.xi2_dot, 'forced_stick': forced}
    return out


def eta0_scan() -> dict:
    """Section 6: stick-slip cycles after xi2' := 0 at eta0' for every law (Fig. 6 setup)."""
    scenario, case = _case('fig06_sudden_stop')
    cycles = {}
    for law in ('I', 'II', 'III', 'IV'):
        sweep = run_sweep(scenario, law, ('eta0',), (np.array(ETA0_SCAN),), case=case)
        cycles[law] = [int(c) for c in sweep.n_cycles]
    # where law II's stick-slip ends: bisect between the last grid value with cycles and the
    # first one without
    lo = max(v for v, c in zip(ETA0_SCAN, cycles['II']) if c > 0)
    hi = min(v for v, c in zip(ETA0_SCAN, cycles['II']) if c == 0 and v > lo)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        sweep = run_sweep(scenario, 'II', ('eta0',), (np.array([mid]),), case=case)
        lo, hi = (mid, hi) if sweep.n_cycles[0] > 0 else (lo, mid)
    return {'eta0': list(ETA0_SCAN), 'cycles': cycles, 'law2_threshold': 0.5 * (lo + hi)}


def _trend(name, values, **base):
    scenario, case = _case('fig09_10_permanent')
    if base:
        case = dataclasses.replace(case, base=case.base.replace(**base))
    sweep = run_sweep(scenario, TREND_LAW, (name,), (np.array(values),), case=case)
    return {'values': list(values), 'n_stick': [int(x) for x in sweep.n_stick],
            'n_cycles': [int(x) for x in sweep.n_cycles],
            'cycle_onset': [float(x) for x in sweep.cycle_onset],
            'a': case.base.a, 'window': case.window[1] - case.window[0] - 60.0}


def deceleration_trend() -> dict:
    """Section 8: stick phases against a (the time to the stop kept, Fig. 9 setup)."""
    return _trend('a', A_VALUES)


def amplitude_trend() -> dict:
    """Section 8: stick phases against u (Fig. 9 setup)."""
    return _trend('u', U_VALUES)


def frequency_trend() -> dict:
    """Section 8: the stick-slip region against alpha (Fig. 9 setup), and |H(alpha)|."""
    out = _trend('alpha', ALPHA_VALUES)
    p = _case('fig09_10_permanent')[1].parameters(TREND_LAW)
    out['amplification'] = [velocity_amplification(p, x) for x in ALPHA_VALUES]
    out['natural_frequencies'] = [float(x) for x in natural_frequencies(p)]
    return out


def start_of_motion() -> dict:
    """Section 8: the drive started 100 pi earlier gives the same stick phases (Fig. 9)."""
    scenario, case = _case('fig09_10_permanent')
    out = {}
    for label, v in (('paper', case.base.v), ('earlier', case.base.v + 0.1 * PI)):
        p = case.parameters(TREND_LAW).replace(v=v)
        s = stick_stats(run_features(p, p.stop_time), p, p.stop_time - 300 * PI,
                        scenario.terminal_fraction)
        out[label] = {'v': v, 'n_stick': s.n_stick, 'n_cycles': s.n_cycles}
    return out


def passive_after_stop() -> dict:
    """Section 8 (Fig. 12): the passive force after the stop, one mass against two."""
    out = {}
    for name in ('fig12_one_mass', 'fig09_10_permanent'):
        _, case = _case(name)
        p = case.parameters('I')
        run = simulate(p, case.tau_end, dt=0.5, t_out_start=p.stop_time, audit_energy=False)
        last = max(e.tau for e in run.events)
        s = run.samples
        after = s.tau > last
        out[p.model] = {'spread': float(np.ptp(s.contact_force[after])),
                        'samples': int(after.sum()), 'last_event': last - p.stop_time}
    return out


def damping_caveat() -> dict:
    """Section 8: the D where undisturbed law III stops stick-slipping, per kick size."""
    _, case = _case('fig04_05_undisturbed')
    base = case.parameters('III')
    out = {'critical_damping': critical_damping(base.D_star), 'ends': []}
    for size in KICKS:
        kick = Perturbation(size=size, seed=case.perturbation.seed)

        def stick_slips(D):
            p = base.replace(D=D)
            features = run_features(p, p.stop_time, perturbation=kick)
            return stick_stats(features, p, case.window[0], 0.05).outcome == 'stick_slip'
        lo, hi = 0.002, out['critical_damping']
        end = math.nan
        if stick_slips(lo):
            for _ in range(10):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if stick_slips(mid) else (lo, mid)
            end = 0.5 * (lo + hi)
        out['ends'].append((size, end))
    return out


EVIDENCE: Dict[str, Callable[[], dict]] = {
    'setup': setup, 'stability': stability, 'resonance': resonance, 'undisturbed': undisturbed,
    'sudden_stop': sudden_stop, 'eta0_scan': eta0_scan,
    'deceleration_trend': deceleration_trend, 'amplitude_trend': amplitude_trend,
    'frequency_trend': frequency_trend, 'start_of_motion': start_of_motion,
    'passive_after_stop': passive_after_stop, 'damping_caveat': damping_caveat,
}
# The slow ones first, so that a pool of workers finishes them together.
ORDER = ('frequency_trend', 'eta0_scan', 'damping_caveat', 'amplitude_trend',
         'deceleration_trend', 'passive_after_stop', 'undisturbed', 'start_of_motion',
         'resonance', 'sudden_stop', 'stability', 'setup')


def gather(name: str) -> dict:
    """Compute one entry of EVIDENCE (a top-level function, so that a pool can call it)."""
    return EVIDENCE[name]()


__all__ = ['ALPHA_VALUES', 'A_VALUES', 'ETA0_SCAN', 'EVIDENCE', 'gather', 'KICKS', 'ORDER',
           'TREND_LAW', 'U_VALUES']
