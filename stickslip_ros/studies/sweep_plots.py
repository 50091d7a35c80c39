"""
Maps and curves of a sweep: stick-slip cycles and their onset over one or two parameters.

A 2-D map colours the stick-slip cycles before the stop (stick phases forced by the
disturbance or begun in the terminal zone are not cycles, ``outcome.classify``), draws the
boundary between stick-slip and sliding as a contour, greys the sliding points and hatches
the invalid and not-run ones, and marks where the paper's figures lie on it.  The onset map
shows how long before the stop the first cycle begins, for the stick-slip points only.
"""

import math
import os
from typing import List

import numpy as np

from stickslip_ros.studies.plot_style import (DEFAULT_DPI, DEFAULT_FORMATS, math_text,
                                              new_figure, save, style)
from stickslip_ros.studies.runs import law_label
from stickslip_ros.studies.scenarios import list_scenarios, load_scenario
from stickslip_ros.studies.sweep import caveats, point_setup, stability_line, SweepResult

AXIS_LABELS = {
    'D': 'internal damping D', 'D_star': 'friction slope D*',
    'a': 'drive deceleration a', 'u': 'harmonic amplitude u', 'alpha': 'frequency ratio α',
    'eta0': 'drive velocity η₀′ at the stop of m [π]',
}
SYMBOL = {'D': 'D', 'D_star': 'D*', 'a': 'a', 'u': 'u', 'alpha': 'α', 'eta0': 'η₀′'}
_SCALE = {'eta0': math.pi}


def _axis(name, values):
    return np.asarray(values, float) / _SCALE.get(name, 1.0)


def paper_points(sweep: SweepResult) -> List[tuple]:
    """
    Return (label, coordinates) of the shipped scenarios' runs that lie on the sweep's map.

    A run lies on it when its parameters and disturbance equal the sweep's base in everything
    but the swept parameters (a swept D* makes the law custom, so laws II and IV of the same
    rho share the D* map).
    """
    base = point_setup(sweep.case, sweep.law, {})
    found = []
    for path in list_scenarios():
        scenario = load_scenario(path)
        for case in scenario.paper_cases:
            for law in scenario.laws:
                p = case.parameters(law)
                coords = []
                for name in sweep.names:
                    if name == 'eta0':
                        d = case.disturbance
                        coords.append(getattr(d, 'drive_velocity', None))
                    else:
                        coords.append(getattr(p, name))
                if any(c is None for c in coords):
                    continue
                try:
                    setup = point_setup(sweep.case, sweep.law, dict(zip(sweep.names, coords)))
                except ValueError:
                    continue
                if setup.params.replace(law='custom') != p.replace(law='custom') or \
                        case.perturbation_for(law) != sweep.case.perturbation_for(sweep.law) or \
                        ('eta0' not in sweep.names
                         and tuple(case.disturbances()) != base.disturbances):
                    continue
                inside = all(min(v) - 1e-12 <= c <= max(v) + 1e-12
                             for c, v in zip(coords, sweep.values))
                if inside:
                    several = len(scenario.laws) > 1
                    label = f'Fig. {scenario.figure}' + (f' ({law})' if several else '')
                    found.append((label, tuple(coords)))
    return found


def _title(sweep: SweepResult, what: str) -> str:
    varied = ' and '.join(SYMBOL[n] for n in sweep.names)
    p = sweep.case.parameters(sweep.law)
    law = law_label(sweep.law, p) if 'D_star' not in sweep.names else \
        f'law {sweep.law} with D* varied (ρ = {p.rho:g})'
    fixed = ', '.join(f'{k} = {getattr(p, k):g}' for k in ('a', 'u', 'D')
                      if k not in sweep.names)
    return (f'{what}: {varied} varied\n{law} of Fig. {sweep.scenario.figure}'
            f'{" case " + sweep.case.key if sweep.case.key else ""} ({fixed})')


def _mark(ax, sweep, points):
    for label, coords in points:
        xy = [c / _SCALE.get(n, 1.0) for c, n in zip(coords, sweep.names)]
        if len(xy) == 1:
            ax.axvline(xy[0], color='tab:red', lw=0.8, ls=':')
            ax.annotate(label, (xy[0], 1.0), xycoords=('data', 'axes fraction'),
                        xytext=(2, -2), textcoords='offset points', va='top', fontsize=6.5,
                        color='tab:red')
        else:
            ax.plot(*xy, marker='o', ms=4, mfc='none', mec='tab:red', mew=1.0)
            ax.annotate(label, xy, xytext=(4, 3), textcoords='offset points', fontsize=6.5,
                        color='tab:red')


def _boundary(ax, sweep, handles=None):
    line = stability_line(sweep)
    if line is None:
        return
    x, y = line
    label = 'stability in the small (eigenvalues)'
    if y is None:
        ax.axvline(x[0], color='tab:blue', lw=1.0, ls='--', label=label)
    else:
        ax.plot(x / _SCALE.get(sweep.names[0], 1.0), y / _SCALE.get(sweep.names[1], 1.0),
                color='tab:blue', lw=1.0, ls='--', label=label)
    if handles is not None:
        from matplotlib.lines import Line2D
        handles.append(Line2D([], [], color='tab:blue', lw=1.0, ls='--', label=label))


def _footnote(fig, sweep):
    notes = caveats(sweep)
    if notes:
        import textwrap
        lines = textwrap.wrap('Note: ' + ' '.join(notes), 110)
        height = (0.02 + 0.11 * len(lines)) / fig.get_figheight()
        fig.get_layout_engine().set(rect=(0.0, height, 1.0, 1.0 - height))
        fig.text(0.01, 0.01, '\n'.join(lines), fontsize=6.5, va='bottom', ha='left',
                 color='0.25')


def _map(sweep, data, label, cmap, title, stem, formats, dpi, points):
    x = _axis(sweep.names[0], sweep.values[0])
    y = _axis(sweep.names[1], sweep.values[1])
    outcome = sweep.outcome.T
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    with style():
        fig = new_figure(5.2, 4.0)
        ax = fig.subplots()
        grey = np.where(outcome == 'sliding', 0.0, np.nan)
        ax.pcolormesh(x, y, grey, shading='nearest', cmap=ListedColormap(['0.85']))
        missing = np.where(np.isin(outcome, ('invalid', 'not_run')), 0.0, np.nan)
        if np.isfinite(missing).any():
            ax.pcolor(x, y, np.ma.masked_invalid(missing), shading='nearest', hatch='////',
                      cmap=ListedColormap(['white']), edgecolor='0.6', lw=0.0)
        shown = np.where(outcome == 'stick_slip', data.T, np.nan)
        mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(shown), shading='nearest', cmap=cmap)
        fig.colorbar(mesh, ax=ax, label=label)
        slip = (outcome == 'stick_slip').astype(float)
        if min(slip.shape) > 1 and 0 < slip.sum() < slip.size:
            ax.contour(x, y, slip, levels=[0.5], colors='black', linewidths=1.0)
        _mark(ax, sweep, points)
        handles = [Patch(color='0.85', label='sliding (no stick-slip cycle)')]
        if np.isfinite(missing).any():
            handles.append(Patch(facecolor='white', edgecolor='0.6', hatch='////',
                                 label='invalid or not run (see CSV)'))
        if min(slip.shape) > 1:
            from matplotlib.lines import Line2D
            handles.append(Line2D([], [], color='black', lw=1.0,
                                  label='boundary stick-slip / sliding'))
        _boundary(ax, sweep, handles)
        ax.legend(handles=handles, loc='upper center', bbox_to_anchor=(0.5, -0.16),
                  ncols=2, frameon=False)
        ax.set_xlabel(AXIS_LABELS[sweep.names[0]])
        ax.set_ylabel(AXIS_LABELS[sweep.names[1]])
        ax.set_title(math_text(title))
        _footnote(fig, sweep)
        paths = save(fig, stem, formats, dpi)
    return paths


def _curve(sweep, title, stem, formats, dpi, points):
    x = _axis(sweep.names[0], sweep.values[0])
    outcome = sweep.outcome
    with style():
        fig = new_figure(5.2, 4.2)
        top, bottom = fig.subplots(2, 1, sharex=True)
        top.plot(x, sweep.n_cycles, 'o-', ms=3, color='black', label='stick-slip cycles')
        top.plot(x, sweep.n_stick, 's--', ms=2.5, color='0.5', lw=0.6,
                 label='stick phases (all)')
        top.set_ylabel('count before the stop')
        onset = -sweep.cycle_onset / math.pi
        bottom.plot(x, onset, 'o-', ms=3, color='black')
        bottom.set_ylabel('first cycle before the stop [π]')
        for ax in (top, bottom):
            bad = np.isin(outcome, ('invalid', 'not_run'))
            if bad.any():
                ax.plot(x[bad], np.zeros(bad.sum()), 'x', color='tab:red', ms=4,
                        label='invalid / not run' if ax is top else None)
            _mark(ax, sweep, points)
            _boundary(ax, sweep)
            ax.grid(alpha=0.3, lw=0.4)
        top.legend(frameon=False, loc='center right')
        bottom.set_xlabel(AXIS_LABELS[sweep.names[0]])
        top.set_title(math_text(title))
        _footnote(fig, sweep)
        paths = save(fig, stem, formats, dpi)
    return paths


def plot_sweep(sweep: SweepResult, out_dir: str, formats=DEFAULT_FORMATS,
               dpi: int = DEFAULT_DPI) -> List[str]:
    """Draw the sweep's maps (2-D) or curves (1-D); return the files written."""
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.join(out_dir, f'sweep_{"_".join(sweep.names)}')
    points = paper_points(sweep)
    if len(sweep.names) == 1:
        return _curve(sweep, _title(sweep, 'Stick-slip cycles before the stop'), stem,
                      formats, dpi, points)
    paths = _map(sweep, sweep.n_cycles, 'stick-slip cycles before the stop', 'viridis',
                 _title(sweep, 'Stick-slip cycles before the stop'), f'{stem}_cycles',
                 formats, dpi, points)
    paths += _map(sweep, -sweep.cycle_onset / math.pi, 'first cycle before the stop [π]',
                  'magma', _title(sweep, 'Onset of stick-slip'), f'{stem}_onset', formats,
                  dpi, points)
    return paths


__all__ = ['AXIS_LABELS', 'paper_points', 'plot_sweep']
