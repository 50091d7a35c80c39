"""
The figures as a journal takes them: the paper's panels, pi ticks, one label per axis.

No text over the data, zoomed rows where the stick-slip is small, every format asked for.

The figures are built in memory (``plots.build``) and their artists inspected; the files are
checked for their formats.
"""

import math
import re

import pytest

from stickslip_ros.studies.plot_style import math_text, new_figure, pi_label, pi_ticks
from stickslip_ros.studies.plots import build, plot_scenario
from stickslip_ros.studies.runs import run_scenario
from stickslip_ros.studies.scenarios import load_scenario

PI_TICK = re.compile(r'^(0|−?\d*π(/\d+)?)$')


@pytest.fixture(scope='module')
def fig11():
    """Fig. 11's runs: the paper's (a = -0.01) and the reference (a = -0.001)."""
    return run_scenario(load_scenario('fig11_coulomb_large_deceleration'), dt=0.25)


def _texts(fig):
    return [t.get_text() for t in fig.texts]


@pytest.mark.parametrize('value, label', [(0.0, '0'), (math.pi / 2, 'π/2'), (math.pi, 'π'),
                                          (1.5 * math.pi, '3π/2'), (300 * math.pi, '300π'),
                                          (-math.pi / 4, '−π/4')])
def test_pi_labels(value, label):
    assert pi_label(value) == label


@pytest.mark.parametrize('lo, hi, step', [(0.0, 300 * math.pi + 60, 100 * math.pi),
                                          (2100 * math.pi, 2400 * math.pi + 60, 100 * math.pi),
                                          (0.0, 3.0, math.pi / 4), (0.0, 40.0, 5 * math.pi)])
def test_pi_ticks_are_multiples_of_pi_at_most_six(lo, hi, step):
    ax = new_figure(3, 2).subplots()
    ticks = pi_ticks(ax, lo, hi)
    assert 2 <= len(ticks) <= 6 and ticks[1] - ticks[0] == pytest.approx(step)
    assert all(PI_TICK.match(t.get_text()) for t in ax.get_xticklabels())


def test_math_text_writes_every_symbol_one_way():
    assert math_text("xi2' := 0 at eta0' = 0.15 pi, D* = -0.02, rho = 1") == \
        'ξ₂′ := 0 at η₀′ = 0.15π, D* = −0.02, ρ = 1'
    assert math_text('M -> 0, K -> inf') == 'M → 0, K → ∞'
    assert math_text('a pie for pirates') == 'a pie for pirates'


def test_fig11_is_one_run_in_panels_a_and_b_with_a_zoomed_row(fig11):
    paper = [r for r in fig11.runs if not r.case.reference]
    fig = build(paper, ['xi2_dot', 'contact_force'], ['(a) velocity', '(b) contact force'],
                'Fig. 11')
    axes = fig.axes
    # one run (a = -0.01) in both columns, each with the full window and a zoom on the
    # stick-slip that fills only a corner of it
    assert len(axes) == 4 and {'(a) velocity', '(b) contact force'} <= set(_texts(fig))
    full, zoom = axes[0], axes[1]
    assert full.get_xlim() == pytest.approx(paper[0].case.window)
    lo, hi = zoom.get_xlim()
    onset = paper[0].case.tau_stop + paper[0].stats.cycle_onset
    span = full.get_xlim()[1] - full.get_xlim()[0]
    assert lo < onset < hi < full.get_xlim()[1] and hi - lo < 0.3 * span
    assert 'zoom' in zoom.get_title(loc='left')
    assert 'a = −0.01' in full.get_title(loc='left')


def test_every_axes_has_one_y_label_ticks_in_pi_and_its_title_above_the_data(fig11):
    fig = build(fig11.runs, ['xi2_dot', 'contact_force'], ['(a)', '(b)'], 'Fig. 11')
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        assert ax.get_ylabel() in ('ξ₂′', 'F')
        assert all(PI_TICK.match(t.get_text()) for t in ax.get_xticklabels() if t.get_text())
        box = ax.get_window_extent(renderer)
        title = ax.title if ax.title.get_text() else ax._left_title
        assert title.get_window_extent(renderer).y0 >= box.y1 - 1     # above, not over
        assert not ax.texts                                          # no text inside
    # no figure-level y label beside the axes' own
    assert not [t for t in fig.texts if t.get_rotation() == 90]
    # singular and plural
    titles = ' '.join(ax.get_title(loc='left') for ax in fig.axes)
    assert re.search(r'\b1 stick phase\b', titles) and not re.search(r'\b1 stick phases', titles)


def test_contact_force_axes_do_not_blow_up_a_step_of_a(fig11):
    fig = build(fig11.runs[:1], ['contact_force'], [''], 'F')
    lo, hi = fig.axes[0].get_ylim()
    assert hi - lo >= 0.05


def test_the_reference_run_is_a_figure_of_its_own_and_says_so(fig11, tmp_path):
    paths = plot_scenario(fig11, str(tmp_path), formats=('png', 'pdf', 'svg'), dpi=60)
    names = sorted(p.split('/')[-1] for p in paths)
    assert names == sorted(f'fig11_coulomb_large_deceleration{suffix}.{fmt}'
                           for suffix in ('', '_reference') for fmt in ('png', 'pdf', 'svg'))
    for path in paths:
        head = open(path, 'rb').read(400)
        assert {'png': b'\x89PNG', 'pdf': b'%PDF-', 'svg': b'<?xml'}[path[-3:]] in head
    svg = (tmp_path / 'fig11_coulomb_large_deceleration_reference.svg').read_text('utf-8')
    assert 'Reference run, not in the paper' in svg
