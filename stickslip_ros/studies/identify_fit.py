"""
The estimators of ``stickslip identify``, on dimensionless signals (section 3's scaling).

In the order the identification uses them:

* ``stick_phases``: the samples where m sticks (xi2' = 0 within the noise), as runs;
* ``slip_law``: rho and D* from the slip force against xi2' (eq. 10: F = -rho + 2 D* xi2'
  while sliding), by least squares over the slip samples, with a bootstrap over the slip
  phases (resampled whole, with replacement) for their intervals (t, from its spread);
* ``drive_fit``: v, a, u, alpha from the drive velocity eta' = v + a tau + u alpha cos(alpha
  tau) (eq. 7), the frequency from the spectrum's peak, then least squares;
* ``stick_dynamics``: first values of mu, sigma, D from the contact force while sticking: eq.
  (9) makes M alone oscillate (frequency sqrt((1 + sigma)/mu), decay D/mu), and F obeys
  mu F'' + 2 D F' + (1 + sigma) F + sigma (eta + 2 D eta') = const in a stick phase; twice
  integrated over each phase, that is linear in mu, D, sigma, D sigma and two constants per
  phase (no derivative of a measured signal is taken);
* ``Simulated``: the residual of a parameter set's exact run (``core.run_features`` from the
  trivial solution, sampled at the measured taus) against the measured signals, for the
  global search and the least-squares refinement.
"""

import math
from typing import Dict, Optional, Sequence

import numpy as np

from stickslip_ros.core import IntegrationError, Parameters, run_features

# The global search's box for the mechanical group (the paper's mu = 5, sigma = 10, D = 0.01
# well inside).
SEARCH_BOUNDS = {'mu': (0.5, 50.0), 'sigma': (0.5, 50.0), 'D': (0.0, 0.1)}

# Which signals a residual compares, and the scale each is divided by.
SIMULATED_SIGNALS = ('xi2_dot', 'xi2', 'contact_force')


def stick_phases(tau: np.ndarray, xi2_dot: np.ndarray, threshold: float,
                 shortest: int = 3) -> list:
    """Return (first, last) sample indices of each run of |xi2'| <= threshold."""
    still = np.abs(xi2_dot) <= threshold
    edges = np.flatnonzero(np.diff(np.concatenate(([0], still.astype(np.int8), [0]))))
    runs = edges.reshape(-1, 2)
    return [(int(a), int(b) - 1) for a, b in runs if b - a >= shortest]


def velocity_threshold(xi2_dot: np.ndarray, drive_velocity: Optional[np.ndarray]) -> float:
    """Return the |xi2'| below which m sticks: 2 % of the velocity scale, 5x the noise."""
    scale = np.median(np.abs(drive_velocity)) if drive_velocity is not None else \
        np.percentile(np.abs(xi2_dot), 90)
    d2 = np.diff(xi2_dot, 2)
    noise = 1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0)
    return max(0.02 * scale, 5.0 * noise, 1e-12)


def slip_samples(xi2_dot: np.ndarray, phases: list, threshold: float, margin: int = 2):
    """Return the slip samples clear of every stick phase by ``margin``, by slip phase."""
    n = xi2_dot.size
    near = np.zeros(n, dtype=bool)
    for a, b in phases:
        near[max(0, a - margin):min(n, b + margin + 1)] = True
    slipping = (xi2_dot > threshold) & ~near
    edges = np.flatnonzero(np.diff(np.concatenate(([0], slipping.astype(np.int8), [0]))))
    return [np.arange(a, b) for a, b in edges.reshape(-1, 2) if b - a >= 3]


def _line(x, y):
    A = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return coef


def slip_law(xi2_dot: np.ndarray, force: np.ndarray, slips: list, rng: np.random.Generator,
             resamples: int = 400, level: float = 0.95) -> Dict[str, tuple]:
    """
    Estimate rho and D* by eq. (10) over the slip samples: (estimate, low, high, std. error).

    The bootstrap resamples the k slip phases whole; the interval is the estimate plus or
    minus the resamples' standard deviation times t(k - 1) and sqrt(k / (k - 1)), as the
    segments' (``identify_boot``): a session of ten cycles has about ten slip phases, too
    few for a percentile interval of the level (it covers about 90 % with ten).
    """
    from scipy.stats import t as student_t
    idx = np.concatenate(slips)
    c0, c1 = _line(xi2_dot[idx], force[idx])
    rho, d_star = -c0, 0.5 * c1
    k = len(slips)
    boots = np.empty((resamples, 2))
    for i in range(resamples):
        pick = np.concatenate([slips[j] for j in rng.integers(0, k, k)])
        b0, b1 = _line(xi2_dot[pick], force[pick])
        boots[i] = (-b0, 0.5 * b1)
    se = boots.std(axis=0, ddof=1)
    factor = float(student_t.ppf(0.5 + 0.5 * level, k - 1)) * math.sqrt(k / (k - 1)) \
        if k > 1 else math.inf
    lo, hi = np.array([rho, d_star]) - factor * se, np.array([rho, d_star]) + factor * se
    return {'rho': (rho, lo[0], hi[0], se[0]), 'D_star': (d_star, lo[1], hi[1], se[1])}


def slip_line(xi2_dot: np.ndarray, force: np.ndarray, rows: np.ndarray) -> tuple:
    """Return (rho, D*) of eq. (10)'s line F = -rho + 2 D* xi2' over the samples ``rows``."""
    c0, c1 = _line(xi2_dot[rows], force[rows])
    return float(-c0), float(0.5 * c1)


def drive_rows(tau: np.ndarray, drive_velocity: np.ndarray) -> np.ndarray:
    """Return the samples eq. (7) is fitted over: the drive running, before it stops."""
    running = np.flatnonzero(np.abs(drive_velocity) > 0.05 * np.max(np.abs(drive_velocity)))
    v0, a0 = _line(tau[running], drive_velocity[running])
    if a0 < 0.0:        # the drive stops at tau_s = -v/a (eq. 7): only the samples before it
        dt = tau[running[1]] - tau[running[0]] if running.size > 1 else 0.0
        running = running[tau[running] < -v0 / a0 - 2.0 * dt]
    return running


def _drive_least_squares(t, w, x0):
    """Return the drive dict of eq. (7) fitted to (t, w) by least squares from x0."""
    from scipy.optimize import least_squares

    def residual(x):
        v, a, c, alpha = x
        return v + a * t + c * np.cos(alpha * t) - w

    fit = least_squares(residual, x0, x_scale='jac')
    v, a, c, alpha = fit.x
    c = abs(c)      # u alpha cos: a negative amplitude is the same wave shifted; keep u >= 0
    u = c / alpha if alpha > 0 else 0.0
    return {'v': float(v), 'a': float(min(a, 0.0)), 'u': float(u), 'alpha': float(alpha)}


def drive_fit(tau: np.ndarray, drive_velocity: np.ndarray) -> Dict[str, float]:
    """v, a, u, alpha of eq. (7) from the drive velocity while the drive runs."""
    rows = drive_rows(tau, drive_velocity)
    t, w = tau[rows], drive_velocity[rows]
    v0, a0 = _line(t, w)
    rest = w - (v0 + a0 * t)
    if t.size >= 16 and np.std(rest) > 1e-9 * max(1.0, abs(v0)):
        grid = np.linspace(t[0], t[-1], t.size)
        spectrum = np.abs(np.fft.rfft(np.interp(grid, t, rest)))
        freqs = 2 * math.pi * np.fft.rfftfreq(grid.size, grid[1] - grid[0])
        peak = int(np.argmax(spectrum[1:])) + 1
        alpha0 = float(freqs[peak])
        return _drive_least_squares(t, w, [v0, a0, float(np.sqrt(2.0) * np.std(rest)),
                                           alpha0])
    return {'v': float(v0), 'a': float(min(a0, 0.0)), 'u': 0.0, 'alpha': 0.0}


def drive_refit(tau: np.ndarray, drive_velocity: np.ndarray, drive: Dict[str, float],
                rows: np.ndarray) -> Dict[str, float]:
    """Return eq. (7) refitted from ``drive`` over the samples ``rows`` (repeats count)."""
    t, w = tau[rows], drive_velocity[rows]
    if drive['alpha'] > 0.0 and drive['u'] > 0.0:
        return _drive_least_squares(t, w, [drive['v'], drive['a'],
                                           drive['u'] * drive['alpha'], drive['alpha']])
    v, a = _line(t, w)
    return {'v': float(v), 'a': float(min(a, 0.0)), 'u': 0.0, 'alpha': 0.0}


def drive_position(tau, drive):
    """Return eta of eq. (7) before the drive stops."""
    return drive['v'] * tau + 0.5 * drive['a'] * tau ** 2 + drive['u'] * np.sin(
        drive['alpha'] * tau)


def _integrals(t, f):
    """First and second running integrals of f over t from t[0] (trapezoids)."""
    i1 = np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))))
    i2 = np.concatenate(([0.0], np.cumsum(0.5 * (i1[1:] + i1[:-1]) * np.diff(t))))
    return i1, i2


def stick_dynamics(tau, force, xi2, phases, drive) -> Optional[Dict[str, float]]:
    """
    First values of mu, sigma, D from the stick phases' contact force (eq. 9; module doc).

    The constant of a phase is sigma (xi2* + c): xi2* its measured position, c one offset of
    the drive's frame.  None where the phases are too few or too short to separate them.
    """
    usable = [(a, b) for a, b in phases if b - a >= 8]
    if len(usable) < 2:
        return None
    k = len(usable)
    rows = sum(b - a for a, b in usable)
    A = np.zeros((rows, 4 + k))
    y = np.zeros(rows)
    r = 0
    for p, (a, b) in enumerate(usable):
        t = tau[a:b + 1]
        s = t - t[0]
        f = force[a:b + 1]
        eta = drive_position(t, drive)
        i1f, i2f = _integrals(t, f)
        i1e, i2e = _integrals(t, eta)
        n = s.size - 1
        sl = slice(r, r + n)
        stuck = float(np.mean(xi2[a:b + 1]))
        A[sl, 0] = (f - f[0])[1:]
        A[sl, 1] = 2 * (i1f - f[0] * s)[1:]
        A[sl, 2] = (i2f + i2e - 0.5 * stuck * s * s)[1:]
        A[sl, 3] = -0.5 * s[1:] ** 2
        A[sl, 4 + p] = -s[1:]
        y[sl] = -i2f[1:]
        r += n
    A, y = A[:r], y[:r]
    norms = np.linalg.norm(A, axis=0)
    norms[norms == 0] = 1.0
    coef, *_ = np.linalg.lstsq(A / norms, y, rcond=None)
    coef /= norms
    mu, D, sigma = coef[0], coef[1], coef[2]
    if not (mu > 0 and sigma > 0 and math.isfinite(D)):
        return None
    return {'mu': float(mu), 'sigma': float(sigma), 'D': float(max(D, 0.0))}


def correlation_factor(residual: np.ndarray, parts: int, lags: int = 30) -> float:
    """
    Return the variance factor of correlated residuals: 1 + 2 sum (1 - k/L) r_k (Bartlett).

    ``residual`` is ``parts`` signals' residuals end to end; the factor is their mean.  White
    residuals give 1; a slowly varying misfit (noise through the fitted drive, quantization)
    gives more, and so a wider interval.
    """
    factors = []
    for r in np.split(residual, parts):
        r = r - r.mean()
        var = float(r @ r)
        if var == 0.0 or r.size <= 2 * lags:
            factors.append(1.0)
            continue
        total = 1.0
        for k in range(1, lags):
            total += 2.0 * (1.0 - k / lags) * float(r[k:] @ r[:-k]) / var
        factors.append(max(total, 1.0))
    return float(np.mean(factors))


def is_noise(residual: np.ndarray, parts: int) -> bool:
    """
    Whether a residual looks like measurement noise rather than a misfit.

    A misfit (a cycle out of phase) is slow: neighbouring samples' residuals agree (lag-one
    autocorrelation near 1).  Noise is nearly white; an exact fit leaves rounding.
    """
    for r in np.split(residual, parts):
        rms = math.sqrt(float(r @ r) / r.size)
        if rms < 1e-7:
            continue
        r = r - r.mean()
        if float(r[1:] @ r[:-1]) / float(r @ r) > 0.5:
            return False
    return True


class Simulated:
    """
    The residual of a parameter set against the measured signals (picklable, for workers).

    ``base``: the Parameters fixed by the features (law, drive); ``names``: the parameters
    varied, in the order of a vector ``x`` (mu and sigma as their logarithms); ``signals``:
    measured arrays by name (``SIMULATED_SIGNALS``), each divided by its scale;
    ``upto``: how many samples the residual covers (the refinement grows it);
    ``disturbances``: core Disturbances with a tau the run applies (the session's events).
    """

    def __init__(self, base: Parameters, names: Sequence[str], tau: np.ndarray,
                 signals: Dict[str, np.ndarray], scales: Dict[str, float], upto: int = 0,
                 disturbances: Sequence = ()):
        self.base = base
        self.disturbances = tuple(disturbances)
        self.names = tuple(names)
        self.tau = tau
        self.signals = signals
        self.scales = scales
        self.upto = upto or tau.size

    def params(self, x) -> Parameters:
        """Return the Parameters of vector x."""
        changes = {}
        for name, value in zip(self.names, x):
            changes[name] = math.exp(value) if name in ('mu', 'sigma') else float(value)
        return self.base.replace(**changes)

    def vector(self, values: Dict[str, float]) -> np.ndarray:
        """Return the vector x of a dict of parameter values."""
        return np.array([math.log(values[n]) if n in ('mu', 'sigma') else values[n]
                         for n in self.names])

    def run(self, x, upto=None):
        """Return the samples of the run of x at the measured taus (None: it cannot run)."""
        upto = upto or self.upto
        tau = self.tau[:upto]
        try:
            p = self.params(x).validate()
            end = float(tau[-1])
            within = [d for d in self.disturbances if d.time(p) <= end]   # the window's
            return run_features(p, end, disturbances=within, sample_at=tau,
                                max_phases=200_000).samples
        except (IntegrationError, ValueError):
            return None

    def residual(self, x) -> np.ndarray:
        """Measured minus simulated, every signal over its scale, concatenated."""
        n = self.upto
        samples = self.run(x, n)
        parts = []
        for name, measured in self.signals.items():
            if samples is None:
                parts.append(np.full(n, 1e3))
                continue
            parts.append((getattr(samples, name) - measured[:n]) / self.scales[name])
        return np.concatenate(parts)

    def __call__(self, x) -> float:
        """Return the sum of squares of the residual (the global search's objective)."""
        r = self.residual(x)
        return float(r @ r)
