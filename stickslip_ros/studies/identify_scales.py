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
length (about half a period of the sliding system, eq. 8: omega0 ~ pi / duration).  After
the search the refinement, the disturbances and the intervals are ``identify``'s
(``identify.refine_segments``) on ``ScaledSegments``, the segments in SI.
"""

import math
from typing import Dict, Sequence

import numpy as np

from stickslip_ros.core import Impulse, Parameters, Stop
from stickslip_ros.studies import identify_boot as boot
from stickslip_ros.studies import identify_fit as fit
from stickslip_ros.studies import identify_model as idf
from stickslip_ros.studies import identify_segments as seg
from stickslip_ros.studies.identify_refine import refine_segments

SCALE_NAMES = ('mu', 'sigma', 'D', 'omega0', 'X0', 'R_S')
LOG = ('mu', 'sigma', 'omega0', 'X0', 'R_S')


def scaled_params(v: Dict[str, float], r_d: float, slope: float,
                  drive_si: Dict[str, float]) -> Parameters:
    """Return the dimensionless Parameters of mu, sigma, D, omega0, X0, R_S (module doc)."""
    w0, x0, r_s = v['omega0'], v['X0'], v['R_S']
    d = drive_si
    return Parameters(mu=v['mu'], sigma=v['sigma'], D=v['D'], v=d['v'] / (x0 * w0),
                      a=d['a'] / (x0 * w0 * w0), u=d['u'] / x0, alpha=d['alpha'] / w0,
                      law='custom', rho=min(r_d / r_s, 1.0), D_star=slope * x0 * w0 / r_s)


class ScaledSimulated(fit.Simulated):
    """``identify_fit.Simulated`` over SI signals, with omega0 and X0 among its parameters."""

    def __init__(self, r_d: float, slope: float, drive_si: Dict[str, float], t: np.ndarray,
                 signals: Dict[str, np.ndarray], scales: Dict[str, float], r_s: float,
                 upto: int = 0):
        super().__init__(Parameters(), SCALE_NAMES, t, signals, scales, upto)
        self.r_d, self.slope, self.drive_si, self.r_s = r_d, slope, drive_si, r_s

    def params(self, x) -> Parameters:
        """Return the dimensionless Parameters of vector x (module doc)."""
        v = {'R_S': self.r_s}
        v.update(zip(self.names, (math.exp(a) if n in LOG else float(a)
                                  for n, a in zip(self.names, x))))
        return scaled_params(v, self.r_d, self.slope, self.drive_si)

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


class ScaledSegments(seg.Segments):
    """
    ``identify_segments.Segments`` over SI signals, omega0, X0, R_S among the shared names.

    The samples' times are seconds (the model's tau = omega0 t), the segments' unknowns F0,
    w, delta in newtons, m/s and m, and the disturbances found in the data (tau in seconds,
    an impulse's kick in m/s) are converted to the model's units with the scales of z.
    """

    LOG = LOG

    def __init__(self, r_d, slope, drive_si, first, *args, **kwargs):
        super().__init__(Parameters(), SCALE_NAMES, *args, **kwargs)
        self.r_d, self.slope, self.drive_si, self.first_scales = r_d, slope, drive_si, first

    def _scales(self, z):
        return math.exp(z[3]), math.exp(z[4]), math.exp(z[5])

    def params(self, theta) -> Parameters:
        """Return the dimensionless Parameters of the shared part of z."""
        v = {n: math.exp(a) if n in LOG else float(a) for n, a in zip(self.names, theta)}
        return scaled_params(v, self.r_d, self.slope, self.drive_si)

    def model_tau(self, z) -> np.ndarray:
        """Return the samples' tau = omega0 t."""
        return self.tau * self._scales(z)[0]

    def timed(self, p, z) -> list:
        """Return the disturbances found (SI) in the model's units."""
        w0, x0, _ = self._scales(z)
        out = []
        for d in self.disturbances:
            if isinstance(d, Impulse):
                d = Impulse(tau=d.tau * w0, d_xi1_dot=d.d_xi1_dot / (x0 * w0),
                            d_xi2_dot=d.d_xi2_dot / (x0 * w0))
            elif isinstance(d, Stop):
                d = Stop(tau=d.tau * w0)
            else:
                raise ValueError(f'a {d.kind} disturbance in SI is not converted')
            out.append((d.tau, d))
        return out

    def to_model(self, z, nuisance) -> tuple:
        """Return (F0, w, delta) in units of R_S, X0 omega0 and X0."""
        w0, x0, r_s = self._scales(z)
        f0, w, delta = nuisance
        return f0 / r_s, w / (x0 * w0), delta / x0

    def from_model(self, z, nuisance) -> tuple:
        """Return (F0, w, delta) in N, m/s and m."""
        w0, x0, r_s = self._scales(z)
        f0, w, delta = nuisance
        return f0 * r_s, w * x0 * w0, delta * x0

    def stuck_model(self, z, j: int) -> float:
        """Return segment j's stuck position in units of X0."""
        return self.stuck[j] / self._scales(z)[1]

    def to_signals(self, z, out: dict) -> dict:
        """Return the run's arrays in SI."""
        w0, x0, r_s = self._scales(z)
        factor = {'xi2_dot': x0 * w0, 'xi2': x0, 'contact_force': r_s}
        return {name: values * factor[name] for name, values in out.items()}

    def x_scale(self) -> np.ndarray:
        """Return the least squares' scales of z (``Segments.x_scale``'s, in SI)."""
        f = self.first_scales
        nuisance = [0.01 * f['R_S'], 0.1 * f['X0'] * f['omega0'], 0.01 * f['X0']]
        return np.concatenate([[0.1, 0.1, 0.01, 0.1, 0.1, 0.1],
                               np.tile(nuisance, self.count - 1)])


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
                      window_cycles, resamples, refine='segments', refits=40,
                      find_disturbances=True):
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
    found = []
    segments = seg.signals_of(s) if refine == 'segments' else None
    if segments is not None:
        # the search's window by least squares, then segment by segment (identify's step 3)
        result = least_squares(sim.residual, start, x_scale=x_scale, diff_step=1e-7,
                               xtol=1e-10, ftol=1e-10, gtol=1e-10, bounds=limits, max_nfev=60)
        evaluations += result.nfev
        unit = {'xi2_dot': first['X0'] * first['omega0'], 'xi2': first['X0'],
                'contact_force': first['R_S']}
        noise = {name: seg.noise_level(values / unit[name]) * unit[name]
                 for name, values in segments.items()}
        cut = ScaledSegments(r_d, slope, drive_si, first, t, segments, noise, phases,
                             s['contact_force'])

        def changes(drive_b, law_b):
            r_b, slope_b = law_b or (r_d, slope)
            return {'drive_si': drive_b, 'r_d': r_b, 'slope': slope_b}

        refeatured = boot.Refeatured(t, s['drive_velocity'], drive_si, changes, slips,
                                     velocity, s['contact_force'],
                                     offset=lambda drive, z, tau: fit.drive_position(tau, drive))
        z, estimates, found, n = refine_segments(cut, result.x, refits, rng, workers,
                                                 scheduler, refeatured, find_disturbances)
        evaluations += n
        start = z[:len(SCALE_NAMES)]
        w0, x0 = math.exp(start[3]), math.exp(start[4])
        for record in found:        # found in seconds and m/s: in tau and X0 omega0
            record['tau'] *= w0
            record['tau_interval'] = tuple(w0 * v for v in record['tau_interval'])
            for name in ('d_xi2_dot', 'low', 'high'):
                if name in record:
                    record[name] /= x0 * w0
    else:
        start, estimates, n = _whole_run(sim, start, ends, window, x_scale, limits,
                                         len(compared), t.size)
        evaluations += n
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
    if segments is not None:
        samples, compared = cut.run(z), segments
    else:
        samples = sim.run(start, t.size)
        samples = None if samples is None else vars(samples)
    rms = {}
    if samples is not None:
        for name, values in compared.items():
            rms[name] = float(np.sqrt(np.mean((samples[name] - values) ** 2)))
    k_spring = r_s / x0
    drive = {'v': params.v, 'a': params.a, 'u': params.u, 'alpha': params.alpha}
    result = idf.Identification(estimates, law_name, drive, {}, rms, params, None, measurement,
                                len(phases), evaluations, disturbances=found)
    result.scales = {'m': k_spring / (w0 * w0), 'k': k_spring, 'R_S': r_s}
    return result


def _whole_run(sim, start, ends, window, x_scale, limits, parts, size):
    """Fit the whole run from tau = 0 over a window that doubles; Wald intervals."""
    from scipy.optimize import least_squares
    stages = []
    k = window
    while k < len(ends) - 1:
        stages.append(k)
        k = 2 * k + 1
    result = None
    evaluations = 0
    for k in stages + [None]:
        sim.upto = ends[k] + 1 if k is not None else size
        result = least_squares(sim.residual, start, x_scale=x_scale, diff_step=1e-7,
                               xtol=1e-12, ftol=1e-12, gtol=1e-12, bounds=limits)
        evaluations += result.nfev
        start = result.x
    r = result.fun
    s2 = float(r @ r) / max(r.size - len(start), 1) * fit.correlation_factor(r, parts)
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
    return start, estimates, evaluations
