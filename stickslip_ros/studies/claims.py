"""
Every statement of sections 4-8 that has a number or a trend, checked: the report's table 1.

A :class:`Claim` quotes the statement, gives the paper's value and ours, and a verdict:
``reproduced``, ``differs`` (with the physics of why) or ``not checkable`` (no measure is
stated).  ``build_claims`` reads the numbers of ``stickslip_ros.studies.evidence`` and the
outcomes of the figure runs (``(scenario, case, law) -> StickStats``); it computes nothing
itself, so the same numbers can be checked by a test from independent runs.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Tuple

from stickslip_ros.studies.evidence import TREND_LAW
from stickslip_ros.studies.outcome import StickStats

PI = math.pi
VERDICTS = ('reproduced', 'differs', 'not checkable')
Outcomes = Dict[Tuple[str, str, str], StickStats]


@dataclass(frozen=True)
class Claim:
    """One statement of the paper and what the exact integrator makes of it."""

    key: str
    section: str
    figure: str
    statement: str      # the paper's words (quoted or closely paraphrased)
    paper: str          # the paper's value or trend
    ours: str
    verdict: str        # one of VERDICTS
    why: str = ''       # the physics of a difference, or how it was checked


def _pi(x: float, digits: int = 4) -> str:
    return '0' if x == 0 else f'{x / PI:.{digits}g} pi'


def _list(values, fmt='{}') -> str:
    return ', '.join(fmt.format(v) for v in values)


def _verdict(ok: bool) -> str:
    return 'reproduced' if ok else 'differs'


def _section4(ev, out):
    w = ev['stability']['natural_frequencies']
    r = ev['resonance']
    return [
        Claim('natural_frequency', '4', '', 'The lowest natural frequency of the free '
              'mechanical system without friction is 0.92.', '0.92',
              f'{w[0]:.4f} (the second: {w[1]:.4f})', _verdict(round(w[0], 2) == 0.92),
              'eigenfrequencies of eq. (8) with D = D* = 0, mu = 5, sigma = 10'),
        Claim('resonance', '4', '9, 10', 'alpha = 0.85 is sufficiently far away from the '
              'lowest natural frequency 0.92. Therefore, resonance effects can be excluded.',
              'no resonance effect',
              f"sliding amplifies the drive's velocity ripple (u alpha = {r['drive_ripple']:g}) "
              f"by {r['predicted_ratio']:.2f} (eq. (8) at alpha = {r['alpha']:g}); measured in "
              f"the Fig. 9 run before its first stick: xi2' ripple {r['xi2_ripple']:.3f}, "
              f"{r['measured_ratio']:.2f} times the drive's", _verdict(r['predicted_ratio'] < 2.0),
              f'0.85 lies only 8 % below the resonance at {w[0]:.3f}, and with D = 0.01 the '
              'flank of the resonance peak is still high. The ripple is what starts section '
              "7's stick-slip: the first stick comes when the falling mean drive velocity "
              f"meets the xi2' ripple ({r['xi2_ripple']:.2f}; see the deceleration row)."),
        Claim('disturbance_small', '4', '3', 'The amplitude u = 0.1 of the permanent '
              'disturbances is considerably smaller than the maximum displacement eta(-v/a).',
              'u << eta(-v/a)',
              f"eta(-v/a) = v^2 / (2|a|) = {r['stop_displacement']:.0f} for v = 2.4 pi",
              _verdict(r['u'] < 1e-3 * r['stop_displacement'])),
    ]


def _section5(ev, out):
    st, und, setup = ev['stability'], ev['undisturbed'], ev['setup']['fig04_05_undisturbed']
    rates = st['growth_rates']
    fig4 = {law: out[('fig04_05_undisturbed', '', law)] for law in ('I', 'II', 'III', 'IV')}
    offsets = {law: und[law]['offset_mean'] for law in ('I', 'II', 'IV')}
    eq12 = {law: und[law]['offset_eq12'] for law in ('I', 'II', 'IV')}
    iii = und['III']
    jumps = {law: und[law]['passive_force'] - und[law]['active_force'] for law in ('I', 'II')}
    return [
        Claim('time_range', '5', '4-8', 'The interesting time range before the stop of the '
              'drive is chosen to be 300 pi. Because of a = -0.001 this gives v = 0.3 pi.',
              'tau_s = 300 pi, v = 0.3 pi',
              f"tau_s = -v/a = {_pi(setup['tau_stop'])} with v = {_pi(setup['v'])}, "
              f"a = {setup['a']:g}; plots from {_pi(setup['window'][0])}",
              _verdict(abs(setup['tau_stop'] - 300 * PI) < 1e-9 and setup['window'][0] == 0)),
        Claim('eq12', '5', '4', 'The velocity of the friction device and the drive differ by '
              'the constant 2(1 + sigma) D* a / sigma, eq. (12), which becomes zero for laws '
              '(I) and (II).', '0 (I, II); 4.4e-5 (IV)',
              "mean xi2' - eta' before the stop: " + _list(
                  (f'{law}: {v:.3g}' for law, v in offsets.items())),
              _verdict(all(abs(offsets[k] - eq12[k]) < 1e-9 for k in offsets)),
              'sampled every unit of tau over the sliding of the undisturbed runs'),
        Claim('stable_I_II_IV', '5', '4', 'The trivial solution is stable in the small for '
              'the laws (I), (II) and (IV). The velocity is identical to the drive.',
              'stable; no stick before the stop',
              'growth rates ' + _list(f'{law}: {rates[law]:+.5f}' for law in ('I', 'II', 'IV'))
              + '; stick phases before the stop: ' + _list(
                  f'{law}: {fig4[law].n_stick}' for law in ('I', 'II', 'IV')),
              _verdict(all(rates[k] < 0 and fig4[k].n_stick == 0 for k in ('I', 'II', 'IV')))),
        Claim('law3_growth', '5', '4', 'Law (III): the trivial solution is unstable. '
              'Displacement and velocity of the frictional device grow exponentially.',
              'exponential growth',
              f"growth rate {iii['eigen_growth']:+.5f} per unit tau (eigenvalues); the "
              f"envelope of xi2' - xi2P' in the run grows at {iii['fitted_growth']:+.5f}",
              _verdict(iii['eigen_growth'] > 0 and abs(iii['fitted_growth']
                                                       / iii['eigen_growth'] - 1) < 0.05),
              f'the exact integrator has no numerical noise; the growth starts from a seeded '
              f"kick of size {iii['kick']:g}"),
        Claim('law3_stick_slip', '5', '4', 'When the velocity becomes zero, stick-slip is '
              'initiated.', 'stick-slip (law III)',
              f"{fig4['III'].outcome}: {fig4['III'].n_cycles} cycles from "
              f"{_pi(-fig4['III'].tau_first, 2)} before the stop",
              _verdict(fig4['III'].outcome == 'stick_slip')),
        Claim('fig5_sliding', '5', '5', 'Except for law III the contact forces clearly '
              'exhibit the state "sliding" up to the stop of the drive.', 'F = -rho until '
              'the stop', 'no stick phase before the stop for laws I, II, IV; F = -rho + 2 D* '
              "xi2' throughout", _verdict(all(fig4[k].n_stick == 0 for k in ('I', 'II', 'IV')))),
        Claim('fig5_jump', '5', '5', 'At this point, they change from active to passive with '
              'a jump (Fig. 5).', 'a visible jump of F at the stop',
              'F jumps by |a| only: ' + _list(
                  f"{law}: {und[law]['active_force']:.4f} -> {und[law]['passive_force']:.4f}"
                  for law in ('I', 'II', 'IV'))
              + f'; then the vibration of M moves it within '
                f"[{und['II']['after_min']:.4f}, {und['II']['after_max']:.4f}] (law II)",
              _verdict(min(abs(j) for j in jumps.values()) > 0.01),
              "Sliding decelerated with the drive, m carries the inertia term xi2'' = a, so "
              "in eq. (8) the spring and damper terms xi2 - xi1 - 2D xi1' balance -rho - a. "
              "m comes to rest with the drive (xi1' = xi2' = 0 at tau_s, eq. 12), and the "
              "passive force of eq. (10), xi2* - xi1 - 2D xi1', takes exactly that value: the "
              'step is |a| = 0.001, 0.1 % of the plot scale. '
              "A visible jump would need xi1, xi1' or eta to change suddenly at tau_s, and "
              "eq. (7)'s drive reaches zero velocity continuously."),
    ]


def _section6(ev, out):
    f6 = {law: out[('fig06_sudden_stop', '', law)] for law in ('I', 'II', 'III', 'IV')}
    stop, scan = ev['sudden_stop'], ev['eta0_scan']
    setup = ev['setup']
    f7, f8 = out[('fig07_law_iv_low_velocity', '', 'IV')], \
        out[('fig08_law_iv_positive_slope', '', 'custom')]
    lag7 = f7.cycle_onset - setup['fig07_law_iv_low_velocity']['disturbance']
    lag8 = f8.cycle_onset - setup['fig08_law_iv_positive_slope']['disturbance']
    span7 = -setup['fig07_law_iv_low_velocity']['disturbance']
    span8 = -setup['fig08_law_iv_positive_slope']['disturbance']
    cycles = scan['cycles']
    low = [v for v in scan['eta0'] if v <= 0.1 * PI + 1e-12]
    coulomb = [v for v, c in zip(scan['eta0'], cycles['I']) if c > 0]
    others_low = all(any(c > 0 for v, c in zip(scan['eta0'], cycles[law]) if v in low)
                     for law in ('II', 'III', 'IV'))
    ii = cycles['II']
    ii_vanishes = any(c > 0 for c in ii) and ii[-1] == 0 and ii[-2] == 0
    return [
        Claim('fig6_outcomes', '6', '6', 'Unstationary stick-slip is induced for laws (II) and '
              '(III). Both the other cases show permanent sliding with damped vibrations.',
              'II, III stick-slip; I, IV sliding',
              _list(f'{law}: {s.outcome} ({s.n_cycles} cycles)' for law, s in f6.items()),
              _verdict([s.outcome for s in f6.values()]
                       == ['sliding', 'stick_slip', 'stick_slip', 'sliding'])),
        Claim('forced_stick', '6', '6', "xi2' is set equal to zero when the drive reaches "
              "eta0'. A first stick phase is initiated.", 'a stick phase for every law',
              "passive force the stop needs, -rho - a - 2(D - D*) xi2': " + _list(
                  f"{law}: {stop[law]['needed_force']:.4f} "
                  f"({'sticks' if stop[law]['forced_stick'] else 'no stick'})"
                  for law in stop), _verdict(all(s['forced_stick'] for s in stop.values())),
              "A stick needs the passive force inside +-1 (eq. 9). For Coulomb's law rho = 1 "
              "leaves no margin: the damper term 2 D xi2' = 0.0094 takes the force past -1, "
              'and m breaks away at once (no stick phase, law I only). Law III has rho = 1 '
              'too, but D* = 0.02 > D turns the term round, to -0.9896, and it sticks.'),
        Claim('fig7', '6', '7', "A smaller velocity eta0' = 0.08 pi also creates stick-slip "
              'for law (IV).', 'stick-slip', f'{f7.outcome}: {f7.n_cycles} cycles',
              _verdict(f7.outcome == 'stick_slip')),
        Claim('eta0_law2', '6', '6', "If eta0' is enlarged, stick-slip also vanishes for law "
              '(II).', "none above some eta0'",
              f"law II cycles at eta0' = {_list((v / PI for v in scan['eta0']), '{:g}')} pi: "
              f"{_list(ii)}; the last stick-slip at eta0' = "
              f"{_pi(scan['law2_threshold'])}", _verdict(ii_vanishes),
              'the threshold by bisection between the grid values'),
        Claim('low_velocity', '6', '6, 11', "Except Coulomb's law (case I), stick-slip can be "
              'induced in all other cases by finite disturbances, if the velocity of the '
              'drive is sufficiently low.', 'II, III, IV yes; I never',
              "cycles for eta0' <= 0.1 pi: " + _list(
                  f'{law}: ' + '/'.join(str(c) for v, c in zip(scan['eta0'], cycles[law])
                                        if v in low) for law in ('I', 'II', 'III', 'IV'))
              + (f"; law I too, at eta0' = {_list((v / PI for v in coulomb), '{:g}')} pi"
                 if coulomb else ''), _verdict(others_low and not coulomb),
              'After the sudden stop of m the damped vibration of law I (decay rate 0.0055 '
              'per unit tau) '
              'has not died out when the falling drive velocity drops below its amplitude. '
              'For R_S = R_D no force scale is left in the disturbed motion: it is homogeneous '
              "in (eta0', a) at fixed eta0'/|a|, and Fig. 11 (a = -0.01, eta0' = 0.5 pi) is "
              "exactly a = -0.001, eta0' = 0.05 pi with velocities and F + 1 ten times larger "
              "(tested to 1e-9), so Coulomb's exception cannot hold at low eta0'."),
        Claim('fig8_like_fig7', '6', '7, 8', "D* = 0.02, eta0' = 0.15 pi: the stick-slip "
              'region of the motion resembles the one in Fig. 7 with D* = -0.02.',
              'similar stick-slip regions',
              f'both stick-slip from the disturbance to the stop: the first cycle '
              f'{lag7:.1f} (Fig. 7) and {lag8:.1f} (Fig. 8) units of tau after it, then one '
              'cycle per '
              f'{span7 / max(f7.n_cycles, 1):.1f} and {span8 / max(f8.n_cycles, 1):.1f} units '
              'of tau', _verdict(f8.outcome == f7.outcome == 'stick_slip'
                                 and max(lag7, lag8) < 20.0)),
        Claim('indistinguishable', '6', '6-8', 'All laws show the same properties in a '
              'phenomenological sense; it seems rather impossible to identify a distinct law '
              'by experimental means.', '-', 'no measure of "the same" is stated',
              'not checkable'),
    ]


def _section7(ev, out, checks):
    setup = ev['setup']['fig09_10_permanent']
    f9 = {law: out[('fig09_10_permanent', '', law)] for law in ('I', 'II', 'III', 'IV')}
    check = checks.get('fig09_10_permanent')
    return [
        Claim('integration_time', '7', '9, 10', 'The time of integration is increased to '
              '2400 pi; results in 0 <= tau <= 2000 pi are omitted; the plots start 300 pi '
              'before the stop.', 'stop 2400 pi, output from 2000 pi, plot from 2100 pi',
              f"stop {_pi(setup['tau_stop'])}, output from {_pi(setup['output_start'])}, plot "
              f"from {_pi(setup['window'][0])}",
              _verdict(abs(setup['tau_stop'] - 2400 * PI) < 1e-9
                       and abs(setup['window'][0] - 2100 * PI) < 1e-9)),
        Claim('same_count', '7', '9', 'The number of stick phases are approximately the same '
              'in all cases.', 'about the same', _list(
                  f'{law}: {s.n_stick}' for law, s in f9.items())
              + (f'; largest deviation {check.worst:.0%} of the mean' if check else ''),
              _verdict(check is not None and check.agrees),
              f'"approximately": within {check.tolerance:.0%} of the mean' if check else ''),
        Claim('coulomb_not_exceptional', '7', '9', "Coulomb's law is no longer an exceptional "
              'case.', 'law I stick-slips', f"law I: {f9['I'].outcome}, {f9['I'].n_cycles} "
              'cycles', _verdict(f9['I'].outcome == 'stick_slip')),
        Claim('global_shape', '7', '9', 'Even the global shape of the velocity distribution '
              'looks similar.', '-', 'stick-slip begins ' + _list(
                  f'{law}: {_pi(-s.cycle_onset, 3)}' for law, s in f9.items())
              + ' before the stop', 'not checkable', 'no measure of the shape is stated'),
    ]


def _peaks(values, region, top):
    return [v for v, r in zip(values, region) if r >= 0.98 * top]


def _section8(ev, out):
    st, caveat = ev['stability'], ev['damping_caveat']
    dec, amp, freq = ev['deceleration_trend'], ev['amplitude_trend'], ev['frequency_trend']
    start = ev['start_of_motion']
    f11 = out[('fig11_coulomb_large_deceleration', 'paper', 'I')]
    ref = out[('fig11_coulomb_large_deceleration', 'reference', 'I')]
    f12 = out[('fig12_one_mass', '', 'I')]
    f13 = {k: out[('fig13_law_iii_damped', k, 'III')] for k in 'abc'}
    f9 = [out[('fig09_10_permanent', '', k)].n_stick for k in ('I', 'II', 'III', 'IV')]
    passive = ev['passive_after_stop']
    onset_velocity = [abs(a) * -o for a, o in zip(dec['values'], dec['cycle_onset'])]
    region = [-o for o in freq['cycle_onset']]
    top = max(region)
    peaks = _peaks(freq['values'], region, top)
    near = all(any(abs(p - w) <= 0.1 for p in peaks) for w in freq['natural_frequencies'])
    ends_low = region[0] < 0.5 * top and region[-1] < 0.5 * top
    by_d = st['growth_by_damping']
    crit = st['critical_damping']
    return [
        Claim('start_of_motion', '8', '9', 'Stick-slip is not influenced by the start of the '
              'motion.', 'the same stick-slip',
              f"Fig. 9, law {TREND_LAW}: {start['paper']['n_stick']} stick phases "
              f"({start['paper']['n_cycles']} cycles) with the drive from tau = 0, "
              f"{start['earlier']['n_stick']} ({start['earlier']['n_cycles']}) started 100 pi "
              'earlier', _verdict(abs(start['paper']['n_stick']
                                      - start['earlier']['n_stick']) <= 1)),
        Claim('deceleration', '8', '9', 'Increasing the deceleration diminishes the number of '
              'stick phases and vice versa.', 'fewer stick phases for larger |a|',
              f"stick phases at a = {_list(dec['values'], '{:g}')}: {_list(dec['n_stick'])} "
              f'(law {TREND_LAW}, u = 0.1, the time to the stop kept)',
              _verdict(all(x > y for x, y in zip(dec['n_stick'], dec['n_stick'][1:]))),
              "Stick-slip begins where the mean drive velocity meets the xi2' ripple: at "
              'a drive velocity of ' + _list(onset_velocity, '{:.2f}') + ' (the first '
              'clipped by the window start); from there to the stop takes 0.8/|a|, with one '
              'stick per drive period 2 pi/alpha.'),
        Claim('fig11', '8', '11', 'A large deceleration gives rise to stick-slip after a '
              "finite disturbance even for Coulomb's law (eta0' = 0.5 pi, a = -0.01).",
              'stick-slip', f'a = -0.01: {f11.outcome} ({f11.n_cycles} cycles); the reference '
              f'run a = -0.001: {ref.outcome}', _verdict(f11.outcome == 'stick_slip')),
        Claim('amplitude', '8', '9', 'Increasing the amplitude u of the permanent disturbances '
              'increases the number of stick phases.', 'more stick phases for larger u',
              f"stick phases at u = {_list(amp['values'], '{:g}')}: {_list(amp['n_stick'])}",
              _verdict(all(x <= y for x, y in zip(amp['n_stick'], amp['n_stick'][1:]))
                       and amp['n_stick'][-1] > amp['n_stick'][0]),
              'the ripple, and with it the drive velocity where stick-slip begins, grows with '
              'u; at u >= 0.15 the whole 300 pi window stick-slips'),
        Claim('frequency', '8', '9', 'The exciting frequency alpha enlarges the stick-slip '
              'region when approaching one of the resonance frequencies of the mechanical '
              'system without friction.', 'largest near 0.92 and 1.53',
              'stick-slip region (first cycle before the stop) reaches the window start at '
              f"alpha = {_list(peaks, '{:g}')}; " + f'{_pi(region[0], 2)} at alpha = '
              f"{freq['values'][0]:g}, {_pi(region[-1], 2)} at {freq['values'][-1]:g}",
              _verdict(near and ends_low),
              'natural frequencies {:.3f} and {:.3f}; the region follows the ripple '
              'amplitude u alpha |H(alpha)| of eq. (8)'.format(*freq['natural_frequencies'])),
        Claim('one_mass', '8', '12', 'M -> 0, K -> inf: all preceding statements keep their '
              'validity in a qualitative sense.', 'stick-slip as with two masses',
              f'permanent disturbances, law I: {f12.outcome} ({f12.n_cycles} cycles)',
              _verdict(f12.outcome == 'stick_slip'), 'only the case the paper plots is run'),
        Claim('one_mass_passive', '8', '12', 'A qualitative difference lies in the fact of '
              'constant passive contact forces after the stop of the drive.',
              'constant F after the stop',
              f"spread of F after the stop: one mass {passive['one_mass']['spread']:.1e}, two "
              f"masses {passive['two_mass']['spread']:.3f}",
              _verdict(passive['one_mass']['spread'] < 1e-12
                       < passive['two_mass']['spread'])),
        Claim('damping_law3', '8', '13', 'Internal damping D mainly influences the law (III).',
              'only law III changes', 'growth rates for D = '
              f"{_list(st['damping_values'], '{:g}')}: laws I, II, IV negative throughout; law "
              f'III changes sign at D = {crit:.4f}',
              _verdict(all(r < 0 for law in ('I', 'II', 'IV') for r in by_d[law])
                       and by_d['III'][0] > 0 > by_d['III'][-1])),
        Claim('damping_element', '8', '', 'D = 0.01 and D* = 0.02 lead to a negative number '
              '2(D - D*) = -0.01.', '-0.01', f"2(D - D*) = {st['damping_element']:.2f}",
              _verdict(abs(st['damping_element'] + 0.01) < 1e-12),
              'an arithmetic slip: -0.01 is D - D*; the sign, which is what matters, agrees'),
        Claim('law3_unstable', '8', '4', 'So far, the values of both parameters give positive '
              'real parts (negative damping).', 'positive real part',
              f"largest real part {st['growth_rates']['III']:+.5f}",
              _verdict(st['growth_rates']['III'] > 0)),
        Claim('transition', '8', '13', 'This transition occurs for a constant D* = 0.02 at a '
              'value D = 0.0277.', '0.0277', f'{crit:.5f} (eigenvalues)',
              _verdict(abs(crit / 0.0277 - 1) < 0.01),
              f"{abs(crit / 0.0277 - 1):.1%} below the paper's value, which is rounded up"),
        Claim('damping_sweep', '8', '4, 13', 'The D at which the undisturbed law III stops '
              'stick-slipping (what a D sweep of Fig. 4 draws).', '0.0277, the stability '
              'boundary', 'stick-slip ends at D = ' + _list(
                  f'{end:.4f} (kick {size:.0e})' for size, end in caveat['ends']),
              _verdict(all(abs(end / crit - 1) < 0.05 for _, end in caveat['ends'])),
              'Between these D and the boundary the trivial solution is unstable, but it grows '
              "too slowly for the seeded kick to reach xi2' = 0 before the stop; a finite run "
              "depends on the disturbance's size, stability in the small does not. A D map of "
              "the undisturbed law III shows the kick's reach, not the boundary "
              '(`stickslip stability` computes that).'),
        Claim('fig13a', '8', '13', 'For D = 0.03 the trivial solution for law (III) becomes '
              'stable in the small (Fig. 13a).', 'stable, sliding',
              f"growth rate {st['growth_at_003']:+.5f}; undisturbed run {f13['a'].outcome}",
              _verdict(st['growth_at_003'] < 0 and f13['a'].outcome == 'sliding')),
        Claim('fig13bc', '8', '13', 'A sudden finite disturbance (Fig. 13b) and permanent '
              'disturbances (Fig. 13c) lead to results similar to those of all other laws.',
              'stick-slip as the other laws',
              f"13b {f13['b'].outcome} ({f13['b'].n_cycles} cycles), 13c "
              f"{f13['c'].outcome} ({f13['c'].n_stick} stick phases; Fig. 9: "
              f'{_list(f9)})',
              _verdict(f13['b'].outcome == f13['c'].outcome == 'stick_slip')),
    ]


def build_claims(evidence: dict, outcomes: Outcomes, checks: dict) -> List[Claim]:
    """Return the report's statements of sections 4-8 in the paper's order."""
    return (_section4(evidence, outcomes) + _section5(evidence, outcomes)
            + _section6(evidence, outcomes) + _section7(evidence, outcomes, checks)
            + _section8(evidence, outcomes))


def tally(claims: List[Claim]) -> Dict[str, int]:
    """Return how many claims have each verdict."""
    return {v: sum(c.verdict == v for c in claims) for v in VERDICTS}


__all__ = ['build_claims', 'Claim', 'Outcomes', 'tally', 'VERDICTS']
