"""
``stickslip identify`` against ground truth: sessions of known parameters (identify_truth).

Forty parameter sets drawn from the paper's ranges (seeded), each a session with at least
ten stick-slip cycles, measured with white noise and quantization (levels in
``identify_truth.NOISE``: 1 um of position, 0.5 mm/s of velocity, 50 mN of force at the rig's
scales): the estimates recover rho within 1 %, D* within 0.002, D within 10 %, mu and sigma
within 5 % and the law's class in at least 38 of the 40, and each 95 % interval (rho, D*: a
bootstrap over the slip phases; mu, sigma, D: a bootstrap over the segments of the
refinement, the drive refitted on each resample, ``identify_boot``) covers the truth in at
least 36 of them (fewer would be a 1-in-20 draw for intervals of the right width;
``bench/bench_identify_table.py`` prints the table and the misses); no disturbance is found
in them (``test_identify_disturb`` finds one that is there).  Exact signals give mu, sigma, D
to 1e-5, rho and D* to rounding.  Without the scales, noisy SI sessions give the scales with
the rest by the same segments' fit.
A session MCAP of the batch writer and a CSV in declared units go through the command; its
YAML has the rig node's parameter names and the intervals' methods.  With fewer signals the
report names what cannot be determined; what cannot be fitted is refused with exit code 2.
"""

import ast
import os

import distributed
from identify_truth import exact, measured, truth_sets
import numpy as np
import pytest
from stickslip_ros.core import Parameters, simulate
from stickslip_ros.sessions.batch_session import write_session
from stickslip_ros.studies import identify_fit
from stickslip_ros.studies.cli import main
from stickslip_ros.studies.identify import dimensionless, identify, IdentifyError, Measurement
from stickslip_ros.studies.identify_io import read_session
import yaml

NAMES = ('rho', 'D_star', 'mu', 'sigma', 'D')
FAST = {'search': 'auto', 'popsize': 6, 'maxiter': 12, 'window_cycles': 2, 'resamples': 200,
        'refits': 30}
# exact signals: mu, sigma, D to 1e-5 (the drive, fitted from its velocity to about 1e-9 and
# held, and the segments' starts at the measured positions carry its error into them)
EXACT = 1e-5
RIG_PARAMETERS = os.path.join(os.path.dirname(__file__), '..', 'stickslip_ros', 'ros',
                              'rig_parameters.py')


def within(p: Parameters, result) -> dict:
    """Return which of the issue's bounds the estimates of ``result`` meet."""
    e = {name: result.value(name) for name in NAMES}
    return {'rho': abs(e['rho'] - p.rho) <= 0.01 * p.rho,
            'D_star': abs(e['D_star'] - p.D_star) <= 0.002,
            'D': abs(e['D'] - p.D) <= 0.1 * p.D, 'mu': abs(e['mu'] - p.mu) <= 0.05 * p.mu,
            'sigma': abs(e['sigma'] - p.sigma) <= 0.05 * p.sigma, 'law': result.law == p.law}


def _within(p: Parameters, result) -> bool:
    return all(within(p, result).values())


@pytest.fixture(scope='module')
def forty():
    return truth_sets(seed=7, count=40)


def test_forty_measured_sessions_give_the_parameters_and_intervals_that_cover_them(forty):
    rng = np.random.default_rng(1)
    hits = 0
    covered = dict.fromkeys(NAMES, 0)
    for i, (p, samples) in enumerate(forty):
        assert np.sum(np.diff((samples.mode == 0).astype(int)) == 1) >= 10   # cycles
        result = identify(Measurement(samples.tau, measured(samples, rng)), seed=i, **FAST)
        hits += _within(p, result)
        assert not result.disturbances, (i, result.disturbances)    # none in these sessions
        for name in NAMES:
            covered[name] += result.estimates[name].covers(getattr(p, name))
    assert hits >= 38
    # 95 % intervals over 40 sets: 38 covering expected; an interval of the right width
    # covers in fewer than 36 with P(Binomial(40, 0.95) <= 35) = 0.048 (one that omits the
    # drive's uncertainty, at about 90 %, in 36 of 40 on these sets)
    assert all(n >= 36 for n in covered.values()), covered
    for name in ('mu', 'sigma', 'D'):
        assert result.estimates[name].method.startswith('bootstrap over the segments (')


def test_exact_signals_give_the_parameters_to_rounding(forty):
    for i, (p, samples) in enumerate(forty[:4]):
        result = identify(Measurement(samples.tau, exact(samples)), seed=i, **FAST)
        assert result.law == p.law
        for name in ('mu', 'sigma', 'D'):
            assert abs(result.value(name) / getattr(p, name) - 1.0) < EXACT, name
        assert abs(result.value('rho') - p.rho) < 1e-9
        assert abs(result.value('D_star') - p.D_star) < 1e-9


def _rig_parameter_names():
    tree = ast.parse(open(RIG_PARAMETERS, encoding='utf-8').read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'PARAMETERS':
            # a None key is a ** of another table (the instruments'): no model parameter
            return {key.value for key in node.value.keys if key is not None}
    raise AssertionError('no PARAMETERS table in rig_parameters.py')


def test_a_recorded_session_gives_a_yaml_the_rig_starts_from(forty, tmp_path, capsys):
    p, samples = forty[2]
    run = simulate(p, float(samples.tau[-1]), dt=0.1, audit_energy=False)
    session = str(tmp_path / 'rig.mcap')
    write_session(session, run, units='si')      # the node's default scales: m 1, k 1e4, R_S 10
    out = tmp_path / 'out'
    assert main(['identify', session, '--out', str(out), '--search', 'auto',
                 '--workers', '1']) == 0
    text = capsys.readouterr().out
    assert 'bootstrap over the slip phases' in text and 'bootstrap over the segments' in text
    written = (out / 'fitted.yaml').read_text()
    assert '#   mu ' in written and 'bootstrap over the segments' in written   # the intervals
    config = yaml.safe_load(written)
    values = config['rig']['ros__parameters']
    assert set(values) <= _rig_parameter_names()
    assert (values['m'], values['k'], values['R_S'], values['units']) == (1.0, 1e4, 10.0, 'si')
    assert values['law'] == p.law
    for name in ('mu', 'sigma', 'D', 'v', 'u', 'alpha'):
        tolerance = EXACT if name in ('mu', 'sigma', 'D') else 1e-6
        assert abs(values[name] / getattr(p, name) - 1.0) < tolerance, name
    assert isinstance(values['a'], float) and isinstance(values['setpoint'], float)
    assert (out / 'identify.png').stat().st_size > 0


def test_a_csv_in_declared_units_gives_the_same_parameters(forty, tmp_path, capsys):
    # SI at m = 2 kg, k = 5e3 N/m, R_S = 4 N: X0 = 0.8 mm, omega0 = 50 rad/s; columns in
    # ms, mm, mm/s and N
    p, samples = forty[5]
    x0, omega0, r_s = 4.0 / 5e3, 50.0, 4.0
    table = np.column_stack([samples.tau / omega0 * 1e3, samples.xi2 * x0 * 1e3,
                             samples.xi2_dot * x0 * omega0 * 1e3,
                             samples.contact_force * r_s, samples.eta_dot * x0 * omega0 * 1e3])
    path = tmp_path / 'rig.csv'
    np.savetxt(path, table, delimiter=',', header='t,x2,x2_dot,force,drive_velocity',
               comments='')
    args = ['identify', str(path), '--m', '2', '--k', '5e3', '--R-S', '4', '--out',
            str(tmp_path / 'out'), '--search', 'auto', '--workers', '1']
    assert main(args + ['--units', 't=ms,x2=mm,x2_dot=mm/s,force=N,drive_velocity=mm/s']) == 0
    values = yaml.safe_load((tmp_path / 'out' / 'fitted.yaml').read_text())[
        'rig']['ros__parameters']
    assert (values['m'], values['k'], values['R_S']) == (2.0, 5e3, 4.0)
    for name in ('mu', 'sigma', 'D'):
        assert abs(values[name] / getattr(p, name) - 1.0) < EXACT, name
    capsys.readouterr()
    # one column without its unit: refused
    assert main(args + ['--units', 't=ms,x2=mm,x2_dot=mm/s,force=N']) == 2
    assert 'units missing for drive_velocity' in capsys.readouterr().err
    assert main(args) == 2
    assert 'a CSV needs its units' in capsys.readouterr().err


def test_fewer_signals_say_what_they_cannot_determine(forty):
    p, samples = forty[0]
    signals = exact(samples)
    force_only = {k: (v if k == 'contact_force' else None) for k, v in signals.items()}
    result = identify(Measurement(samples.tau, force_only))
    assert set(result.undetermined) == set(NAMES)
    assert all('no velocity of m' in reason for reason in result.undetermined.values())
    no_drive = dict(signals, drive_velocity=None)
    result = identify(Measurement(samples.tau, no_drive), **FAST)
    assert abs(result.value('rho') - p.rho) < 1e-9 and result.law == p.law
    assert set(result.undetermined) == {'mu', 'sigma', 'D'}
    assert all('no drive velocity' in r for r in result.undetermined.values())


def test_what_cannot_be_fitted_is_refused(forty, tmp_path, capsys):
    # permanent sliding (law II, the trivial solution, no disturbance): no stick phase
    p = Parameters.paper(law='II')
    sliding = simulate(p, 100.0, dt=0.1, audit_energy=False).samples
    with pytest.raises(IdentifyError, match='no stick phase in the data'):
        identify(Measurement(sliding.tau, exact(sliding)))
    _, samples = forty[0]
    short = {k: v[:50] for k, v in exact(samples).items()}
    with pytest.raises(IdentifyError, match='too few samples: 50'):
        identify(Measurement(samples.tau[:50], short))
    session = str(tmp_path / 'sliding.mcap')
    write_session(session, simulate(p, 100.0, dt=0.1, audit_energy=False), units='si')
    assert main(['identify', session, '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "stickslip: error: no stick phase in the data (xi2' never stays at 0)"


def test_the_drive_is_found_before_and_after_its_stop():
    # eq. (7) by hand: v = 0.3 pi, a = -0.002 (tau_s = 150 pi = 471), u = 0.2, alpha = 0.85;
    # eta' = v + a tau + u alpha cos(alpha tau) before tau_s, 0 after; measured with a
    # tachometer's noise of 1e-3 (identify_truth.NOISE), the samples after the stop too
    tau = np.arange(0.0, 600.0, 0.1)
    v, a, u, alpha = 0.3 * np.pi, -0.002, 0.2, 0.85
    eta_dot = np.where(tau < -v / a, v + a * tau + u * alpha * np.cos(alpha * tau), 0.0)
    drive = identify_fit.drive_fit(tau, eta_dot)
    assert drive == pytest.approx({'v': v, 'a': a, 'u': u, 'alpha': alpha}, rel=1e-9)
    noisy = eta_dot + np.random.default_rng(5).normal(0.0, 1e-3, tau.size)
    drive = identify_fit.drive_fit(tau, noisy)
    assert drive == pytest.approx({'v': v, 'a': a, 'u': u, 'alpha': alpha}, rel=2e-3)


def test_a_dimensionless_session_is_read_on_the_tau_scale(forty, tmp_path):
    # the stamps are seconds (t = tau / omega0, omega0 = 100 rad/s at the node's default
    # scales) in either units: a dimensionless session's times are multiplied by omega0
    p, samples = forty[1]
    run = simulate(p, float(samples.tau[-1]), dt=0.1, audit_energy=False)
    session = str(tmp_path / 'rig.mcap')
    write_session(session, run, units='dimensionless')
    measurement = read_session(session)
    assert np.allclose(measurement.tau, samples.tau, rtol=0.0, atol=1e-9)
    assert np.allclose(measurement.signals['x2_dot'], samples.xi2_dot, rtol=0.0, atol=1e-12)
    result = identify(measurement, **FAST)
    assert _within(p, result)


def test_the_search_on_a_dask_cluster_gives_what_local_workers_give(forty):
    # the candidates of a generation go out together either way (deferred updating): the same
    # seed gives the same candidates, so the same estimates
    p, samples = forty[3]
    measurement = Measurement(samples.tau, exact(samples))
    small = dict(FAST, search='always', popsize=4, maxiter=3)
    local = identify(measurement, seed=3, workers=2, **small)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None, silence_logs=60) as cluster:
        remote = identify(measurement, seed=3, scheduler=cluster.scheduler_address, **small)
    assert remote.evaluations == local.evaluations
    for name in NAMES:
        assert remote.value(name) == local.value(name), name
    assert _within(p, remote)


def test_without_the_scales_x0_and_omega0_are_estimated(forty, tmp_path, capsys):
    # SI values of a rig with m = 1 kg, k = 1e4 N/m, R_S = 10 N (X0 = 1 mm, omega0 = 100
    # rad/s) and no scales given: the fit finds them with mu, sigma, D, rho and D*
    p, samples = forty[4]
    x0, omega0, r_s = 1e-3, 100.0, 10.0
    table = np.column_stack([samples.tau / omega0, samples.xi2 * x0,
                             samples.xi2_dot * x0 * omega0, samples.contact_force * r_s,
                             samples.eta_dot * x0 * omega0])
    path = tmp_path / 'rig.csv'
    np.savetxt(path, table, delimiter=',', header='t,x2,x2_dot,force,drive_velocity',
               comments='')
    out = tmp_path / 'out'
    assert main(['identify', str(path), '--units', 't=s,x2=m,x2_dot=m/s,force=N,'
                 'drive_velocity=m/s', '--out', str(out), '--workers', '1']) == 0
    assert 'scales (estimated)' in capsys.readouterr().out
    values = yaml.safe_load((out / 'fitted.yaml').read_text())['rig']['ros__parameters']
    assert values['law'] == p.law
    for name, truth in (('m', 1.0), ('k', 1e4), ('R_S', r_s), ('mu', p.mu),
                        ('sigma', p.sigma), ('D', p.D), ('v', p.v), ('alpha', p.alpha)):
        assert abs(values[name] / truth - 1.0) < 1e-4, name


def test_without_the_scales_measured_sessions_give_the_parameters_and_scales(forty):
    # SI values of a rig with m = 2 kg, k = 5e3 N/m, R_S = 4 N (X0 = 0.8 mm, omega0 = 50
    # rad/s), measured with the test's noise, no scales given: the segments' fit finds
    # omega0, X0 and R_S with mu, sigma, D (bootstrap intervals).  rho, D*, D and the law
    # meet the bounds; m, k and R_S come within 1 %, and so does M's frequency while
    # m sticks, omega0 sqrt((1 + sigma)/mu) = sqrt((K + k)/M) (eq. 9), which the stick phases
    # show; mu and sigma themselves within 10 %: with omega0 free they move together along
    # that frequency's ridge, which only the slip phases' dynamics cut across
    x0, omega0, r_s = 0.8e-3, 50.0, 4.0
    si = {'x2': x0, 'x2_dot': x0 * omega0, 'contact_force': r_s, 'drive_velocity': x0 * omega0}
    rng = np.random.default_rng(4)
    for i, (p, samples) in enumerate(forty[:4]):
        values = {k: v * si[k] for k, v in measured(samples, rng).items()}
        measurement = dimensionless(samples.tau / omega0, values, None, 'si')
        assert measurement.unscaled
        result = identify(measurement, seed=i, **FAST)
        ok = within(p, result)
        assert ok['rho'] and ok['D_star'] and ok['D'] and ok['law'], (i, ok)
        for name in ('mu', 'sigma'):
            assert abs(result.value(name) / getattr(p, name) - 1.0) <= 0.1, (i, name)
        stick = result.value('omega0') * np.sqrt((1 + result.value('sigma'))
                                                 / result.value('mu'))
        assert abs(stick / (omega0 * np.sqrt((1 + p.sigma) / p.mu)) - 1.0) <= 0.01, i
        for name, truth in (('m', 2.0), ('k', 5e3), ('R_S', r_s)):
            assert abs(result.scales[name] / truth - 1.0) <= 0.01, (i, name, result.scales)
        for name in ('mu', 'sigma', 'D', 'omega0', 'X0', 'R_S'):
            assert result.estimates[name].method.startswith('bootstrap over the segments ('), \
                name
        assert not result.disturbances, (i, result.disturbances)
