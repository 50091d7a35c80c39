"""
From a measured session to the paper's model: ``stickslip identify``.

A session (an MCAP the rig recorded, or a CSV of time and any of x2, x2', the contact force
and the drive velocity, in declared units) is made dimensionless with the scales m, k, R_S
(section 3: X0 = R_S/k, omega0 = sqrt(k/m)); without them ``identify_scales`` estimates
them with the rest.  It is identified in three steps suited to non-smooth dynamics
(``identify_fit`` has the estimators):

1. the event features: the stick phases (xi2' = 0), the slip force against xi2' (eq. 10:
   rho, D*), the drive (eq. 7: v, a, u, alpha), the stick phases' force (eq. 9: first values
   of mu, sigma, D);
2. a global search (``scipy.optimize.differential_evolution``) of mu, sigma, D over the first
   stick-slip cycles, its candidate runs on ``workers`` local processes or a Dask cluster;
3. a least-squares refinement segment by segment (``identify_segments``; the whole run from
   tau = 0 over a window that doubles where a segment cannot start), then the disturbances
   no event says (``identify_disturb``); those the session's events say are applied
   (``Measurement.disturbances``).

Every estimate has a 95 % interval: rho and D* by a bootstrap over the slip phases, mu, sigma
and D by a bootstrap over the segments with the drive refitted on each resample
(``identify_boot``; linearised, Wald, on the whole run's path).  The law's class is the
preset I-IV whose rho and D* lie within the estimates' intervals (at least 1 % of rho and
0.002 of D*), else custom.  What the signals given cannot determine is reported with the
reason.  ``IdentifyError`` refuses a session with a one-line reason.
"""

import math
from types import SimpleNamespace
from typing import Dict, Optional

import numpy as np

from stickslip_ros.core import Parameters
from stickslip_ros.studies import identify_boot as boot
from stickslip_ros.studies import identify_fit as fit
from stickslip_ros.studies import identify_segments as seg
from stickslip_ros.studies.identify_model import (CandidateMapper, Estimate, Identification,
                                                  IdentifyError, law_class, LEVEL, Measurement,
                                                  MIN_SAMPLES, MIN_STICKS, SIGNALS)
from stickslip_ros.studies.identify_refine import refine_segments

SEARCH_BOUNDS = fit.SEARCH_BOUNDS


def dimensionless(t, values: Dict[str, Optional[np.ndarray]], scales: Optional[dict],
                  units: str, source: str = '') -> Measurement:
    """Return the Measurement of SI (``units='si'``, scales needed) or dimensionless values."""
    t = np.asarray(t, dtype=float)
    if units == 'dimensionless':
        return Measurement(t, {k: None if v is None else np.asarray(v, float)
                               for k, v in values.items()}, scales, source)
    if units != 'si':
        raise IdentifyError(f'units {units!r} not known (si or dimensionless)')
    if not scales or any(scales.get(k) is None for k in ('m', 'k', 'R_S')):
        # X0 and omega0 are estimated with the model (identify_scales)
        return Measurement(t, {k: None if v is None else np.asarray(v, float)
                               for k, v in values.items()}, None, source, unscaled=True)
    m, k, r_s = scales['m'], scales['k'], scales['R_S']
    x0, omega0 = r_s / k, math.sqrt(k / m)
    factor = {'x2': 1 / x0, 'x2_dot': 1 / (x0 * omega0), 'contact_force': 1 / r_s,
              'drive_velocity': 1 / (x0 * omega0)}
    out = {name: None if values.get(name) is None else np.asarray(values[name], float) * f
           for name, f in factor.items()}
    return Measurement(t * omega0, out, dict(scales), source)


def _check(measurement: Measurement) -> None:
    tau = measurement.tau
    given = [name for name in SIGNALS if measurement.has(name)]
    if not given:
        raise IdentifyError('no signal to identify from (give x2, x2_dot, contact_force or '
                            'drive_velocity)')
    if tau.size < MIN_SAMPLES:
        raise IdentifyError(f'too few samples: {tau.size} (at least {MIN_SAMPLES})')
    if np.any(np.diff(tau) <= 0) or not np.all(np.isfinite(tau)):
        raise IdentifyError('the time stamps are not strictly increasing and finite')
    for name in given:
        if measurement.signals[name].shape != tau.shape:
            raise IdentifyError(f'{name} has {measurement.signals[name].size} samples, the '
                                f'time {tau.size}')
        if not np.all(np.isfinite(measurement.signals[name])):
            raise IdentifyError(f'{name} has values that are not finite')


def _velocity(measurement: Measurement) -> Optional[np.ndarray]:
    s = measurement.signals
    if s.get('x2_dot') is not None:
        return s['x2_dot']
    if s.get('x2') is not None:
        return np.gradient(s['x2'], measurement.tau)
    return None


def identify(measurement: Measurement, seed: int = 0, workers=1, scheduler: Optional[str] = None,
             search: str = 'always', popsize: int = 8, maxiter: int = 20,
             window_cycles: int = 3, resamples: int = 400,
             refine: str = 'segments', refits: int = 40,
             find_disturbances: bool = True) -> Identification:
    """
    Identify the model's parameters from ``measurement`` (module doc); IdentifyError refuses.

    ``search``: 'always' runs the global search; 'auto' only where the refinement from the
    features' first values leaves a misfit (``identify_fit.is_noise``); 'never' skips it.
    ``workers``: processes for its candidate runs (or ``scheduler``, a Dask
    address); ``window_cycles``: the stick-slip cycles of the search's window.
    ``refine``: 'segments' fits segment by segment (``identify_segments``; it needs x2 and
    the contact force, else the whole run is fitted), 'whole' the whole run from tau = 0
    over a window that doubles.  ``refits``: the bootstrap's resamples for the intervals of
    mu, sigma, D (``identify_boot``; 0: linearised, Wald).  ``find_disturbances``: look for
    a stop or an impulse no event says (``identify_disturb``; on the segments' fit only).
    """
    _check(measurement)
    rng = np.random.default_rng(seed)
    if measurement.unscaled:
        from stickslip_ros.studies.identify_scales import identify_unscaled
        return identify_unscaled(measurement, rng, workers, scheduler, search, popsize, maxiter,
                                 window_cycles, resamples, refine, refits, find_disturbances)
    tau = measurement.tau
    s = measurement.signals
    velocity = _velocity(measurement)
    force, drive_velocity = s.get('contact_force'), s.get('drive_velocity')
    undetermined = {}
    estimates = {}
    if velocity is None:
        reason = ("no velocity of m (x2 or x2_dot): the stick phases (xi2' = 0, eq. 5) and "
                  "the slip force against xi2' (eq. 10) are not seen")
        for name in ('rho', 'D_star', 'mu', 'sigma', 'D'):
            undetermined[name] = reason
        return Identification(estimates, 'undetermined', {}, undetermined,
                              measurement=measurement)
    threshold = fit.velocity_threshold(velocity, drive_velocity)
    phases = fit.stick_phases(tau, velocity, threshold)
    if not phases:
        raise IdentifyError("no stick phase in the data (xi2' never stays at 0)")
    if len(phases) < MIN_STICKS:
        raise IdentifyError(f'{len(phases)} stick phase in the data (at least {MIN_STICKS})')
    slips = fit.slip_samples(velocity, phases, threshold)
    if force is not None and len(slips) >= 2:
        law = fit.slip_law(velocity, force, slips, rng, resamples=resamples, level=LEVEL)
        for name in ('rho', 'D_star'):
            value, low, high, _ = law[name]
            estimates[name] = Estimate(value, low, high, 'bootstrap over the slip phases')
        law_name = law_class(estimates['rho'], estimates['D_star'])
    else:
        reason = ('no contact force: eq. (10) needs F while sliding' if force is None else
                  'fewer than two slip phases clear of the stick phases')
        undetermined.update(rho=reason, D_star=reason)
        law_name = 'undetermined'
    if drive_velocity is None:
        reason = ('no drive velocity: the run of eqs. (8), (9) the fit compares needs the '
                  'drive eta (eq. 7)')
        undetermined.update(mu=reason, sigma=reason, D=reason)
        return Identification(estimates, law_name, {}, undetermined, measurement=measurement,
                              sticks=len(phases))
    drive = fit.drive_fit(tau, drive_velocity)
    if law_name == 'undetermined':
        reason = 'rho and D* are undetermined: the run of the fit needs the friction law'
        undetermined.update(mu=reason, sigma=reason, D=reason)
        return Identification(estimates, law_name, drive, undetermined,
                              measurement=measurement, sticks=len(phases))
    return _dynamics(measurement, estimates, law_name, drive, phases, undetermined, rng,
                     workers, scheduler, search, popsize, maxiter, window_cycles, refine,
                     refits, find_disturbances, slips)


def _base(estimates, law_name, drive) -> Parameters:
    return _law_base(law_name, drive, (estimates['rho'].value, estimates['D_star'].value))


def _law_base(law_name, drive, law) -> Parameters:
    """Return the Parameters of the drive and the law (a preset, or custom with law's)."""
    base = Parameters(v=drive['v'], a=drive['a'], u=drive['u'], alpha=drive['alpha'])
    if law_name != 'custom':
        return base.replace(law=law_name)
    rho, d_star = law
    return base.replace(law='custom', rho=min(rho, 1.0), D_star=d_star)


def _dynamics(measurement, estimates, law_name, drive, phases, undetermined, rng, workers,
              scheduler, search, popsize, maxiter, window_cycles, refine,
              refits, find_disturbances, slips) -> Identification:
    from scipy.optimize import differential_evolution, least_squares
    tau = measurement.tau
    s = measurement.signals
    compared = {}
    scales = {}
    if s.get('x2_dot') is not None:
        compared['xi2_dot'] = s['x2_dot']
    if s.get('x2') is not None:
        compared['xi2'] = s['x2']
    if not compared:
        compared['contact_force'] = s['contact_force']
    for name, values in compared.items():
        scales[name] = float(np.std(values)) or 1.0
    base = _base(estimates, law_name, drive)
    names = ('mu', 'sigma', 'D')
    sim = fit.Simulated(base, names, tau, compared, scales,
                        disturbances=measurement.disturbances)
    ends = [b for _, b in phases]
    window = min(len(ends) - 1, window_cycles)
    sim.upto = ends[window] + 1
    first = None
    if s.get('x2') is not None:     # eq. (9)'s constant needs the stuck position xi2*
        first = fit.stick_dynamics(tau, s['contact_force'], s['x2'], phases, drive)
    starts = [sim.vector({'mu': 5.0, 'sigma': 10.0, 'D': 0.01})]
    if first is not None and all(SEARCH_BOUNDS[n][0] < first[n] < SEARCH_BOUNDS[n][1]
                                 for n in names):
        starts.append(sim.vector(first))
    evaluations = 0
    x_scale = np.array([0.1, 0.1, 0.01])
    if search != 'always':
        local = []
        for x in starts:
            result = least_squares(sim.residual, x, x_scale=x_scale, diff_step=1e-7, xtol=1e-10,
                                   ftol=1e-10, gtol=1e-10, max_nfev=60)
            evaluations += result.nfev
            local.append(result)
        found = min(local, key=lambda r: r.cost)
        starts.append(found.x)
        if search == 'never' or fit.is_noise(found.fun, len(compared)):
            search = None
    if search:
        bounds = [(math.log(SEARCH_BOUNDS[n][0]), math.log(SEARCH_BOUNDS[n][1]))
                  if n in ('mu', 'sigma') else SEARCH_BOUNDS[n] for n in names]
        with CandidateMapper(workers, scheduler) as mapper:
            result = differential_evolution(
                sim, bounds, popsize=popsize, maxiter=maxiter, tol=1e-8, seed=rng,
                init='sobol', polish=False, updating='deferred' if mapper != 1 else
                'immediate', workers=mapper,
                x0=np.clip(starts[-1], [b[0] for b in bounds], [b[1] for b in bounds]))
        evaluations += result.nfev
        starts.append(result.x)
    best = min(starts, key=sim)
    segments = seg.signals_of(s) if refine == 'segments' else None
    if segments is not None:
        noise = {name: seg.noise_level(values) for name, values in segments.items()}
        cut = seg.Segments(base, names, tau, segments, noise, phases, s['contact_force'],
                           measurement.disturbances)
        # the segments' unknowns start from the run's own state: first the search's window
        local = least_squares(sim.residual, best, x_scale=x_scale, diff_step=1e-7,
                              xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=60)
        evaluations += local.nfev
        law = (estimates['rho'].value, estimates['D_star'].value)
        custom = law_name == 'custom'

        def changes(drive_b, law_b):
            return {'base': _law_base(law_name, drive_b, law_b or law)}

        refeatured = boot.Refeatured(tau, s['drive_velocity'], drive, changes,
                                     slips if custom else None, _velocity(measurement),
                                     s['contact_force'])
        z, shared, found, n = refine_segments(cut, local.x, refits, rng, workers, scheduler,
                                              refeatured, find_disturbances)
        evaluations += n
        estimates.update(shared)
        best = z[:len(names)]
        run = cut.run(z)
        samples = None if run is None else SimpleNamespace(**run)
        rms = {} if run is None else {
            name: float(np.sqrt(np.mean((run[name] - values) ** 2)))
            for name, values in segments.items()}
    else:
        found = []
        best, result, n = _whole_run(sim, best, ends, window, x_scale, tau.size)
        evaluations += n
        estimates.update(boot.wald(names, best, result, len(compared), 'whole'))
        samples = sim.run(best, tau.size)
        rms = {}
        if samples is not None:
            for name, values in (('xi2_dot', s.get('x2_dot')), ('xi2', s.get('x2')),
                                 ('contact_force', s.get('contact_force'))):
                if values is not None:
                    rms[name] = float(np.sqrt(np.mean((getattr(samples, name) - values) ** 2)))
    params = sim.params(best)
    if samples is None:
        samples = sim.run(best, tau.size)
    return Identification(estimates, law_name, drive, undetermined, rms, params, samples,
                          measurement, len(phases), evaluations, disturbances=found)


def _whole_run(sim, best, ends, window, x_scale, size):
    """Fit by least squares over the whole run from tau = 0, the window doubling to it."""
    from scipy.optimize import least_squares
    evaluations = 0
    stages = []
    k = window
    while k < len(ends) - 1:        # the window doubles: cycles window, 2 window, ...
        stages.append(k)
        k = 2 * k + 1
    for k in stages + [None]:
        sim.upto = ends[k] + 1 if k is not None else size
        result = least_squares(sim.residual, best, x_scale=x_scale, diff_step=1e-7,
                               xtol=1e-12, ftol=1e-12, gtol=1e-12)
        evaluations += result.nfev
        best = result.x
    return best, result, evaluations


__all__ = ['dimensionless', 'Estimate', 'identify', 'Identification', 'IdentifyError',
           'law_class', 'Measurement', 'SEARCH_BOUNDS', 'SIGNALS']
