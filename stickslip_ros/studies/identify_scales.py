"""
``stickslip identify`` without the scales: X0 and omega0 estimated with the model (section 3).

SI signals whose scales m, k, R_S are not given.  R_S is the breakaway force (eq. 6: the
passive force reaches R_S where a stick ends), the largest |F| of the stick phases; F / R_S
is then the paper's F.  Eq. (10) gives rho and D*/(X0 omega0) from the slip force against
x2'.  The drive's V, A, U, Omega come from the drive velocity as they are (eq. 7 in SI).
The global search and the refinement then vary mu, sigma, D and log omega0, log X0 together:
a candidate's run is on tau = omega0 t with v = V/(X0 omega0), a = A/(X0 omega0^2),
u = U/X0, alpha = Omega/omega0, D* = (D*/(X0 omega0)) X0 omega0, and it is compared in SI
(x2' = X0 omega0 xi2', x2 = X0 xi2).  First values: X0 from the stick phases' force slope
(F' ~ -xi1' ~ -eta' while m sticks: X0 ~ R_S |w| / |dF/dt|), omega0 from the slip phases'
length (about half a period of the sliding system, eq. 8: omega0 ~ pi / duration).
"""

import math
from typing import Dict, Sequence

import numpy as np

from stickslip_ros.core import Parameters
from stickslip_ros.studies import identify_fit as fit
from stickslip_ros.studies import identify_model as idf

SCALE_NAMES = ('mu', 'sigma', 'D', 'omega0', 'X0', 'R_S')
LOG = ('mu', 'sigma', 'omega0', 'X0', 'R_S')


class ScaledSimulated(fit.Simulated):
    """``identify_fit.Simulated`` over SI signals, with omega0 and X0 among its parameters."""

    def __init__(self, r_d: float, slope: float, drive_si: Dict[str, float], t: np.ndarray,
                 signals: Dict[str, np.ndarray], scales: Dict[str, float], r_s: float,
                 upto: int = 0):
        super().__init__(Parameters(), SCALE_NAMES, t, signals, scales, upto)
        self.r_d, self.slope, self.drive_si, self.r_s = r_d, slope, drive_si, r_s

    def params(self, x) -> Parameters:
        """Return the dimensionless Parameters of vector x (module doc)."""
        v = dict(zip(self.names, (math.exp(a) if n in LOG else float(a)
                                  for n, a in zip(self.names, x))))
        w0, x0, r_s = v['omega0'], v['X0'], v.get('R_S', self.r_s)
        d = self.drive_si
        return Parameters(mu=v['mu'], sigma=v['sigma'], D=v['D'], v=d['v'] / (x0 * w0),
                          a=d['a'] / (x0 * w0 * w0), u=d['u'] / x0, alpha=d['alpha'] / w0,
                          law='custom', rho=min(self.r_d / r_s, 1.0),
                          D_star=self.slope * x0 * w0 / r_s)

    def vector(self, values: Dict[str, float]) -> np.ndarray:
        """Return the vector x of a dict of parameter values."""
        return np.array([math.log(values[n]) if n in LOG else values[n] for n in self.names])

    def run(self, x, upto=None):
        """Return the run of x at the measured times, in SI (None: it cannot run)."""
        upto = upto or self.upto
        w0, x0 = math.exp(x[3]), math.exp(x[4])
        scaled = fit.Simulated(self.params(x), (), self.tau[:upto] * w0, {}, {}, upto)
        samples = scaled.run(np.zeros(0), upto)
        if samples is None:
            return None
        return _SI(samples.xi2_dot * (x0 * w0), samples.xi2 * x0, samples.contact_force)


class _SI:
    """A run's samples in SI (the names of ``Samples``; F stays in units of R_S)."""

    def __init__(self, xi2_dot, xi2, contact_force):
        self.xi2_dot, self.xi2, self.contact_force = xi2_dot, xi2, contact_force


def first_scales(t, velocity, force_si, drive_velocity, phases, slips) -> Dict[str, float]:
    """Return R_S, and first values of X0 and omega0 (module doc)."""
    # forward breakaway at F = -R_S (eq. 6); forward_only lets the passive force pass +R_S
    r_s = max(float(np.max(-force_si[a:b + 1])) for a, b in phases)
    ratios = []
    for a, b in phases:
        if b - a >= 3:
            slope = np.gradient(force_si[a:b + 1], t[a:b + 1])
            ratios.append(np.median(np.abs(drive_velocity[a:b + 1])) * r_s
                          / max(float(np.median(np.abs(slope))), 1e-300))
    x0 = float(np.median(ratios)) if ratios else float(np.std(velocity))
    durations = [t[s[-1]] - t[s[0]] for s in slips if s.size > 2]
    omega0 = math.pi / float(np.median(durations)) if durations else 1.0
    return {'R_S': r_s, 'X0': x0, 'omega0': omega0}


def bounds(first: Dict[str, float], spread: float = 6.0) -> Sequence[tuple]:
    """Return the search's bounds: mu, sigma, D as with scales, omega0 and X0 around first."""
    bounds = fit.SEARCH_BOUNDS
    out = [(math.log(bounds['mu'][0]), math.log(bounds['mu'][1])),
           (math.log(bounds['sigma'][0]), math.log(bounds['sigma'][1])),
           bounds['D']]
    for name in ('omega0', 'X0'):
        out.append((math.log(first[name] / spread), math.log(first[name] * spread)))
    return out


def identify_unscaled(measurement, rng, workers, scheduler, search, popsize, maxiter,
                      window_cycles, resamples):
    """``identify`` of SI signals without the scales (module doc)."""
    from scipy.optimize import differential_evolution, least_squares
    t = measurement.tau
    s = measurement.signals
    velocity = s['x2_dot'] if s.get('x2_dot') is not None else np.gradient(s['x2'], t)
    missing = [n for n in ('contact_force', 'drive_velocity') if s.get(n) is None]
    if missing:
        raise idf.IdentifyError(f'without the scales m, k, R_S the fit needs '
                                f'{" and ".join(missing)} too (R_S is the breakaway force, X0 '
                                'and omega0 come from the run)')
    threshold = fit.velocity_threshold(velocity, s['drive_velocity'])
    phases = fit.stick_phases(t, velocity, threshold)
    if not phases:
        raise idf.IdentifyError("no stick phase in the data (xi2' never stays at 0)")
    if len(phases) < idf.MIN_STICKS:
        raise idf.IdentifyError(f'{len(phases)} stick phase in the data (at least '
                                f'{idf.MIN_STICKS})')
    slips = fit.slip_samples(velocity, phases, threshold)
    first = first_scales(t, velocity, s['contact_force'], s['drive_velocity'], phases, slips)
    # eq. (10) in newtons: F = -R_D + 2 C' x2' (R_D = rho R_S, C' = D* R_S / (X0 omega0))
    law = fit.slip_law(velocity, s['contact_force'], slips, rng, resamples=resamples,
                       level=idf.LEVEL)
    r_d, slope = law['rho'][0], law['D_star'][0]
    drive_si = fit.drive_fit(t, s['drive_velocity'])
    compared = {}
    if s.get('x2_dot') is not None:
        compared['xi2_dot'] = s['x2_dot']
    if s.get('x2') is not None:
        compared['xi2'] = s['x2']
    scales = {name: float(np.std(values)) or 1.0 for name, values in compared.items()}
    sim = ScaledSimulated(r_d, slope, drive_si, t, compared, scales, first['R_S'])
    sim.names = SCALE_NAMES[:5]      # the search keeps R_S at its first value
    ends = [b for _, b in phases]
    window = min(len(ends) - 1, window_cycles)
    sim.upto = ends[window] + 1
    start = sim.vector({'mu': 5.0, 'sigma': 10.0, 'D': 0.01, 'omega0': first['omega0'],
                        'X0': first['X0'], 'R_S': first['R_S']})
    box = bounds(first)
    evaluations = 0
    if search != 'never':
        with idf.CandidateMapper(workers, scheduler) as mapper:
            result = differential_evolution(
                sim, box, popsize=popsize, maxiter=maxiter, tol=1e-8, seed=rng, init='sobol',
                polish=False, updating='deferred' if mapper != 1 else 'immediate',
                workers=mapper, x0=np.clip(start, [b[0] for b in box], [b[1] for b in box]))
        evaluations += result.nfev
        start = result.x
    sim.names = SCALE_NAMES
    # rho = R_D / R_S <= 1 (section 3): R_S is at least the slip force's level R_D
    lowest = math.log(abs(r_d)) if r_d > 0 else -np.inf
    start = np.append(start, max(math.log(first['R_S']), lowest + 1e-6))
    limits = (np.array([-np.inf] * 5 + [lowest]), np.full(6, np.inf))
    x_scale = np.array([0.1, 0.1, 0.01, 0.1, 0.1, 0.01])
    stages = []
    k = window
    while k < len(ends) - 1:
        stages.append(k)
        k = 2 * k + 1
    result = None
    for k in stages + [None]:
        sim.upto = ends[k] + 1 if k is not None else t.size
        result = least_squares(sim.residual, start, x_scale=x_scale, diff_step=1e-7,
                               xtol=1e-12, ftol=1e-12, gtol=1e-12, bounds=limits)
        evaluations += result.nfev
        start = result.x
    r = result.fun
    s2 = float(r @ r) / max(r.size - len(start), 1) * fit.correlation_factor(r, len(compared))
    try:
        cov = s2 * np.linalg.inv(result.jac.T @ result.jac)
    except np.linalg.LinAlgError:
        cov = np.full((len(start), len(start)), np.inf)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, np.inf))
    estimates = {}
    for i, name in enumerate(SCALE_NAMES):
        lo, hi = start[i] - idf.Z * se[i], start[i] + idf.Z * se[i]
        lo, hi = max(lo, -700.0), min(hi, 700.0)      # an undetermined one: exp stays finite
        if name in LOG:
            estimates[name] = idf.Estimate(math.exp(start[i]), math.exp(lo), math.exp(hi),
                                           'linearised (Wald), log scale')
        else:
            estimates[name] = idf.Estimate(start[i], lo, hi, 'linearised (Wald)')
    w0, x0, r_s = (estimates[n].value for n in ('omega0', 'X0', 'R_S'))
    value, low, high, _ = law['rho']
    estimates['rho'] = idf.Estimate(value / r_s, low / r_s, high / r_s,
                                    'bootstrap over the slip phases (R_D, at the fitted R_S)')
    value, low, high, _ = law['D_star']
    f = x0 * w0 / r_s
    estimates['D_star'] = idf.Estimate(value * f, low * f, high * f,
                                       'bootstrap over the slip phases (at the fitted scales)')
    law_name = idf.law_class(estimates['rho'], estimates['D_star'])
    params = sim.params(start)
    if law_name != 'custom':
        params = params.replace(law=law_name)
    samples = sim.run(start, t.size)
    rms = {}
    if samples is not None:
        for name, values in compared.items():
            rms[name] = float(np.sqrt(np.mean((getattr(samples, name) - values) ** 2)))
    k_spring = r_s / x0
    drive = {'v': params.v, 'a': params.a, 'u': params.u, 'alpha': params.alpha}
    result = idf.Identification(estimates, law_name, drive, {}, rms, params, None, measurement,
                                len(phases), evaluations)
    result.scales = {'m': k_spring / (w0 * w0), 'k': k_spring, 'R_S': r_s}
    return result
