"""
Exact states at requested times: the samples of an ``advance``, evaluated phase by phase.

While advancing, the integrator assigns each requested tau to the phase that contains it (a
``Piece``: the phase, how many samples, its start time and position offset, its mode); at the
end of the call all pieces are evaluated together (``modal_phase.piecewise_outputs``).
"""

from typing import NamedTuple, Optional, Sequence

import numpy as np

from stickslip_ros.core.double_double import Pair
from stickslip_ros.core.equations import ETA, XI1, XI2
from stickslip_ros.core.modal_phase import piecewise_outputs
from stickslip_ros.core.results import Samples

SAMPLE_CHUNK = 32768   # samples evaluated together
# the outputs that are positions (the offset is added to them when sampled)
_POSITION_ROWS = [XI1, XI2, ETA]


class Piece(NamedTuple):
    """The next ``count`` samples lie in ``phase``, which started at ``tau0``."""

    phase: object
    count: int
    tau0: Pair
    offset: Pair
    mode: int


def uniform_step(taus: np.ndarray) -> Optional[float]:
    """
    Step of a uniform grid (to a few ulp of its largest tau), else None.

    On such a grid the samples of a phase are evaluated at its first sample plus j * step,
    which differs from the stored tau by no more than the rounding of tau itself.
    """
    if taus.size < 16:
        return None
    step = (taus[-1] - taus[0]) / (taus.size - 1)
    ideal = taus[0] + step * np.arange(taus.size)
    tolerance = 8.0 * np.finfo(float).eps * max(abs(taus[0]), abs(taus[-1]), step)
    return step if np.max(np.abs(taus - ideal)) <= tolerance else None


def sample(sample_at: np.ndarray, pieces: Sequence[Piece]) -> Samples:
    """Exact states at the taus ``sample_at``, piece by piece (absolute positions)."""
    out = Samples.allocate(sample_at.size)
    if not pieces:
        return out
    phases, counts, tau0, offset, modes = zip(*pieces)
    counts = np.asarray(counts, dtype=np.intp)
    tau0, offset = np.array(tau0).T, np.array(offset).T
    local = sample_at - np.repeat(tau0[0], counts)
    local -= np.repeat(tau0[1], counts)
    block = out.tau.base    # rows as laid out by Samples.allocate
    block[0] = sample_at
    step = uniform_step(sample_at)
    # in chunks of whole phases: the temporaries (basis rows, exponentials) stay small
    # instead of as large as the result
    ends = np.cumsum(counts)
    k0, a = 0, 0
    while k0 < len(phases):
        k1 = max(k0 + 1, int(ends.searchsorted(a + SAMPLE_CHUNK, side='right')))
        b = int(ends[k1 - 1])
        piecewise_outputs(phases[k0:k1], local[a:b], counts[k0:k1], step=step,
                          out=block[1:, a:b])
        k0, a = k1, b
    offset_lo, offset_hi = np.repeat(offset[1], counts), np.repeat(offset[0], counts)
    for row in _POSITION_ROWS:
        positions = block[1 + row]
        positions += offset_lo
        positions += offset_hi
    out.mode[:] = np.repeat(np.array(modes, dtype=np.int8), counts)
    return out
