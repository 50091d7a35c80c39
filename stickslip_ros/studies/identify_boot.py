"""
Intervals of mu, sigma, D by a bootstrap over the segments of ``identify_segments``.

Each segment starts from the measured state, so its residuals depend on the others only
through mu, sigma, D and what the features fixed (the drive of eq. 7 and the law): the
segments are the independent units of the record, whatever the noise's correlation within
one and however non-smooth the residual is in the parameters (a switching time moves with
them).  A resample draws as many segments as there are, with replacement.  Its refit first
estimates again what the features estimated, from the drawn segments' samples alone
(``Refeatured``: the drive from their drive velocity, a custom law's rho and D* from their
slip phases), then fits the least squares of the drawn segments' residuals (a segment drawn
twice counts twice) over mu, sigma, D and the drawn segments' unknowns, from the fit's
optimum.  So the spread of the refits holds the uncertainty of the drive and the law too: a
drive velocity off by a part in 10^4 moves the stick-slip cycle enough to move mu and sigma
by more than their own noise does.  The interval is the estimate plus or minus the refits'
standard deviation times t(S - 1), the Student quantile of the level over the S segments,
and sqrt(S / (S - 1)) (a resample of S units has S - 1 units' spread: the cluster
bootstrap's small-sample correction; a session of ten cycles has about ten segments), on log
scale for mu and sigma.  A few dozen refits give the standard deviation to about
1/sqrt(2 B); a percentile interval would need hundreds.  The refits are spread over the
global search's workers, or a Dask cluster.
"""

import copy
import math
from typing import Callable, Dict, Optional, Sequence

import numpy as np
from scipy.stats import t as student_t

from stickslip_ros.studies import identify_fit as fit
from stickslip_ros.studies.identify_model import CandidateMapper, Estimate, LEVEL, Z
from stickslip_ros.studies.identify_segments import solve

METHOD = 'bootstrap over the segments ({} refits of {} segments{}; t, from their spread{})'


class Refeatured:
    """
    What the features estimated, estimated again on a resample's segments (module doc).

    ``tau``, ``drive_velocity``: the drive's samples (as ``seg.tau`` counts them) and
    ``drive`` its estimate; ``slips``: the slip phases' samples (``fit.slip_samples``) with
    ``velocity`` and ``force``, where the law's rho and D* are refitted (a custom law; None
    keeps a preset's); ``changes(drive, law)`` returns the attributes of a Segments copy
    that carry them (law: (rho, D*) of the slip line, or None); ``offset(drive, z, tau)`` the
    segments' offsets delta of that drive at their starts ``tau`` (``drive_offset``).
    """

    def __init__(self, tau: np.ndarray, drive_velocity: np.ndarray, drive: Dict[str, float],
                 changes: Callable, slips: Optional[Sequence[np.ndarray]] = None,
                 velocity: Optional[np.ndarray] = None, force: Optional[np.ndarray] = None,
                 offset: Optional[Callable] = None):
        self.tau, self.drive_velocity, self.drive = tau, drive_velocity, drive
        self.changes, self.slips = changes, slips
        self.offset = offset or drive_offset
        self.velocity, self.force = velocity, force
        self.used = np.zeros(tau.size, dtype=bool)
        self.used[fit.drive_rows(tau, drive_velocity)] = True

    def law_fitted(self) -> bool:
        """Whether the law's rho and D* are refitted on each resample."""
        return self.slips is not None

    def draw(self, seg, z_hat, drawn) -> tuple:
        """
        Return (Segments attributes, z to refit from) of resample ``drawn`` (with repeats).

        The refit starts from the optimum with each segment's offset delta moved by what
        the resample's drive moves the drive's position at the segment's start: the same
        positions against the drive, so the same motion (eqs. 8, 9 see eta - xi only).
        """
        rows = np.concatenate([np.arange(*seg.bounds[j]) for j in drawn])
        rows = rows[self.used[rows]]
        drive = self.drive
        if rows.size >= 8:
            drive = fit.drive_refit(self.tau, self.drive_velocity, self.drive, rows)
        law = None
        if self.slips is not None:
            owner = [int(np.searchsorted(seg.starts, s[0], side='right')) - 1
                     for s in self.slips]
            picked = [s for j in drawn for s, o in zip(self.slips, owner) if o == j]
            if len(picked) >= 2:
                law = fit.slip_line(self.velocity, self.force, np.concatenate(picked))
        z = np.array(z_hat, dtype=float)
        if seg.count > 1:
            cols = np.array([seg.columns(j)[2] for j in range(1, seg.count)])
            starts = seg.tau[np.array(seg.starts[1:])]
            z[cols] += self.offset(drive, z_hat, starts) - self.offset(self.drive, z_hat, starts)
        return self.changes(drive, law), z


def drive_offset(drive: Dict[str, float], z_hat, tau: np.ndarray) -> np.ndarray:
    """Return eq. (7)'s drive position eta at ``tau`` (dimensionless, before its stop)."""
    return fit.drive_position(tau, drive)


def refit(task) -> Optional[np.ndarray]:
    """Refit one resample: (Segments, z to start from, drawn segments, changes of seg)."""
    seg, z_hat, drawn, changes = task
    if changes:
        seg = copy.copy(seg)
        for name, value in changes.items():
            setattr(seg, name, value)
    try:
        result = solve(seg, z_hat, segments=[int(j) for j in drawn], max_iter=15, tol=1e-8)
    except (ValueError, np.linalg.LinAlgError):
        return None
    return result.x[:len(seg.names)]


def _map(workers, scheduler, tasks):
    with CandidateMapper(workers, scheduler) as mapper:
        if callable(mapper):
            return list(mapper(refit, tasks))
        if mapper > 1:
            from concurrent.futures import ProcessPoolExecutor
            with ProcessPoolExecutor(mapper) as pool:
                return list(pool.map(refit, tasks))
        return [refit(task) for task in tasks]


def bootstrap(seg, z_hat: np.ndarray, refits: int, rng: np.random.Generator, workers=1,
              scheduler=None, refeatured: Optional[Refeatured] = None) -> Dict[str, Estimate]:
    """Return the Estimates of the shared parameters with their bootstrap intervals."""
    tasks = []
    for _ in range(refits):
        drawn = rng.integers(0, seg.count, seg.count)
        changes, z0 = refeatured.draw(seg, z_hat, drawn) if refeatured else ({}, z_hat)
        tasks.append((seg, z0, drawn, changes))
    draws = np.array([x for x in _map(workers, scheduler, tasks) if x is not None])
    units = seg.count
    quantile = float(student_t.ppf(0.5 + 0.5 * LEVEL, units - 1)) if units > 1 else math.inf
    widen = math.sqrt(units / (units - 1)) if units > 1 else math.inf
    refitted = ''
    if refeatured is not None:
        refitted = ', the drive{} refitted on each'.format(
            ' and law' if refeatured.law_fitted() else '')
    out = {}
    for i, name in enumerate(seg.names):
        value = float(z_hat[i])
        spread = float(np.std(draws[:, i], ddof=1)) if len(draws) > 2 else math.inf
        half = quantile * widen * spread
        lo, hi = value - half, value + half
        if name in seg.LOG:
            out[name] = Estimate(math.exp(value), math.exp(max(lo, -700.0)),
                                 math.exp(min(hi, 700.0)),
                                 METHOD.format(len(draws), units, refitted, ', log scale'))
        else:
            out[name] = Estimate(value, lo, hi, METHOD.format(len(draws), units, refitted, ''))
    return out


def wald(names, best, result, parts, how, log=('mu', 'sigma')) -> Dict[str, Estimate]:
    """Linearised (Wald) intervals from the least squares' Jacobian at its optimum."""
    k = len(names)
    r = result.fun
    J = result.jac[:, :k] if how == 'whole' else result.profiled
    dof = max(r.size - result.x.size, 1)
    s2 = float(r @ r) / dof
    if how == 'whole':
        s2 *= fit.correlation_factor(r, parts)
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.inf)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, np.inf))
    out = {}
    for i, name in enumerate(names):
        lo, hi = best[i] - Z * se[i], best[i] + Z * se[i]
        if name in log:
            out[name] = Estimate(math.exp(best[i]), math.exp(lo), math.exp(hi),
                                 'linearised (Wald), log scale')
        else:
            out[name] = Estimate(best[i], lo, hi, 'linearised (Wald)')
    return out
