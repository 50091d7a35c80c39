"""
What every figure of the studies shares: the canvas, the type, pi-multiple ticks, math text.

Figures are drawn on an explicit Agg canvas (nothing depends on, or changes, pyplot's global
backend) under one set of rc parameters, and written in every format asked for (PNG at a
given dpi, PDF and SVG as vector files).  Plain text of the scenario files ("xi2' := 0 at
eta0' = 0.15 pi") gets the paper's symbols with :func:`math_text`, so that titles, ticks and
axis labels write every symbol the same way.
"""

from contextlib import contextmanager
from fractions import Fraction
import logging
import math
import os
import re
from typing import List, Sequence

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

FORMATS = ('png', 'pdf', 'svg')
DEFAULT_FORMATS = ('png', 'pdf')
DEFAULT_DPI = 200
STYLE = {
    'font.size': 8.0, 'axes.titlesize': 8.0, 'axes.labelsize': 8.0, 'xtick.labelsize': 7.0,
    'ytick.labelsize': 7.0, 'legend.fontsize': 7.0, 'figure.titlesize': 9.0,
    'axes.unicode_minus': True, 'axes.linewidth': 0.6, 'lines.linewidth': 0.6,
    'xtick.major.width': 0.6, 'ytick.major.width': 0.6, 'pdf.fonttype': 3,
    'svg.fonttype': 'none', 'path.simplify': True, 'agg.path.chunksize': 20000,
}
# The quantities: symbol (one y-label per axis), name (titles) and unit.
SYMBOLS = {'xi2_dot': 'ξ₂′', 'contact_force': 'F', 'eta_dot': 'η′', 'xi1_dot': 'ξ₁′',
           'xi1': 'ξ₁', 'xi2': 'ξ₂', 'eta': 'η'}
NAMES = {'xi2_dot': 'velocity ξ₂′ of m', 'contact_force': 'contact force F',
         'eta_dot': 'drive velocity η′', 'xi1_dot': 'velocity ξ₁′ of M',
         'xi1': 'position ξ₁ of M', 'xi2': 'position ξ₂ of m', 'eta': 'drive position η'}
UNITS = {'xi2_dot': 'X₀ω₀', 'xi1_dot': 'X₀ω₀', 'eta_dot': 'X₀ω₀', 'contact_force': 'Rₛ',
         'xi1': 'X₀', 'xi2': 'X₀', 'eta': 'X₀'}
TAU_LABEL = 'τ = ω₀t'

# Plain text of the scenario files ("xi2' := 0 at eta0' = 0.15 pi") in the symbols of the
# figures ("ξ₂′ := 0 at η₀′ = 0.15π"), in one pass so that nothing is read twice.  Unicode
# rather than TeX math: the same font for every label, and no math parsing per label.
_GREEK = {'alpha': 'α', 'rho': 'ρ', 'mu': 'μ', 'sigma': 'σ', 'tau': 'τ', 'pi': 'π',
          'omega0': 'ω₀'}
_SUB = str.maketrans('0123456789', '₀₁₂₃₄₅₆₇₈₉')
_MATH = re.compile(
    r"(?P<num>\d[\d.]*)\s*pi\b|\b(?P<var>xi|eta)(?P<sub>[0-9]?)(?P<prime>')?(?=\W|$)"
    r'|\b(?P<greek>' + '|'.join(_GREEK) + r')\b|->|\binf\b|\bR_S\b|\bX0\b'
    r'|(?<=[\s(=])-(?=[\d.])')


def _math(m):
    g = m.groupdict()
    if g['num']:
        return f"{g['num']}π"
    if g['var']:
        return ('ξ' if g['var'] == 'xi' else 'η') + g['sub'].translate(_SUB) + \
            ('′' if g['prime'] else '')
    if g['greek']:
        return _GREEK[g['greek']]
    return {'->': '→', 'inf': '∞', 'R_S': 'Rₛ', 'X0': 'X₀', '-': '−'}[m.group(0)]


def math_text(text: str) -> str:
    """Return plain text of the scenario files with the paper's symbols (Unicode)."""
    return _MATH.sub(_math, text)


@contextmanager
def style():
    """Apply the studies' rc parameters while a figure is built and saved."""
    # fontTools, which subsets the fonts embedded in PDFs, logs the font files' dates
    logging.getLogger('fontTools').setLevel(logging.ERROR)
    with matplotlib.rc_context(STYLE):
        yield


def new_figure(width: float, height: float, layout: str = 'constrained') -> Figure:
    """Return a Figure on its own Agg canvas (width and height in inches)."""
    fig = Figure(figsize=(width, height), layout=layout)
    FigureCanvasAgg(fig)
    return fig


def pi_label(value: float) -> str:
    """Return a tick label of a multiple of pi: '0', 'π/2', 'π', '3π/2', '100π'."""
    q = Fraction(value / math.pi).limit_denominator(8)
    if q == 0:
        return '0'
    sign = '−' if q < 0 else ''
    n, d = abs(q.numerator), q.denominator
    top = 'π' if n == 1 else f'{n}π'
    return f'{sign}{top}' if d == 1 else f'{sign}{top}/{d}'


def pi_ticks(ax, lo: float, hi: float, axis: str = 'x', most: int = 6) -> List[float]:
    """Put ticks at multiples of pi (pi/4 ... 1000 pi, at most ``most``) on an axis."""
    span = hi - lo
    steps = [math.pi * s for s in (0.25, 0.5, 1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500,
                                   1000, 2000)]
    step = next((s for s in steps if span / s < most), steps[-1])
    first = math.ceil(lo / step - 1e-9) * step
    ticks = [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]
    labels = [pi_label(t) for t in ticks]
    (ax.set_xticks if axis == 'x' else ax.set_yticks)(ticks, labels)
    return ticks


def save(fig: Figure, stem: str, formats: Sequence[str] = DEFAULT_FORMATS,
         dpi: int = DEFAULT_DPI) -> List[str]:
    """Write the figure as ``stem.<format>`` for each format; return the paths."""
    os.makedirs(os.path.dirname(os.path.abspath(stem)), exist_ok=True)
    paths = []
    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f'unknown figure format {fmt!r} (choose from {", ".join(FORMATS)})')
        path = f'{stem}.{fmt}'
        fig.savefig(path, dpi=dpi if fmt == 'png' else None, format=fmt)
        paths.append(path)
    return paths


def parse_formats(text: str) -> tuple:
    """Return the formats of a comma-separated list such as 'png,pdf'; ValueError if unknown."""
    formats = tuple(dict.fromkeys(f.strip().lower() for f in text.split(',') if f.strip()))
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or not formats:
        raise ValueError(f'unknown format {", ".join(unknown) or repr(text)} (choose from '
                         f'{", ".join(FORMATS)}, comma-separated)')
    return formats


__all__ = ['DEFAULT_DPI', 'DEFAULT_FORMATS', 'FORMATS', 'math_text', 'NAMES', 'new_figure',
           'parse_formats', 'pi_label', 'pi_ticks', 'save', 'style', 'SYMBOLS', 'TAU_LABEL',
           'UNITS']
