"""
The paper's figures: a scenario's runs drawn as the paper lays them out.

* A scenario with ``panels`` (Figs. 6, 7, 8, 11, 12) is one figure with a column per panel,
  (a) velocity, (b) contact force, and a row per law;
* otherwise each quantity is its own figure (Figs. 4 and 5, 9 and 10) with a row per law or
  per case (Figs. 3 and 13: the cases are the panels);
* quantities the paper does not show (``extra_quantities``) are drawn too and say so;
* reference runs (``reference: true`` cases, e.g. Fig. 11's a = -0.001) go into a figure of
  their own, titled as not in the paper.

Each axes has its quantity's symbol as y-label, ticks at multiples of pi, limits fitted to the
data, and its run named above it.  Where the stick-slip fills only a small corner of a run's
axes (Fig. 11a) a zoomed row follows it.
"""

import math
import os
from typing import List, Sequence

import numpy as np

from stickslip_ros.studies.outcome import plural
from stickslip_ros.studies.plot_style import (DEFAULT_DPI, DEFAULT_FORMATS, math_text, NAMES,
                                              new_figure, pi_ticks, save, style, SYMBOLS,
                                              TAU_LABEL, UNITS)
from stickslip_ros.studies.runs import LawRun, ScenarioResult

# A run gets a zoomed row when its stick-slip covers less than this fraction of its axes
# (fraction of the window's time times fraction of the value range).
ZOOM_AREA = 0.1
ROW_HEIGHT = 1.25       # inches per row of axes
WIDTH = 7.0             # a journal's full text width, inches


def _stop_and_disturbances(r: LawRun):
    taus = [(r.case.tau_stop, 'stop')]
    taus += [(d.time(r.params), 'disturbance') for d in r.case.disturbances()]
    return taus


def _zoom_range(r: LawRun, tr, quantities: Sequence[str]):
    """Return the (lo, hi) tau range to zoom into, or None when the stick-slip is visible."""
    onset = r.stats.cycle_onset
    if not math.isfinite(onset):
        return None
    lo, hi = r.case.window
    start, stop = r.case.tau_stop + onset, r.case.tau_stop
    inside = (tr['tau'] >= start) & (tr['tau'] <= stop)
    for q in quantities:
        y = tr[q]
        span = np.ptp(y) or 1.0
        area = (stop - start) / (hi - lo) * np.ptp(y[inside]) / span
        if area < ZOOM_AREA:
            margin = 0.05 * (stop - start) + 5.0
            return max(lo, start - margin), min(hi, stop + margin)
    return None


# The y-range of an axes fits its data, but no tighter than this: a change of 0.001 R_S (the
# contact force's step at the stop of Fig. 5) must not fill an axes and look like a jump.
MIN_SPAN = {'contact_force': 0.05}


def _limits(y, quantity, margin=0.06):
    lo, hi = float(np.min(y)), float(np.max(y))
    pad = margin * (hi - lo) if hi > lo else max(abs(hi) * 0.05, 1e-3)
    lo, hi = lo - pad, hi + pad
    short = MIN_SPAN.get(quantity, 0.0) - (hi - lo)
    if short > 0.0:
        lo, hi = lo - short / 2, hi + short / 2
    return lo, hi


def _draw_axes(ax, r: LawRun, tr, quantity: str, tau_range, title: str, last: bool):
    lo, hi = tau_range
    keep = (tr['tau'] >= lo) & (tr['tau'] <= hi)
    tau, y = tr['tau'][keep], tr[quantity][keep]
    ax.plot(tau, y, color='black', lw=0.6)
    ax.set_xlim(lo, hi)
    ylim = _limits(y, quantity) if len(y) else (-1.0, 1.0)
    for level, colour in ((0.0, '0.75'), (-1.0, '0.55'), (1.0, '0.55')):
        if ylim[0] < level < ylim[1] and (quantity == 'contact_force' or level == 0.0):
            ax.axhline(level, color=colour, lw=0.5, zorder=0)
    for tau_mark, kind in _stop_and_disturbances(r):
        if lo <= tau_mark <= hi:
            ax.axvline(tau_mark, color='tab:blue' if kind == 'stop' else 'tab:red',
                       ls='--' if kind == 'stop' else ':', lw=0.8)
    ax.set_ylim(*ylim)
    ax.set_ylabel(SYMBOLS[quantity])
    pi_ticks(ax, lo, hi)
    if title:
        ax.set_title(title, loc='left', fontsize=7.0)
    if last:
        ax.set_xlabel(TAU_LABEL)


DRIVE = ('eta', 'eta_dot')     # quantities of the drive alone: no law, no stick counts


def _run_title(r: LawRun, full: bool, drive_only: bool = False) -> str:
    if drive_only:
        return math_text(r.case.label or 'drive') + '\n'
    if not full:
        return math_text(r.label) + '\n'    # two lines as in the first column
    s = r.stats
    counts = (f'{plural(s.n_stick, "stick phase")} before the stop, '
              f'{plural(s.n_cycles, "stick-slip cycle")}: {s.outcome.replace("_", "-")}')
    return f'{math_text(r.label)}\n{counts}'


def _legend(fig, runs, bottom):
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], color='tab:blue', ls='--', lw=0.8,
                      label='drive stop τₛ = −v/a')]
    if any(r.case.disturbances() for r in runs):
        handles.append(Line2D([], [], color='tab:red', ls=':', lw=1.0,
                              label='sudden disturbance'))
    fig.legend(handles=handles, loc='lower center', bbox_to_anchor=(0.5, bottom),
               ncols=len(handles), frameon=False)


# The layout in inches (a fixed grid: faster than matplotlib's constrained layout and the
# same for every figure).
_TITLE_LINE = 0.17      # a line of the figure title
_HEADING = 0.24         # a column heading
_RUN_TITLE = 0.38       # two lines of a run's title above its axes
_AXES = 0.9             # the axes
_TICKS = 0.2            # tick labels below the axes
_XLABEL = 0.18          # the tau label below the last axes
_LEGEND = 0.3
_LEFT, _RIGHT, _GAP = 0.62, 0.12, 0.82


def _wrap(text: str, width: int) -> List[str]:
    import textwrap
    return [line for part in text.split('\n') for line in textwrap.wrap(part, width)] or ['']


def draw(runs: Sequence[LawRun], columns: Sequence[str], column_titles: Sequence[str],
         title: str, stem: str, formats=DEFAULT_FORMATS, dpi=DEFAULT_DPI) -> List[str]:
    """Draw ``runs`` (rows) by ``columns`` (quantities) into one figure; return its files."""
    with style():
        return save(build(runs, columns, column_titles, title), stem, formats, dpi)


def build(runs: Sequence[LawRun], columns: Sequence[str], column_titles: Sequence[str],
          title: str):
    """Return the Figure of ``runs`` (rows) by ``columns`` (quantities), not yet saved."""
    trajectories = {id(r): r.trajectory() for r in runs}
    rows = []
    for r in runs:
        rows.append((r, r.case.window))
        zoom = _zoom_range(r, trajectories[id(r)], columns)
        if zoom is not None:
            rows.append((r, zoom))
    lines = _wrap(title, 100)
    heading = _HEADING if len(columns) > 1 else 0.0
    row = _RUN_TITLE + _AXES + _TICKS
    top = 0.08 + _TITLE_LINE * len(lines) + heading
    height = top + row * len(rows) + _XLABEL + _LEGEND
    ncol = len(columns)
    col_width = (WIDTH - _LEFT - _RIGHT - _GAP * (ncol - 1)) / ncol
    with style():
        fig = new_figure(WIDTH, height, layout=None)
        fig.suptitle('\n'.join(math_text(line) for line in lines), y=1 - 0.06 / height,
                     va='top')
        for k, (quantity, heading_text) in enumerate(zip(columns, column_titles)):
            left = _LEFT + k * (col_width + _GAP)
            if heading:
                fig.text((left + col_width / 2) / WIDTH,
                         1 - (top - heading / 2) / height, heading_text, ha='center',
                         va='center', fontsize=8.0)
            for i, (r, tau_range) in enumerate(rows):
                y_top = top + i * row + _RUN_TITLE
                ax = fig.add_axes([left / WIDTH, 1 - (y_top + _AXES) / height,
                                   col_width / WIDTH, _AXES / height])
                zoomed = tau_range != r.case.window
                label = 'zoom into the stick-slip\n' if zoomed else _run_title(
                    r, k == 0, all(q in DRIVE for q in columns))
                _draw_axes(ax, r, trajectories[id(r)], quantity, tau_range, label,
                           i == len(rows) - 1)
        _legend(fig, runs, 0.04 / height)
    return fig


def _column_title(quantity: str, letter: str = '', added: bool = False) -> str:
    head = f'({letter}) ' if letter else ''
    tail = ' (not in the paper)' if added else ''
    return f'{head}{NAMES[quantity]} [{UNITS[quantity]}]{tail}'


def plot_scenario(result: ScenarioResult, out_dir: str, formats=DEFAULT_FORMATS,
                  dpi: int = DEFAULT_DPI) -> List[str]:
    """Draw a scenario's figures (module docstring); return the files written."""
    sc = result.scenario
    os.makedirs(out_dir, exist_ok=True)
    paper = [r for r in result.runs if not r.case.reference]
    reference = [r for r in result.runs if r.case.reference]
    paths = []
    if sc.panels:
        columns = list(sc.panels) + list(sc.extra_quantities)
        headings = [_column_title(q, sc.panels[q]) for q in sc.panels] + \
            [_column_title(q, added=True) for q in sc.extra_quantities]
        caption = math_text(sc.captions.get(next(iter(sc.panels)), sc.title))
        paths += draw(paper, columns, headings, f'Fig. {sc.figure}: {caption}',
                      os.path.join(out_dir, sc.name), formats, dpi)
    else:
        numbers = sc.figure_numbers
        own = len(numbers) == len(sc.quantities)
        for i, q in enumerate(sc.quantities):
            number = numbers[i] if own else sc.figure
            caption = math_text(sc.captions.get(q, sc.title))
            paths += draw(paper, [q], [''], f'Fig. {number}: {caption}\n'
                          f'{_column_title(q)}', os.path.join(out_dir, f'{sc.name}_{q}'),
                          formats, dpi)
        for q in sc.extra_quantities:
            paths += draw(paper, [q], [''], f'Not in the paper: the runs of Fig. {sc.figure}, '
                          f'{_column_title(q)}', os.path.join(out_dir, f'{sc.name}_{q}'),
                          formats, dpi)
    if reference:
        columns = list(sc.quantities) + list(sc.extra_quantities)
        headings = [_column_title(q) for q in columns]
        paths += draw(reference, columns, headings,
                      f'Reference run, not in the paper (beside Fig. {sc.figure}): '
                      + math_text(reference[0].case.title),
                      os.path.join(out_dir, f'{sc.name}_reference'), formats, dpi)
    return paths


def plot_stability(D_star, D_crit, stem: str, point=None, paper_point=None,
                   formats=DEFAULT_FORMATS, dpi: int = DEFAULT_DPI) -> List[str]:
    """Plot the curve D(D*) where the trivial solution of eq. (8) loses stability."""
    with style():
        fig = new_figure(4.5, 3.4)
        ax = fig.subplots()
        ax.fill_between(D_star, 0.0, D_crit, color='tab:red', alpha=0.15,
                        label='unstable in the small (growth rate > 0)')
        ax.plot(D_star, D_crit, color='black', lw=1.2, label='stability boundary (eigenvalues)')
        ax.plot(D_star, D_star, color='0.5', lw=0.8, ls='--', label='D = D*')
        if point is not None:
            ax.plot(*point, 'o', color='tab:blue', ms=4,
                    label=f'D* = {point[0]:g}: D = {point[1]:.5f}')
        if paper_point is not None:
            ax.plot(*paper_point, 'x', color='tab:red', ms=6,
                    label=f'paper: D = {paper_point[1]:g} (section 8)')
        ax.set_xlabel('friction slope D* = C/(2mω₀)')
        ax.set_ylabel('internal damping D = d/(2mω₀)')
        ax.set_title('Law III (ρ = 1): the trivial solution is stable in the small above '
                     'the curve')
        ax.set_xlim(float(np.min(D_star)), float(np.max(D_star)))
        ax.set_ylim(0.0, float(np.max(D_crit)) * 1.05 or 1.0)
        ax.legend(loc='upper left', frameon=False)
        ax.grid(alpha=0.3, lw=0.4)
        paths = save(fig, stem, formats, dpi)
    return paths


__all__ = ['build', 'draw', 'plot_scenario', 'plot_stability']
