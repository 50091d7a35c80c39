"""
``stickslip identify`` finds a stop or an impulse the session's events do not say.

Sets of the ground truth (``identify_truth``: seed 7) run with one disturbance of section 6
in the middle of a slip phase, measured with the instruments' noise (``identify_truth.NOISE``)
and given to the identification as signals only, so no event says the disturbance.  The
disturbance is found in the sampling interval it acted in (tau to a sample); an impulse's
size d within 3 sqrt(2) 5e-3 = 0.021 of the truth: a jump of xi2' between two samples, each
with the velocity's noise 5e-3, is known to sqrt(2) 5e-3, and the fit uses more samples than
those two.  The parameters stay within the issue's bounds, and a session without a
disturbance gives none (the 40 sets of ``test_identify``).  Those a session's ~/events
record are read with it and applied (none is found then); a recorded change of the drive
refuses the session with its reason.
"""

from identify_truth import measured, truth_sets
import numpy as np
import pytest
from stickslip_ros.core import Impulse, Setpoint, simulate, Stop
from stickslip_ros.sessions.batch_session import write_session
from stickslip_ros.studies.identify import identify, IdentifyError, Measurement
from stickslip_ros.studies.identify_io import read_session, report
from test_identify import FAST, within

NOISE_D = 3.0 * np.sqrt(2.0) * 5e-3


@pytest.fixture(scope='module')
def sets():
    return truth_sets(seed=7, count=8)


def _mid_slip(samples, stick: int) -> float:
    """Return a tau between two samples near the fastest sliding after stick ``stick``."""
    starts = np.flatnonzero(np.diff((samples.mode == 0).astype(int)) == -1) + 1
    lo, hi = starts[stick], starts[stick + 1]
    slip = lo + int(np.argmax(samples.xi2_dot[lo:hi]))
    return float(samples.tau[slip]) + 0.037


def _session(p, samples, disturbance, seed):
    run = simulate(p, float(samples.tau[-1]), dt=0.1, disturbances=[disturbance],
                   audit_energy=False)
    values = measured(run.samples, np.random.default_rng(seed))
    return Measurement(run.samples.tau, values), run.samples


@pytest.mark.parametrize('index,d', [(1, 0.3), (6, -0.25)])
def test_an_impulse_is_found_to_a_sample_and_its_size_within_the_noise(sets, index, d):
    p, samples = sets[index]
    tau_d = _mid_slip(samples, 4)
    measurement, run = _session(p, samples, Impulse(tau=tau_d, d_xi2_dot=d), index)
    result = identify(measurement, seed=index, **FAST)
    assert [r['type'] for r in result.disturbances] == ['impulse'], result.disturbances
    found = result.disturbances[0]
    t0, t1 = found['tau_interval']
    assert t0 < tau_d <= t1 and t1 - t0 == pytest.approx(0.1)
    assert abs(found['tau'] - tau_d) <= 0.1
    assert abs(found['d_xi2_dot'] - d) <= NOISE_D, found
    assert found['low'] <= d <= found['high'], found
    assert all(within(p, result).values()), within(p, result)


def test_a_sudden_stop_is_found_to_a_sample(sets):
    p, samples = sets[2]
    tau_d = _mid_slip(samples, 5)
    measurement, run = _session(p, samples, Stop(tau=tau_d), 2)
    k = int(np.searchsorted(run.tau, tau_d))
    assert run.xi2_dot[k - 1] > 0.1 and run.xi2_dot[k] == 0.0     # stuck from the stop
    result = identify(measurement, seed=2, **FAST)
    assert [r['type'] for r in result.disturbances] == ['stop'], result.disturbances
    t0, t1 = result.disturbances[0]['tau_interval']
    assert t0 < tau_d <= t1
    assert all(within(p, result).values()), within(p, result)


def test_the_disturbances_a_session_records_are_applied(sets, tmp_path):
    # an impulse of 0.3 and a stop in two slip phases of set 1, recorded by the batch session
    # writer as the rig's ~/events (SI values at the node's default scales, each with the
    # test's noise): the events say tau and the disturbance, so the fit applies them, finds
    # no disturbance of its own and meets the bounds as a session without them does
    p, samples = sets[1]
    kicks = [Impulse(tau=_mid_slip(samples, 3), d_xi2_dot=0.3), Stop(tau=_mid_slip(samples, 6))]
    run = simulate(p, float(samples.tau[-1]), dt=0.1, disturbances=kicks, audit_energy=False)
    values = measured(run.samples, np.random.default_rng(1))
    s = run.samples
    s.xi2[:], s.xi2_dot[:], s.contact_force[:], s.eta_dot[:] = (
        values['x2'], values['x2_dot'], values['contact_force'], values['drive_velocity'])
    path = str(tmp_path / 'kicked.mcap')
    write_session(path, run, units='si')
    measurement = read_session(path)
    assert [(type(d), round(d.tau, 9)) for d in measurement.disturbances] == [
        (type(k), round(k.tau, 9)) for k in kicks]
    assert measurement.disturbances[0].d_xi2_dot == pytest.approx(0.3, rel=1e-12)
    result = identify(measurement, seed=1, **FAST)
    assert result.disturbances == [], result.disturbances
    assert all(within(p, result).values()), within(p, result)
    assert 'disturbance the events say (applied): impulse at tau' in report(result)


def test_a_recorded_change_of_the_drive_is_refused_with_its_reason(sets, tmp_path):
    # a new setpoint of the drive mid-session: the fit assumes one drive of eq. (7) from the
    # start, so the session is refused, naming the event, not fitted as if it were not there
    p, samples = sets[0]
    tau_d = _mid_slip(samples, 3)
    run = simulate(p, float(samples.tau[-1]), dt=0.1, audit_energy=False,
                   disturbances=[Setpoint(tau=tau_d, velocity=0.5)])
    path = str(tmp_path / 'setpoint.mcap')
    write_session(path, run, units='si')
    with pytest.raises(IdentifyError, match=f'a setpoint disturbance at tau {tau_d:.6g} '
                                            'changes the model the fit assumes'):
        read_session(path)
