"""
The linear side of the studies: stability in the small and the forced response of eq. (8).

The stability of the trivial solution comes from the core (``sliding_eigenvalues``,
``growth_rate``, ``critical_damping``); this module puts it into the form of the paper's
sections 4, 5 and 8 (a table per law, the boundary D(D*), the upper end of the stable range)
and adds the forced response of the sliding system to the drive's harmonic, which decides
how close alpha = 0.85 is to resonance.
"""

from dataclasses import dataclass
import math
from typing import List, Tuple

import numpy as np

from stickslip_ros.core import (critical_damping, growth_rate, natural_frequencies, Parameters,
                                sliding_eigenvalues)

# critical_damping brackets the boundary in [0, D_max]; the growth rate is not monotone in D
# (it rises again for D >> 1), so the bracket ends near its minimum (D ~ 0.4).
D_BRACKET = 0.4
PAPER_CRITICAL_DAMPING = 0.0277     # section 8, for D* = 0.02


def velocity_amplification(params: Parameters, alpha: float = None) -> float:
    """
    Return |xi2' ripple| / |eta' ripple| of permanent sliding under the harmonic drive.

    The sliding system eq. (8) driven by eta = u sin(alpha tau): with xi = X exp(i alpha tau),
    [[(1 + sigma) - mu alpha^2 + 2iD alpha, -1 - 2iD alpha],
    [-1 - 2iD alpha, 1 - alpha^2 + 2i(D - D*) alpha]] X = [sigma u, 0],
    and the velocities are i alpha X, so the ratio is |X2| / u.  One mass (Fig. 12, M -> 0,
    K -> inf): xi1 = eta, and the second row alone gives X2.
    """
    w = params.alpha if alpha is None else float(alpha)
    D, Ds = params.D, params.D_star
    m22 = 1.0 - w * w + 2j * (D - Ds) * w
    if params.model == 'one_mass':
        return float(abs((1.0 + 2j * D * w) / m22))
    m11 = (1.0 + params.sigma) - params.mu * w * w + 2j * D * w
    m12 = -1.0 - 2j * D * w
    det = m11 * m22 - m12 * m12
    return float(abs(-m12 * params.sigma / det))


def upper_boundary(D_star: float, rho: float = 1.0) -> float:
    """Large D where the trivial solution turns unstable again (nan if none below 1e6)."""
    from scipy.optimize import brentq
    base = Parameters().replace(law='custom', rho=rho, D_star=float(D_star))

    def rate(D):
        return growth_rate(base.replace(D=D))
    lo = D_BRACKET
    for hi in (10.0, 100.0, 1e3, 1e4, 1e5, 1e6):
        if rate(hi) > 0.0:
            return brentq(rate, lo, hi, xtol=1e-10)
        lo = hi
    return math.nan


@dataclass(frozen=True)
class LawStability:
    """One law at the paper's parameters: its sliding eigenvalues and growth rate."""

    law: str
    rho: float
    D_star: float
    eigenvalues: Tuple[complex, ...]
    growth_rate: float

    @property
    def stable(self) -> bool:
        """Whether the trivial solution is stable in the small."""
        return self.growth_rate < 0.0


@dataclass(frozen=True)
class StabilityStudy:
    """Sections 4, 5 and 8 in numbers."""

    natural_frequencies: Tuple[float, float]
    laws: Tuple[LawStability, ...]
    critical_damping: float         # D* = 0.02
    growth_at_003: float            # law III at D = 0.03 (Fig. 13a)
    D_star: np.ndarray              # the boundary curve D_crit(D*), rho = 1
    D_boundary: np.ndarray
    upper: float                    # upper end of the stable range for D* = 0.02

    @property
    def slope(self) -> float:
        """Return the least-squares slope of D_crit over D* (the curve is nearly a line)."""
        if len(self.D_star) < 3:
            return math.nan
        return float(np.polyfit(self.D_star[1:], self.D_boundary[1:], 1)[0])


def law_stability() -> List[LawStability]:
    """Return the eigenvalues and growth rates of laws I-IV at the paper's parameters."""
    out = []
    for law in ('I', 'II', 'III', 'IV'):
        p = Parameters.paper(law=law)
        out.append(LawStability(law, p.rho, p.D_star, tuple(sliding_eigenvalues(p)),
                                growth_rate(p)))
    return out


def stability_study(D_star_max: float = 0.1, points: int = 101) -> StabilityStudy:
    """Compute the numbers of ``stickslip stability``."""
    D_star = np.linspace(0.0, D_star_max, points)
    boundary = np.array([critical_damping(ds, D_max=D_BRACKET) for ds in D_star])
    w = natural_frequencies(Parameters())
    return StabilityStudy(
        natural_frequencies=(float(w[0]), float(w[1])), laws=tuple(law_stability()),
        critical_damping=critical_damping(0.02),
        growth_at_003=growth_rate(Parameters.paper(law='III', D=0.03)),
        D_star=D_star, D_boundary=boundary, upper=upper_boundary(0.02))


def stability_markdown(study: StabilityStudy, csv_path: str = '', image: str = '') -> str:
    """Return the text of ``stability.md``."""
    w = study.natural_frequencies
    lines = ['# Stability in the small of the trivial solution (eq. 8)', '',
             'Paper parameters: mu = 5, sigma = 10, D = 0.01 (section 4).', '',
             f'Natural frequencies of the free system without friction and damping: '
             f'{w[0]:.5f}, {w[1]:.5f} (the paper\'s "lowest natural frequency 0.92")', '',
             '| law | rho | D* | eigenvalues of the sliding system | growth rate | stable |',
             '|---|---|---|---|---|---|']
    for s in study.laws:
        pairs = ', '.join(f'{z.real:+.5f} {"+-" if z.imag else ""} {abs(z.imag):.5f}i'
                          for z in s.eigenvalues if z.imag >= 0)
        lines.append(f'| {s.law} | {s.rho:g} | {s.D_star:+g} | {pairs} | '
                     f'{s.growth_rate:+.6f} | {"yes" if s.stable else "no"} |')
    lines += ['', f'Law III (D* = 0.02): the trivial solution turns stable at D = '
              f'{study.critical_damping:.5f} (eigenvalues; the paper quotes '
              f'{PAPER_CRITICAL_DAMPING}). At D = 0.03 the growth rate is '
              f'{study.growth_at_003:+.6f}: stable in the small (Fig. 13a).']
    where = f': {csv_path}, {image}' if csv_path else ''
    lines += ['', f'Boundary D(D*) for D* in [0, {study.D_star[-1]:g}] (rho = 1){where}; '
              f'nearly a straight line, D = {study.slope:.4f} D*. Below it the trivial '
              'solution is unstable in the small: the element 2(D - D*) of the asymmetric '
              'damping matrix of eq. (8) acts as negative damping.',
              '', f'Not in the paper: the stable range of D is bounded above too. For D* = 0.02 '
              f'the growth rate turns positive again at D = {study.upper:.4g}: with so much '
              'internal damping both masses move as one, and the one-mass mode sees only the '
              'negative damping of the rising friction characteristic (law III).']
    return '\n'.join(lines) + '\n'


__all__ = ['D_BRACKET', 'law_stability', 'LawStability', 'PAPER_CRITICAL_DAMPING',
           'stability_markdown', 'stability_study', 'StabilityStudy', 'upper_boundary',
           'velocity_amplification']
