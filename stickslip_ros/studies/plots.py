"""
Figures in the paper's form, drawn with matplotlib's Agg backend (no display needed).

Every axis carries the paper's symbol and says that the quantities are dimensionless
(section 3: tau = omega0 t, xi = x/X0, forces in units of the static threshold R_S).
The object-oriented API is used with an explicit Agg canvas, so nothing depends on (or
changes) pyplot's global backend.
"""

import math
import os

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np


LABELS = {
    'xi2_dot': r"$\xi_2'$  (velocity of $m$, dimensionless)",
    'contact_force': r'$F$  (contact force / $R_S$)',
    'eta_dot': r"$\eta'$  (drive velocity, dimensionless)",
    'xi1_dot': r"$\xi_1'$  (velocity of $M$, dimensionless)",
    'xi1': r'$\xi_1$  (position of $M$ / $X_0$)',
    'xi2': r'$\xi_2$  (position of $m$ / $X_0$)',
    'eta': r'$\eta$  (drive position / $X_0$)',
}
SHORT = {'xi2_dot': r"$\xi_2'$", 'contact_force': r'$F$', 'eta_dot': r"$\eta'$",
         'xi1_dot': r"$\xi_1'$", 'xi1': r'$\xi_1$', 'xi2': r'$\xi_2$', 'eta': r'$\eta$'}
NAMES = {'xi2_dot': 'velocity', 'contact_force': 'contact force', 'eta_dot': 'drive velocity',
         'xi1_dot': 'velocity of M', 'xi1': 'position of M', 'xi2': 'position of m',
         'eta': 'drive position'}
TAU_LABEL = r'$\tau = \omega_0 t$  (dimensionless time)'


def _figure(width, height):
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _pi_ticks(ax, lo, hi):
    """Label the time axis in multiples of pi when the window is long (as the paper does)."""
    span = hi - lo
    if span < 20 * math.pi:
        return
    step = 50 * math.pi if span > 150 * math.pi else 10 * math.pi
    ticks = np.arange(math.ceil(lo / step) * step, hi + 1e-9, step)
    ax.set_xticks(ticks)
    ax.set_xticklabels([f'{t / math.pi:.0f}' + r'$\pi$' for t in ticks])


def plot_quantity(result, quantity, path, dpi=110, runs=None):
    """One PNG: ``quantity`` versus tau, one panel per law (and case) as in the paper."""
    runs = list(runs if runs is not None else result.runs)
    if not runs:
        raise ValueError('nothing to plot')
    sc = result.scenario
    windows = {r.case.window for r in runs}
    fig = _figure(8.0, 0.6 + 1.75 * len(runs))
    axes = fig.subplots(len(runs), 1, sharex=len(windows) == 1, squeeze=False)[:, 0]
    for ax, r in zip(axes, runs):
        tr = r.trajectory()
        ax.plot(tr['tau'], tr[quantity], lw=0.6, color='black')
        lo, hi = r.case.window
        ax.set_xlim(lo, hi)
        tau_stop = r.case.tau_stop
        if lo <= tau_stop <= hi:
            ax.axvline(tau_stop, color='tab:blue', ls='--', lw=0.8)
        for d in r.case.disturbances():
            tau_d = d.time(r.params)
            if lo <= tau_d <= hi:
                ax.axvline(tau_d, color='tab:red', ls=':', lw=1.0)
        if quantity == 'contact_force':
            ax.axhline(-1.0, color='0.6', lw=0.5)
        ax.axhline(0.0, color='0.8', lw=0.5, zorder=0)
        s = r.stats
        text = r.label
        if quantity != 'eta_dot':
            text += f'  -  {s.n_stick} stick phases before the stop, {s.outcome}'
        ax.text(0.01, 0.95, text, transform=ax.transAxes, va='top', ha='left', fontsize=8,
                bbox={'facecolor': 'white', 'edgecolor': 'none', 'alpha': 0.8, 'pad': 1})
        ax.set_ylabel(SHORT[quantity])
        ax.tick_params(labelsize=8)
        _pi_ticks(ax, lo, hi)
        if len(windows) > 1:
            ax.set_xlabel(TAU_LABEL, fontsize=8)
    axes[-1].set_xlabel(TAU_LABEL)
    fig.suptitle(f'Fig. {sc.figure}: {NAMES[quantity]} versus time - {sc.title}\n'
                 r'(dashed: drive stop $\tau_s = -v/a$; dotted: sudden disturbance)',
                 fontsize=8)
    fig.text(0.008, 0.5, LABELS[quantity], rotation=90, va='center', ha='left', fontsize=8)
    fig.subplots_adjust(left=0.115, right=0.98, top=1 - 0.5 / fig.get_figheight(),
                        bottom=0.45 / fig.get_figheight(), hspace=0.5 if len(windows) > 1
                        else 0.12)
    _save(fig, path, dpi)
    return path


def plot_scenario(result, out_dir, dpi=110, prefix=None):
    """PNG files of a scenario's quantities (one per quantity); returns their paths."""
    os.makedirs(out_dir, exist_ok=True)
    prefix = prefix or result.scenario.name
    paths = []
    for quantity in result.scenario.quantities:
        path = os.path.join(out_dir, f'{prefix}_{quantity}.png')
        paths.append(plot_quantity(result, quantity, path, dpi=dpi))
    return paths


def plot_stability(D_star, D_crit, path, point=None, paper_point=None, dpi=110):
    """Plot the curve D(D*) where the trivial solution of eq. (8) loses stability."""
    fig = _figure(6.0, 4.2)
    ax = fig.subplots()
    ax.fill_between(D_star, 0.0, D_crit, color='tab:red', alpha=0.15,
                    label='unstable in the small (growth rate > 0)')
    ax.plot(D_star, D_crit, color='black', lw=1.2, label='stability boundary (eigenvalues)')
    ax.plot(D_star, D_star, color='0.5', lw=0.8, ls='--', label='D = D*')
    if point is not None:
        ax.plot(*point, 'o', color='tab:blue', label=f'D* = {point[0]:g}: D = {point[1]:.5f}')
    if paper_point is not None:
        ax.plot(*paper_point, 'x', color='tab:red', ms=8,
                label=f'paper: D = {paper_point[1]:g} (section 8)')
    ax.set_xlabel(r'$D^* = C/(2 m \omega_0)$  (friction slope, dimensionless)')
    ax.set_ylabel(r'$D = d/(2 m \omega_0)$  (internal damping, dimensionless)')
    ax.set_title('Law III: trivial solution stable in the small above the curve', fontsize=9)
    ax.set_xlim(float(np.min(D_star)), float(np.max(D_star)))
    ax.set_ylim(0.0, float(np.max(D_crit)) * 1.05 or 1.0)
    ax.legend(fontsize=7, loc='upper left')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path, dpi)
    return path


SWEEP_LABELS = {
    'D': r'$D$ (internal damping)', 'D_star': r'$D^*$ (friction slope)',
    'a': r'$a$ (drive deceleration)', 'u': r'$u$ (harmonic amplitude)',
    'alpha': r'$\alpha$ (frequency ratio)',
    'eta0': r"$\eta_0'/\pi$ (mean drive velocity at the sudden stop of m)",
}


def _sweep_axis(name, values):
    values = np.asarray(values, float)
    return values / math.pi if name == 'eta0' else values


def plot_sweep(sweep, out_dir, dpi=110):
    """Plot maps (2-D) or curves (1-D) of stick-phase count and onset; return the PNGs."""
    os.makedirs(out_dir, exist_ok=True)
    maps = (('n_stick', 'stick phases before the stop', 'viridis'),
            ('onset', r'stick-slip onset $\tau_{first} - \tau_s$ (dimensionless)', 'magma'))
    paths = []
    title = f'{sweep.scenario.name}, law {sweep.law}' + (
        f' (case {sweep.case.key})' if sweep.case.key else '')
    x = _sweep_axis(sweep.names[0], sweep.values[0])
    for key, label, cmap in maps:
        data = sweep.n_stick if key == 'n_stick' else sweep.onset
        fig = _figure(6.4, 4.6)
        ax = fig.subplots()
        if len(sweep.names) == 1:
            ax.plot(x, data, 'o-', ms=3, lw=1.0, color='black')
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        else:
            y = _sweep_axis(sweep.names[1], sweep.values[1])
            mesh = ax.pcolormesh(x, y, np.asarray(data, float).T, shading='nearest', cmap=cmap)
            bar = fig.colorbar(mesh, ax=ax)
            bar.set_label(label, fontsize=8)
            ax.set_ylabel(SWEEP_LABELS[sweep.names[1]])
        ax.set_xlabel(SWEEP_LABELS[sweep.names[0]])
        ax.set_title(f'{label}\n{title}', fontsize=9)
        fig.tight_layout()
        path = os.path.join(out_dir, f'sweep_{"_".join(sweep.names)}_{key}.png')
        _save(fig, path, dpi)
        paths.append(path)
    return paths


def _save(fig, path, dpi):
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)
    fig.savefig(path, dpi=dpi)
