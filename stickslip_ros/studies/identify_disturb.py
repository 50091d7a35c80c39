"""
Disturbances the session's events do not say: a sudden stop or an impulse on m, from the data.

The model's xi2' is continuous (eqs. 5-10: a stick starts where xi2' reaches 0, ends with
xi2' = 0); a stop (xi2' := 0, section 6) or an impulse (xi2' += d) makes it jump.  After the
segment-by-segment fit (``identify_segments``) the residual of xi2' over its noise level is
white where the model explains the data; between two samples it changes by about sqrt(2)
at most a few times over.  The largest change inside a segment, where it exceeds ``JUMP``,
puts a disturbance between those two samples: a stop and an impulse are fitted there, tau
within the interval (and an impulse's d) by least squares with the segment's unknowns
(F0, w, delta), mu, sigma, D kept.  The best is taken where it lowers the
segment's chi-square by more than ``GAIN``; a stop where it fits within ``PREFER_STOP`` of
the impulse (one parameter fewer: a likelihood ratio's 3 sigma).  Found disturbances join
the model's run and the joint fit is repeated; up to ``LIMIT`` of them.
"""

import math
from typing import List, Optional

import numpy as np

from stickslip_ros.core import Impulse, Stop
from stickslip_ros.studies.identify_model import Z

JUMP = 12.0             # the xi2' residual's change between samples, in noise levels
GAIN = 100.0            # the chi-square a disturbance must remove
PREFER_STOP = 9.0
LIMIT = 3


def _velocity_residual(seg, z) -> Optional[np.ndarray]:
    run = seg.run(z)
    if run is None or 'xi2_dot' not in seg.signals:
        return None
    return (run['xi2_dot'] - seg.signals['xi2_dot']) / seg.noise['xi2_dot']


def _local_fit(seg, z, j, make, interval, d0):
    """
    Refit segment j's unknowns, the disturbance's tau (in ``interval``) and d (if d0 given).

    ``make(tau, d)`` builds the disturbance; the run applies it with the others.
    """
    from scipy.optimize import least_squares
    cols = seg.columns(j)
    rows = seg.rows[j]
    base = list(seg.disturbances)
    n = cols.size

    def residual(x):
        zz = z.copy()
        zz[cols] = x[:n]
        seg.disturbances = base + [make(float(x[n]), None if d0 is None else float(x[n + 1]))]
        try:
            return seg.residual(zz)[rows]
        finally:
            seg.disturbances = base

    t0, t1 = interval
    x0 = np.concatenate([z[cols], [0.5 * (t0 + t1)], [] if d0 is None else [d0]])
    scale = np.concatenate([seg.x_scale()[cols], [0.01], [] if d0 is None else [0.01]])
    low = np.full(x0.size, -np.inf)
    high = np.full(x0.size, np.inf)
    # tau strictly inside the sampling interval: a sample at the disturbance's tau is taken
    # after it (eq. 7's run), the one before it before
    low[n], high[n] = t0 + 1e-9 * (t1 - t0), t1
    return least_squares(residual, x0, x_scale=scale, bounds=(low, high), diff_step=1e-7,
                         xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=60)


def find_one(seg, z):
    """Return (disturbance, record, z with segment j's refit unknowns), or None (module doc)."""
    r = _velocity_residual(seg, z)
    if r is None:
        return None
    step = np.abs(np.diff(r))
    for a in seg.starts[1:]:
        step[a - 1] = 0.0           # a segment's start is set, not run to
    k = int(np.argmax(step)) + 1
    if step[k - 1] < JUMP:
        return None
    j = int(np.searchsorted(seg.starts, k, side='right')) - 1
    base = seg.residual(z)
    before = float(base[seg.rows[j]] @ base[seg.rows[j]])
    interval = (float(seg.tau[k - 1]), float(seg.tau[k]))
    d0 = -float(r[k] - r[k - 1]) * seg.noise['xi2_dot']
    stop = _local_fit(seg, z, j, lambda t, d: Stop(tau=t), interval, None)
    kick = _local_fit(seg, z, j, lambda t, d: Impulse(tau=t, d_xi2_dot=d), interval, d0)
    chi2_stop, chi2_kick = 2.0 * stop.cost, 2.0 * kick.cost
    kind, result = ('stop', stop) if chi2_stop <= chi2_kick + PREFER_STOP else ('impulse', kick)
    chi2 = min(chi2_stop, chi2_kick) if kind == 'impulse' else chi2_stop
    if before - chi2 <= GAIN:
        return None
    cols = seg.columns(j)
    n = cols.size
    z = z.copy()
    z[cols] = result.x[:n]
    tau_d = float(result.x[n])
    record = {'type': kind, 'tau': tau_d, 'tau_interval': interval, 'segment': j,
              'chi2_removed': before - chi2}
    if kind == 'stop':
        return Stop(tau=tau_d), record, z
    d = float(result.x[n + 1])
    J = result.jac
    dof = max(result.fun.size - J.shape[1], 1)
    s2 = max(2.0 * result.cost / dof, 1.0)
    try:
        se = math.sqrt(s2 * np.linalg.inv(J.T @ J)[-1, -1])
    except np.linalg.LinAlgError:
        se = math.inf
    record.update(d_xi2_dot=d, low=d - Z * se, high=d + Z * se)
    return Impulse(tau=tau_d, d_xi2_dot=d), record, z


def find(seg, z, refit) -> (np.ndarray, List[dict], int):
    """
    Find up to ``LIMIT`` disturbances; return (z, their records, model runs).

    ``refit(z)`` is the joint least squares from z (with ``seg.disturbances``), returning
    (z, scipy result).
    """
    records = []
    runs = 0
    for _ in range(LIMIT):
        found = find_one(seg, z)
        runs += 1
        if found is None:
            break
        disturbance, record, z = found
        seg.disturbances.append(disturbance)
        records.append(record)
        z, result = refit(z)
        runs += result.nfev
    return z, records, runs
