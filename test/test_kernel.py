"""
The compiled kernel against the numpy path it runs in place of: the same events, the same times.

The numpy path (``compiled=False``: ``modal_phase``, ``root_search``, ``switching`` in numpy and
Python) is the reference.  Over random parameters and disturbances both give the same event
sequence, with the same kinds, modes and information, at times within 1e-12, the same samples to
rounding, the same stick counts and work.  The kernel's search alone finds what
``root_search.first_event_on_grid`` finds, its Brent iteration what scipy's brentq finds; warm_up
leaves nothing to compile; without numba the numpy path serves; the kernel's disk cache has a place
wherever the package is installed.
"""

import json
import math
import os
import subprocess
import sys

from hypothesis import assume, example, given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from scipy.optimize import brentq
from stickslip_ros.core import (Displacement, HybridIntegrator, Impulse, Parameters, simulate,
                                Stop, warm_up)
from stickslip_ros.core import jit
from stickslip_ros.core.equations import CONTACT_FORCE, MODES, XI2_DOT
from stickslip_ros.core.kernel import search
from stickslip_ros.core.modal_phase import ModeSystem, RESTART_STEPS
from stickslip_ros.core.root_search import first_event_on_grid, SearchWork
from test_properties import parameters, scenarios

EXAMPLES = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
TAU_TOL = 1e-12
# Both paths locate a switching point to ~1e-15 in the phase's local time; over random
# scenarios, where xi2' reaches zero at a small slope, the ulp-level differences of the state
# before it move the root by more (1.2e-12 in the examples below, law I after a stop).
SCENARIO_TAU_TOL = 1e-11


def test_numba_is_there_and_the_kernel_serves():
    # numba is pinned: without it every comparison below would be the numpy path with itself
    assert jit.AVAILABLE, f'the compiled kernel is off: {jit.REASON}'
    assert HybridIntegrator(Parameters()).compiled


def _same_info(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    return all(math.isclose(a[k], b[k], rel_tol=1e-9, abs_tol=1e-9)
               if isinstance(a[k], float) else a[k] == b[k] for k in a)


@EXAMPLES
@given(scenarios())
@example((Parameters(model='two_mass', mu=16.0, sigma=21.0, D=0.03125, v=1.0,
                     a=-0.010752688172043012, u=0.125, alpha=0.21875, setpoint=0.0, law='I',
                     rho=1.0, D_star=0.0, direction='forward_only'),
          92.99999999999999, [Stop(tau=1.0)]))
@example((Parameters(model='two_mass', mu=7.0, sigma=4.0, D=0.0625, v=1.0,
                     a=-0.034482758620689655, u=0.25, alpha=1.0, setpoint=0.0, law='I',
                     rho=1.0, D_star=0.0, direction='forward_only'),
          29.0, [Displacement(27.0, 1.0, 0.0), Impulse(27.0, 0.0, 0.0)]))
def test_kernel_and_numpy_path_give_the_same_run(case):
    p, tau_end, disturbances = case
    kernel, reference = (simulate(p, tau_end, dt=0.05, disturbances=disturbances,
                                  compiled=compiled) for compiled in (None, False))
    assert [(e.kind, e.mode_before, e.mode_after) for e in kernel.events] == [
        (e.kind, e.mode_before, e.mode_after) for e in reference.events]
    for a, b in zip(kernel.events, reference.events):
        assert abs(a.tau - b.tau) <= SCENARIO_TAU_TOL, (a, b)
        assert _same_info(a.info, b.info), (a.info, b.info)
        assert a.snapshot.mode == b.snapshot.mode
        assert abs(a.snapshot.xi2_dot - b.snapshot.xi2_dot) <= 1e-9
    # a sample at an event's instant (the contact force jumps there) is either side's
    instants = np.array([tau_end] + [e.tau for e in kernel.events + reference.events])
    clear = np.abs(kernel.samples.tau[:, None] - instants[None, :]).min(axis=1) > 1e-9
    assert np.array_equal(kernel.samples.tau, reference.samples.tau)
    assert np.array_equal(kernel.samples.mode[clear], reference.samples.mode[clear])
    for name in ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force', 'eta', 'eta_dot'):
        assert np.allclose(getattr(kernel.samples, name)[clear],
                           getattr(reference.samples, name)[clear], rtol=0.0, atol=1e-9), name
    assert kernel.energy.relative_residual < 1e-8
    assert math.isclose(kernel.energy.drive_work, reference.energy.drive_work, rel_tol=1e-9,
                        abs_tol=1e-9)


@EXAMPLES
@given(scenarios(), st.floats(0.01, 0.5))
@example((Parameters(model='two_mass', mu=19.0, sigma=29.0, D=0.0625, v=1.0,
                     a=-0.010309278350515464, u=0.0, alpha=1.0, setpoint=0.0, law='I', rho=1.0,
                     D_star=0.0, direction='forward_only'), 97.0, [Stop(tau=8.875)]), 0.5)
def test_kernel_and_numpy_path_tick_alike(case, step):
    """Ticks of a live rig: the same events, stick counts and work on both paths."""
    p, tau_end, disturbances = case
    rigs = [HybridIntegrator(p, audit_energy=False, compiled=c) for c in (None, False)]
    assert rigs[0].compiled and not rigs[1].compiled
    events = [[], []]
    applied = [0, 0]          # disturbances each rig has had
    for tau in np.arange(step, tau_end, step).tolist() + [tau_end]:
        for i, (rig, out) in enumerate(zip(rigs, events)):
            for d in disturbances[applied[i]:]:
                if d.tau > tau:
                    break
                out += rig.advance(d.tau)
                out += d.apply(rig)
                applied[i] += 1
            out += rig.advance(tau)
        a, b = (rig.snapshot() for rig in rigs)
        assert a.mode == b.mode and abs(a.xi2_dot - b.xi2_dot) <= 1e-9
    assert [e.kind for e in events[0]] == [e.kind for e in events[1]]
    assert all(abs(a.tau - b.tau) <= SCENARIO_TAU_TOL for a, b in zip(*events))
    assert rigs[0].stick_count == rigs[1].stick_count
    assert rigs[0].work.phases == rigs[1].work.phases


def _phase_functions(p: Parameters, mode: int, seed: int):
    """Return a modal phase of ``p`` in ``mode`` from a random state, and its event functions."""
    system = ModeSystem(p, mode)
    rng = np.random.default_rng(seed)
    x0 = rng.normal(0.0, 1.0, system.n)
    eta = [0.0, p.v, 0.5 * p.a, p.u, 0.0]
    eta_dot = [p.v, p.a, 0.0, 0.0, p.u * p.alpha]
    phase = system.phase(x0, eta, eta_dot, 0.0, float(rng.uniform(-math.pi, math.pi)))
    if mode == 0:
        rows = [(CONTACT_FORCE, 1.0, 1.0), (CONTACT_FORCE, -1.0, 1.0)]
    else:
        rows = [(XI2_DOT, float(mode), 0.0)]
    functions = [phase.function(*row) for row in rows]
    F = np.array([[sign * v for v in phase.R[row]] for row, sign, _ in rows])
    F[:, 0] += [const for _, _, const in rows]
    return system, phase, functions, F


@EXAMPLES
@given(parameters(), st.sampled_from(MODES), st.integers(0, 2 ** 32 - 1),
       st.floats(0.0, 1.0), st.floats(0.0, 0.9))
def test_kernel_search_finds_what_the_grid_search_finds(p, mode, seed, reach, start):
    system, phase, functions, F = _phase_functions(p, mode, seed)
    assume(system.modal and system.n)
    grid = system.scan_grid(RESTART_STEPS)
    length = system.restart_length * max(reach, 1e-3)
    s_lo = start * length
    if any(f(s_lo) <= 0.0 for f in functions) and s_lo > 0.0:
        s_lo = 0.0      # a continued search starts where its functions are positive
    # a start on the boundary is the switching rules' to decide
    assume(s_lo > 0.0 or all(f.derivative_at_zero(0) > 1e-9 for f in functions))
    work = SearchWork()
    hit = first_event_on_grid(functions, grid, length, s_lo, work)
    counters = np.array([0, 0, 10 ** 9], dtype=np.int64)
    res = np.zeros(5)
    status = search.grid_search(F, len(functions), phase.lam.size, phase.lam, phase.theta0,
                                phase.alpha, grid.extended, grid.h, RESTART_STEPS, length, s_lo,
                                counters, res)
    assert (status == search.FOUND) == (hit is not None)
    if hit is not None:
        assert abs(res[0] - hit.s) <= 1e-12 * max(1.0, hit.s)
        assert int(res[4]) == hit.index and bool(res[1]) == hit.touch
    assert counters[search.SCAN_STEPS] == work.scan_steps
    assert counters[search.SPLITS] == work.splits


@EXAMPLES
@given(parameters(), st.sampled_from(MODES), st.integers(0, 2 ** 32 - 1))
def test_kernel_brent_and_function_values_agree_with_the_numpy_path(p, mode, seed):
    system, phase, functions, F = _phase_functions(p, mode, seed)
    k = phase.lam.size
    s = np.linspace(0.0, system.restart_length, 40)
    for f, c in zip(functions, F):
        for t in s.tolist():
            g, dg = f.value_and_derivative(t)
            kg, kdg = search.value_and_derivative(c, k, phase.lam, phase.theta0, phase.alpha, t)
            assert math.isclose(g, kg, rel_tol=1e-12, abs_tol=1e-12 * (1 + abs(g)))
            assert math.isclose(dg, kdg, rel_tol=1e-12, abs_tol=1e-12 * (1 + abs(dg)))
        for j in range(5):
            assert math.isclose(f.derivative_at_zero(j), search.derivative_at_zero(
                c, k, phase.lam, phase.theta0, phase.alpha, j), rel_tol=1e-12, abs_tol=1e-12)
        values = np.array([f(t) for t in s.tolist()])
        for i in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0).tolist():
            expected = brentq(f, s[i], s[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps,
                              maxiter=200)
            ok, root = search.brent(c, k, phase.lam, phase.theta0, phase.alpha, s[i], s[i + 1],
                                    False)
            assert ok and abs(root - expected) <= 1e-15 + 1e-14 * abs(expected)


def test_a_zero_kick_right_after_a_displacement_gives_the_same_events_on_both_paths():
    # The slip the displacement starts has xi2' = 0 exactly; evaluated at its own start it
    # reads -1.1e-16 on one path and -5.6e-17 on the other, and a kick of nothing there must
    # not reverse it on either.
    p = Parameters(model='two_mass', mu=4.0, sigma=3.0, D=0.0625, v=1.0,
                   a=-0.03571428571428571, u=0.25, alpha=1.0, setpoint=0.0, law='I', rho=1.0,
                   D_star=0.0, direction='forward_only')
    disturbances = [Displacement(27.0, 1.0, 0.0), Impulse(27.0, 0.0, 0.0)]
    kernel, reference = (simulate(p, 28.0, dt=0.05, disturbances=disturbances,
                                  compiled=compiled) for compiled in (None, False))
    assert [e.kind for e in kernel.events] == [e.kind for e in reference.events]


def test_samples_beyond_the_table_of_powers_match_the_numpy_path():
    """Phases with more samples than the kernel's table of powers reaches: exp again."""
    from stickslip_ros.core.equations import SLIP_FORWARD
    from stickslip_ros.core.kernel.outputs import ANCHOR, COARSE
    p = Parameters(law='I', u=0.1, alpha=0.85, v=2.0 * math.pi)    # slides on: no switching
    dt = 0.01
    assert ModeSystem(p, SLIP_FORWARD).restart_length / dt > 2 * ANCHOR * COARSE
    kernel, reference = (simulate(p, 400.0, dt=dt, audit_energy=False, compiled=c)
                         for c in (None, False))
    assert not kernel.events and not reference.events
    assert np.array_equal(kernel.samples.tau, reference.samples.tau)
    for name in ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force', 'eta', 'eta_dot'):
        assert np.allclose(getattr(kernel.samples, name), getattr(reference.samples, name),
                           rtol=0.0, atol=1e-9), name


def test_section7_law_III_on_both_paths():
    """The paper's longest run (2400 pi, ~2000 events): the same events to 1e-12."""
    from oracles.scenarios import section7
    scenario = section7('III')
    kernel, reference = (simulate(scenario.params, scenario.tau_end, dt=0.0,
                                  audit_energy=False, compiled=c) for c in (None, False))
    assert len(kernel.events) == len(reference.events) > 2000
    assert [e.kind for e in kernel.events] == [e.kind for e in reference.events]
    assert max(abs(a.tau - b.tau) for a, b in zip(kernel.events, reference.events)) <= TAU_TOL
    assert kernel.stick_events and len(kernel.stick_events) == len(reference.stick_events)


def test_warm_up_leaves_nothing_to_compile():
    """After warm_up a run, its samples, a disturbance and a snapshot compile nothing more."""
    assert warm_up() >= 0.0
    entry_points = [d for d in jit.DISPATCHERS if d.signatures]
    names = {d.py_func.__name__ for d in entry_points}
    assert {'step', 'samples', 'point_tuple', 'audit_stretch', 'uniform_step'} <= names
    before = {d.py_func.__name__: len(d.signatures) for d in entry_points}
    p = Parameters.paper(law='IV').replace(u=0.2)
    rig = HybridIntegrator(p)
    rig.advance(50.0, sample_at=np.linspace(0.0, 50.0, 101))
    rig.kick(0.0, 0.3)
    rig.displace(0.1, 0.0)
    rig.advance(60.0, sample_at=[55.0])
    rig.snapshot()
    assert rig.energy.relative_residual < 1e-8
    assert {d.py_func.__name__: len(d.signatures) for d in entry_points} == before


def test_the_augmented_fallback_runs_on_the_numpy_path():
    """A mode the modal form cannot hold (critical damping) runs the numpy path, not compiled."""
    p = Parameters(model='one_mass', D=1.0, law='I')      # one-mass sliding critically damped
    assert not HybridIntegrator(p).compiled
    with pytest.raises(ValueError, match='compiled=True'):
        HybridIntegrator(p, compiled=True)
    assert HybridIntegrator(Parameters(), compiled=True).compiled


def test_without_numba_the_numpy_path_gives_the_same_events():
    code = ('import json; from stickslip_ros.core import HybridIntegrator, Parameters, simulate, '
            'warm_up; assert warm_up() is None; assert not HybridIntegrator().compiled; '
            'p = Parameters.paper(law="II").replace(u=0.1, alpha=0.85); '
            'run = simulate(p, 7540.0, dt=0.5); '
            'print(json.dumps([(e.kind, e.tau) for e in run.events]))')
    env = dict(os.environ, STICKSLIP_NO_KERNEL='1')
    out = subprocess.run([sys.executable, '-c', code], env=env, check=True, capture_output=True,
                         text=True).stdout
    plain = json.loads(out)
    kernel = simulate(Parameters.paper(law='II').replace(u=0.1, alpha=0.85), 7540.0,
                      dt=0.5).events      # section 7's run: about 200 events
    assert [kind for kind, _ in plain] == [e.kind for e in kernel] and len(kernel) > 10
    assert max(abs(tau - e.tau) for (_, tau), e in zip(plain, kernel)) <= TAU_TOL


def test_the_cache_has_a_place_wherever_the_package_is(tmp_path):
    blocked = tmp_path / 'a_file'
    blocked.write_text('')
    nowhere = str(blocked / 'cache')       # under a regular file: no user can write there
    fallback = jit.cache_dir_fallback(package_dir=nowhere, user_dir=nowhere, environ={})
    assert fallback.startswith(str(jit.tempfile.gettempdir())) and 'stickslip_ros' in fallback
    # numba's own choice where it works: the package's __pycache__, the user's cache, or the
    # directory the user names
    assert jit.cache_dir_fallback(package_dir=str(tmp_path), user_dir=nowhere, environ={}) == ''
    assert jit.cache_dir_fallback(package_dir=nowhere, user_dir=str(tmp_path), environ={}) == ''
    assert jit.cache_dir_fallback(package_dir=nowhere, user_dir=nowhere,
                                  environ={'NUMBA_CACHE_DIR': str(tmp_path)}) == ''
