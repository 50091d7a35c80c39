"""
The least-squares refinement of ``stickslip identify`` segment by segment.

A session is cut in its stick phases: segment 0 runs from the trivial solution at tau = 0
(eqs. 11-13) to the middle sample of the first stick phase, segment j >= 1 from the middle
of stick phase j (m surely sticks there) to the middle of the next; the breakaway and the
stick onset between are the model's.  Every segment starts from the measured state: m at
its stuck position xi2* (the mean measured xi2 of the phase's middle half) with xi2' = 0.
What is not measured there is three unknowns of the segment: the passive force F0 and M's
velocity w (so xi1 = xi2* - F0 - 2 D w, eq. 10 in a stick), and an offset delta of the
positions against the drive (eq. 7's drive is fitted from its velocity; its position is not
measured, and what an error of the fitted velocity adds up to since tau = 0 is taken up
there: the model's xi2 less delta is compared with x2).  One run goes through the segments,
the state set at each start (``HybridIntegrator.displace``, ``kick``, ``stop_mass``), so a
switching time the model misses moves only its own segment's residual, never the segments
after it.

The least squares fit mu, sigma, D (shared) and the three unknowns of every segment
together; a segment's unknowns touch only its own residuals, so the finite-difference
Jacobian takes len(names) + 3 runs whatever the number of segments (``jacobian``).  The
residual of each signal is over its noise level (``noise_level``), so its sum of squares is
a chi-square; the loss is robust (Cauchy, ``LOSS`` at ``F_SCALE`` noise levels), so that a
segment the model cannot fit (a disturbance no event says, ``identify_disturb``) weighs no
more than a few outliers.  Disturbances with a tau are applied in the run.
"""

import math
from typing import Dict, Optional, Sequence

import numpy as np

from stickslip_ros.core import advance_features, HybridIntegrator, IntegrationError, Parameters

COMPARED = (('xi2_dot', 'x2_dot'), ('xi2', 'x2'), ('contact_force', 'contact_force'))
LOSS = 'cauchy'
F_SCALE = 3.0
NUISANCE = 3            # F0, w and the drive's offset delta per segment j >= 1


def noise_level(values: np.ndarray, floor: float = 1e-6) -> float:
    """
    Return the standard deviation of a signal's white noise: the MAD of fourth differences.

    A fourth difference of white noise has the variance 70 sigma^2; the smooth motion adds
    x'''' dt^4, negligible at the rig's rates.  ``floor`` (relative to the signal's size)
    keeps the weights of exact signals finite.
    """
    d4 = np.diff(values, 4)
    mad = 1.4826 * float(np.median(np.abs(d4 - np.median(d4))))
    size = max(float(np.std(values)), 1.0)
    return max(mad / math.sqrt(70.0), floor * size)


class Segments:
    """
    The residual of mu, sigma, D and the segments' unknowns against the signals (picklable).

    ``base``: Parameters fixed by the features (law, drive); ``names``: the varied
    parameters (mu, sigma as logarithms), first in a vector z, then (F0, w, delta) of each
    segment j >= 1; ``signals``: measured arrays by the Samples' names; ``noise``: their noise
    levels; ``phases``: the stick phases (first, last sample); ``force``: the measured contact
    force (first values of F0); ``disturbances``: Disturbance objects with a tau.
    """

    def __init__(self, base: Parameters, names: Sequence[str], tau: np.ndarray,
                 signals: Dict[str, np.ndarray], noise: Dict[str, float], phases: list,
                 force: np.ndarray, disturbances: Sequence = ()):
        self.base, self.names, self.tau = base, tuple(names), tau
        self.signals, self.noise = signals, noise
        usable = [(a, b) for a, b in phases if b - a >= 4]
        # a segment starts in the middle of a stick phase, where m surely sticks; the
        # stuck position is the mean of the phase's middle half
        middles = [(a + b) // 2 for a, b in usable]
        self.starts = [0] + middles
        self.bounds = list(zip(self.starts, self.starts[1:] + [tau.size]))
        x2 = signals['xi2']
        self.stuck = [math.nan] + [float(np.mean(x2[(3 * a + b) // 4:(a + 3 * b) // 4 + 1]))
                                   for a, b in usable]
        self.force0 = [math.nan]
        for (a, b), m in zip(usable, middles):
            k = slice(max(a + 1, m - 3), min(b, m + 3) + 1)
            line = np.polyfit(tau[k] - tau[m], force[k], 2 if k.stop - k.start > 4 else 1)
            self.force0.append(float(line[-1]))
        self.disturbances = list(disturbances)
        rows, start = [], 0
        for lo, hi in self.bounds:
            rows.append(np.arange(start, start + len(signals) * (hi - lo)))
            start += len(signals) * (hi - lo)
        self.rows = rows
        self.size = start

    @property
    def count(self) -> int:
        """Return the number of segments."""
        return len(self.bounds)

    def params(self, theta) -> Parameters:
        """Return the Parameters of the shared part of a vector."""
        changes = {n: math.exp(v) if n in ('mu', 'sigma') else float(v)
                   for n, v in zip(self.names, theta)}
        return self.base.replace(**changes)

    def vector(self, theta, nuisance) -> np.ndarray:
        """Return z of the shared vector and the (F0, w, delta) of segments 1.. (rows)."""
        return np.concatenate([np.asarray(theta, float), np.asarray(nuisance, float).ravel()])

    def columns(self, j: int) -> np.ndarray:
        """Return the columns of z of segment j's unknowns (none for segment 0)."""
        if j == 0:
            return np.zeros(0, dtype=int)
        k = len(self.names) + NUISANCE * (j - 1)
        return np.arange(k, k + NUISANCE)

    def run(self, z, velocities: bool = False):
        """
        Return the run of z as arrays by signal name over all samples (None: it cannot run).

        With ``velocities``, a w that is nan is M's velocity of the run there (first values),
        and the run's (F0, w) are returned too.
        """
        k = len(self.names)
        try:
            p = self.params(z[:k]).validate()
            rig = HybridIntegrator(p, audit_energy=False, max_phases=200_000)
        except (IntegrationError, ValueError):
            return None
        tau = self.tau
        out = {name: np.empty(tau.size) for name in self.signals}
        used = np.zeros((self.count - 1, NUISANCE))
        timed = sorted(((d.time(p), d) for d in self.disturbances), key=lambda item: item[0])
        try:
            for j, (lo, hi) in enumerate(self.bounds):
                delta = 0.0
                if j:
                    f0, w, delta = z[self.columns(j)]
                    snap = rig.snapshot()
                    if math.isnan(w):
                        w = snap.xi1_dot
                    used[j - 1] = (f0, w, delta)
                    xi2 = self.stuck[j] + delta
                    rig.displace(xi2 - f0 - 2.0 * p.D * w - snap.xi1, xi2 - snap.xi2)
                    rig.kick(w - snap.xi1_dot, 0.0)
                    rig.stop_mass()
                end = tau[hi] if hi < tau.size else tau[-1]
                pos = lo
                for tau_d, d in timed:
                    if tau[lo] <= tau_d < end:
                        k_d = int(np.searchsorted(tau, tau_d, side='left'))
                        self._take(out, advance_features(rig, tau_d, tau[pos:k_d]), pos)
                        pos = k_d
                        d.apply(rig)
                self._take(out, advance_features(rig, end, tau[pos:hi]), pos)
                if 'xi2' in out:
                    out['xi2'][lo:hi] -= delta
        except (IntegrationError, ValueError):
            return None
        return (out, used) if velocities else out

    @staticmethod
    def _take(out, features, pos):
        samples = features.samples
        if samples is None:
            return
        n = samples.tau.size
        for name, values in out.items():
            values[pos:pos + n] = getattr(samples, name)

    def jacobian(self, z, segments: Optional[Sequence[int]] = None,
                 free: Optional[np.ndarray] = None, step: float = 1e-7) -> np.ndarray:
        """
        Return the forward-difference Jacobian of ``residual`` at z, by column groups.

        A segment's unknowns touch only its own rows, so the first unknown of every segment
        is stepped in one run, the second in another.  ``segments`` (with repeats) picks the
        rows, ``free`` the columns (all: None).
        """
        k = len(self.names)
        free = np.arange(z.size) if free is None else np.asarray(free)
        chosen = list(range(self.count)) if segments is None else list(segments)
        rows = np.concatenate([self.rows[j] for j in chosen])
        r0 = self.residual(z)[rows]
        where = {int(c): i for i, c in enumerate(free)}
        J = np.zeros((rows.size, free.size))
        groups = [[c] for c in free if c < k]
        for part in range(NUISANCE):
            cols = [c for c in free if c >= k and (c - k) % NUISANCE == part]
            if cols:
                groups.append(cols)
        owner = np.full(self.size, -1)
        for j in range(1, self.count):
            owner[self.rows[j]] = j
        for cols in groups:
            zz = z.copy()
            h = {}
            for c in cols:
                h[c] = step * max(1.0, abs(z[c])) * (1.0 if z[c] >= 0 else -1.0)
                zz[c] = z[c] + h[c]
            dr = (self.residual(zz)[rows] - r0)
            if len(cols) == 1 and cols[0] < k:
                J[:, where[cols[0]]] = dr / h[cols[0]]
                continue
            seg_of_row = owner[rows]
            for c in cols:
                j = (c - k) // NUISANCE + 1
                mask = seg_of_row == j
                J[mask, where[c]] = dr[mask] / h[c]
        return J

    def residual(self, z) -> np.ndarray:
        """Return simulated minus measured, each over its noise level, segment by segment."""
        run = self.run(z)
        parts = []
        for lo, hi in self.bounds:
            for name, measured in self.signals.items():
                if run is None:
                    parts.append(np.full(hi - lo, 1e6))
                else:
                    parts.append((run[name][lo:hi] - measured[lo:hi]) / self.noise[name])
        return np.concatenate(parts)

    def first(self, theta) -> np.ndarray:
        """Return z at ``theta`` with first unknowns: the measured F0, the run's own w."""
        n = self.count - 1
        nuisance = np.column_stack([self.force0[1:], np.full(n, math.nan), np.zeros(n)])
        result = self.run(self.vector(theta, nuisance), velocities=True)
        if result is None:
            nuisance[:, 1] = 0.0
            return self.vector(theta, nuisance)
        return self.vector(theta, result[1])

    def x_scale(self) -> np.ndarray:
        """Return the least squares' scales of z: 0.1 for log mu, log sigma, w; else 0.01."""
        shared = [0.01 if n == 'D' else 0.1 for n in self.names]
        return np.concatenate([shared, np.tile([0.01, 0.1, 0.01], self.count - 1)])

    def segment_cost(self, r: np.ndarray) -> np.ndarray:
        """Return each segment's sum of squares of a residual ``r``."""
        return np.array([float(r[rows] @ r[rows]) for rows in self.rows])


def signals_of(s: Dict[str, Optional[np.ndarray]]) -> Optional[Dict[str, np.ndarray]]:
    """Return the compared signals by Samples name, or None where a segment cannot start."""
    if s.get('x2') is None or s.get('contact_force') is None:
        return None         # xi2* and F0 of a segment's start need x2 and F
    return {name: s[key] for name, key in COMPARED if s.get(key) is not None}


def refine(seg: Segments, theta=None, z0=None, max_nfev: Optional[int] = None):
    """Least squares over z from ``theta`` (its first unknowns) or ``z0``; (z, result)."""
    from scipy.optimize import least_squares
    if z0 is None:
        z0 = seg.first(theta)
    # a switching time moves with z: the residual is only piecewise smooth, and where the
    # optimum sits on a kink the gradient never vanishes; the steps and the cost do stop
    result = least_squares(seg.residual, z0, jac=seg.jacobian, x_scale=seg.x_scale(),
                           loss=LOSS, f_scale=F_SCALE,
                           xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=max_nfev or 60)
    return result.x, result
