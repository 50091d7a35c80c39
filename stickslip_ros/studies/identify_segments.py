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
Jacobian takes len(names) + 3 runs whatever the number of segments (``blocks``), and a
step eliminates the segments' 3 x 3 blocks first (``solve``).  The
residual of each signal is over its noise level (``noise_level``), so its sum of squares is
a chi-square; the loss is robust (Cauchy at ``F_SCALE`` noise levels), so that a
segment the model cannot fit (a disturbance no event says, ``identify_disturb``) weighs no
more than a few outliers.  Disturbances with a tau are applied in the run.
"""

import math
from types import SimpleNamespace
from typing import Dict, Optional, Sequence

import numpy as np

from stickslip_ros.core import advance_features, HybridIntegrator, IntegrationError, Parameters

COMPARED = (('xi2_dot', 'x2_dot'), ('xi2', 'x2'), ('contact_force', 'contact_force'))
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

    LOG = ('mu', 'sigma')       # the names z holds as logarithms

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
        changes = {n: math.exp(v) if n in self.LOG else float(v)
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
        tau = self.model_tau(z)
        out = {name: np.empty(tau.size) for name in self.signals}
        used = np.zeros((self.count - 1, NUISANCE))
        timed = sorted(self.timed(p, z), key=lambda item: item[0])
        try:
            for j, (lo, hi) in enumerate(self.bounds):
                delta = 0.0
                if j:
                    f0, w, delta = self.to_model(z, z[self.columns(j)])
                    snap = rig.snapshot()
                    if math.isnan(w):
                        w = snap.xi1_dot
                    used[j - 1] = self.from_model(z, (f0, w, delta))
                    xi2 = self.stuck_model(z, j) + delta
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
        out = self.to_signals(z, out)
        return (out, used) if velocities else out

    # The model's units against the signals': the identity here, where the signals are
    # dimensionless; identify_scales.ScaledSegments converts with the scales z holds.
    def model_tau(self, z) -> np.ndarray:
        """Return the samples' tau of the model."""
        return self.tau

    def timed(self, p: Parameters, z) -> list:
        """Return (tau, Disturbance) of the disturbances to apply, in the model's units."""
        return [(d.time(p), d) for d in self.disturbances]

    def to_model(self, z, nuisance) -> tuple:
        """Return a segment's (F0, w, delta) of z in the model's units."""
        return tuple(nuisance)

    def from_model(self, z, nuisance) -> tuple:
        """Return a segment's (F0, w, delta) of the model's units in z's."""
        return tuple(nuisance)

    def stuck_model(self, z, j: int) -> float:
        """Return segment j's stuck position xi2* in the model's units."""
        return self.stuck[j]

    def to_signals(self, z, out: dict) -> dict:
        """Return the run's arrays in the signals' units."""
        return out

    @staticmethod
    def _take(out, features, pos):
        samples = features.samples
        if samples is None:
            return
        n = samples.tau.size
        for name, values in out.items():
            values[pos:pos + n] = getattr(samples, name)

    def blocks(self, z, segments: Optional[Sequence[int]] = None, step: float = 1e-7):
        """
        Return the residual and its forward-difference Jacobian at z, by blocks.

        A segment's unknowns touch only its own rows, so the first unknown of every segment
        is stepped in one run, the second in another, the third in a third: len(names) + 3
        runs.  ``segments`` (with repeats) picks the rows.  Returns (r, A, B, positions):
        A the shared columns (rows x len(names)), B[j] segment j's columns at the rows
        ``positions[j]``.
        """
        k = len(self.names)
        chosen = list(range(self.count)) if segments is None else list(segments)
        rows = np.concatenate([self.rows[j] for j in chosen])
        r0 = self.residual(z)[rows]
        owner = np.full(self.size, -1)
        for j in range(1, self.count):
            owner[self.rows[j]] = j
        seg_of_row = owner[rows]
        positions = {j: np.flatnonzero(seg_of_row == j) for j in sorted(set(chosen)) if j}
        A = np.empty((rows.size, k))
        B = {j: np.empty((pos.size, NUISANCE)) for j, pos in positions.items()}

        def stepped(cols):
            zz = z.copy()
            h = step * np.maximum(1.0, np.abs(z[cols])) * np.where(z[cols] >= 0, 1.0, -1.0)
            zz[cols] = z[cols] + h
            return self.residual(zz)[rows] - r0, h

        for i in range(k):
            dr, h = stepped(np.array([i]))
            A[:, i] = dr / h[0]
        for part in range(NUISANCE):
            cols = np.array([self.columns(j)[part] for j in positions], dtype=int)
            if cols.size == 0:
                continue
            dr, h = stepped(cols)
            for (j, pos), hj in zip(positions.items(), h):
                B[j][:, part] = dr[pos] / hj
        return r0, A, B, positions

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


def _cost(r, f_scale):
    """Return the Cauchy loss of a residual: 0.5 f^2 sum ln(1 + (r / f)^2)."""
    return 0.5 * f_scale ** 2 * float(np.sum(np.log1p((r / f_scale) ** 2)))


def solve(seg: Segments, z0, segments: Optional[Sequence[int]] = None,
          f_scale: float = F_SCALE, max_iter: int = 40, tol: float = 1e-10):
    """
    Minimise the robust loss of the residual over z by Levenberg-Marquardt, block-wise.

    Each step is the Gauss-Newton step of the loss's reweighted least squares (weights
    1 / (1 + (r / f)^2), Cauchy) with Marquardt's damping; the segments' 3 x 3 blocks are
    eliminated first (the Schur complement), so a step costs the runs of ``blocks`` and
    small solves however many segments there are.  ``segments`` (with repeats) picks the
    rows, and only the unknowns of the segments picked move.  Returns an object with x,
    cost, fun (the residual), nfev and ``profiled`` (the shared columns with the segments'
    unknowns projected out, for a linearised interval).
    """
    k = len(seg.names)
    z = np.array(z0, dtype=float)
    lam = 1e-3
    nfev = 0
    cost = None
    profiled = None
    r = None
    for _ in range(max_iter):
        r, A, B, positions = seg.blocks(z, segments)
        nfev += k + NUISANCE + 1
        if cost is None:
            cost = _cost(r, f_scale)
        w = 1.0 / (1.0 + (r / f_scale) ** 2)
        U = A.T @ (w[:, None] * A)
        g = A.T @ (w * r)
        parts = []
        profiled = A.copy()
        for j, pos in positions.items():
            Bj, wj = B[j], w[pos]
            V = A[pos].T @ (wj[:, None] * Bj)
            Y = Bj.T @ (wj[:, None] * Bj)
            parts.append((j, pos, V, Y, Bj.T @ (wj * r[pos])))
            coef = np.linalg.lstsq(Bj, A[pos], rcond=None)[0]
            profiled[pos] = A[pos] - Bj @ coef
        accepted = False
        for _ in range(12):
            S = U + lam * np.diag(np.diag(U))
            rhs = -g
            solved = []
            for j, pos, V, Y, gj in parts:
                Yl = np.linalg.pinv(Y + lam * np.diag(np.diag(Y)))
                S = S - V @ Yl @ V.T
                rhs = rhs + V @ (Yl @ gj)
                solved.append((j, V, Yl, gj))
            d_theta = np.linalg.lstsq(S, rhs, rcond=None)[0]
            trial = z.copy()
            trial[:k] += d_theta
            for j, V, Yl, gj in solved:
                trial[seg.columns(j)] += Yl @ (-gj - V.T @ d_theta)
            chosen = range(seg.count) if segments is None else segments
            rows = np.concatenate([seg.rows[j] for j in chosen])
            r_trial = seg.residual(trial)[rows]
            nfev += 1
            trial_cost = _cost(r_trial, f_scale)
            if trial_cost < cost:
                accepted = True
                break
            lam *= 4.0
        if not accepted:
            break
        gain = cost - trial_cost
        moved = float(np.max(np.abs(trial - z) / seg.x_scale()))
        z, cost, r = trial, trial_cost, r_trial
        lam = max(lam / 3.0, 1e-9)
        # a switching time moves with z: the residual is only piecewise smooth, and where
        # the optimum sits on a kink the gradient never vanishes; the steps and cost do stop
        if gain <= tol * cost or moved <= 1e-9:
            break
    return SimpleNamespace(x=z, cost=cost, fun=r, nfev=nfev, profiled=profiled)


def refine(seg: Segments, theta=None, z0=None):
    """Fit z from ``theta`` (its first unknowns) or ``z0`` (``solve``); return (z, result)."""
    if z0 is None:
        z0 = seg.first(theta)
    result = solve(seg, z0)
    return result.x, result
