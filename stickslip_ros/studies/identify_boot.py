"""
Intervals of mu, sigma, D by a bootstrap over the segments of ``identify_segments``.

Each segment starts from the measured state, so its residuals depend on the others only
through mu, sigma, D: the segments are the independent units of the record, whatever the
noise's correlation within one and however non-smooth the residual is in the parameters (a
switching time moves with them).  A resample draws as many segments as there are, with
replacement; its refit is the least squares of the drawn segments' residuals (a segment
drawn twice counts twice) over mu, sigma, D and the drawn segments' unknowns, from the fit's
optimum.  The interval is the estimate plus or minus the refits' standard deviation times
t(S - 1), the Student quantile of the level over the S segments, and sqrt(S / (S - 1)) (a
resample of S units has S - 1 units' spread: the cluster bootstrap's small-sample
correction; a session of ten cycles has about ten segments), on log scale for mu and sigma.
A few dozen refits give the standard deviation to about 1/sqrt(2 B); a percentile interval
would need hundreds.  rho, D* and the drive stay at their estimates in the refits.  The
refits are spread over the global search's workers, or a Dask cluster.
"""

import math
from typing import Dict, Optional

import numpy as np
from scipy.stats import t as student_t

from stickslip_ros.studies.identify_model import CandidateMapper, Estimate, LEVEL
from stickslip_ros.studies.identify_segments import solve

METHOD = 'bootstrap over the segments ({} refits of {} segments; t, from their spread{})'


def refit(task) -> Optional[np.ndarray]:
    """Refit one resample: (Segments, z at the optimum, drawn segments); the shared part."""
    seg, z_hat, drawn = task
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
              scheduler=None) -> Dict[str, Estimate]:
    """Return the Estimates of the shared parameters with their bootstrap intervals."""
    tasks = [(seg, z_hat, rng.integers(0, seg.count, seg.count)) for _ in range(refits)]
    draws = np.array([x for x in _map(workers, scheduler, tasks) if x is not None])
    units = seg.count
    quantile = float(student_t.ppf(0.5 + 0.5 * LEVEL, units - 1)) if units > 1 else math.inf
    widen = math.sqrt(units / (units - 1)) if units > 1 else math.inf
    out = {}
    for i, name in enumerate(seg.names):
        value = float(z_hat[i])
        spread = float(np.std(draws[:, i], ddof=1)) if len(draws) > 2 else math.inf
        half = quantile * widen * spread
        lo, hi = value - half, value + half
        if name in ('mu', 'sigma'):
            out[name] = Estimate(math.exp(value), math.exp(lo), math.exp(min(hi, 700.0)),
                                 METHOD.format(len(draws), units, ', log scale'))
        else:
            out[name] = Estimate(value, lo, hi, METHOD.format(len(draws), units, ''))
    return out
