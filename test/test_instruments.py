"""
The rig's instruments (stickslip_ros.rig.instruments): each stage of the chain on its own.

Expected values are written out: the statistics of Gaussian noise and of a random walk, the
step response of a first-order low-pass held over each tick, the grid of a sample-and-hold, the
step of a quantizer.  Bounds on sample statistics are 4 standard errors wide (the draws are
seeded, so each run draws the same samples).
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from stickslip_ros.rig.instruments import (FAULTS, Instrument, InstrumentBank, InstrumentSpec,
                                           QUANTITIES)

DT = 1e-3          # a 1 kHz tick [s]


def run(spec, values, seed=0, dt=DT):
    """Measure ``values`` one a tick with one instrument; return the measurements."""
    instrument = Instrument(spec, np.random.default_rng(seed))
    return [instrument.measure(k * dt, dt if k else 0.0, v) for k, v in enumerate(values)]


def test_every_instrument_is_off_by_default_and_measures_exactly():
    bank = InstrumentBank()
    assert bank.exact and all(s.exact for s in bank.specs.values())
    values = {name: 0.1 * i - 0.25 for i, name in enumerate(QUANTITIES)}
    for k in range(5):
        assert bank.measure(k * DT, values) == values


def test_noise_and_bias_have_their_mean_and_standard_deviation():
    n, noise, bias, value = 10_000, 0.5, 0.2, 3.0
    got = np.array(run(InstrumentSpec(noise=noise, bias=bias), [value] * n))
    # The mean of n draws: value + bias within 4 noise / sqrt(n).
    assert abs(got.mean() - (value + bias)) <= 4 * noise / math.sqrt(n)
    # The sample standard deviation: within 4 of its standard errors, noise / sqrt(2 (n - 1)).
    assert abs(got.std(ddof=1) - noise) <= 4 * noise / math.sqrt(2 * (n - 1))


def test_the_same_seed_gives_the_same_samples_and_each_quantity_its_own():
    spec = InstrumentSpec(noise=1.0, drift=0.3)
    values = dict.fromkeys(QUANTITIES, 0.0)
    runs = []
    for seed in (7, 7, 8):
        bank = InstrumentBank(seed, {name: spec for name in QUANTITIES})
        runs.append([bank.measure(k * DT, values) for k in range(50)])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]
    first = runs[0]
    assert [m['x1'] for m in first] != [m['x2'] for m in first]


def test_a_random_walk_drift_grows_as_the_square_root_of_time():
    # Var(drift(T)) = drift^2 T for a walk of independent steps drift sqrt(dt) N(0, 1).
    drift, ticks, seeds = 0.2, 50, 1000
    ends = [run(InstrumentSpec(drift=drift), [0.0] * (ticks + 1), seed=s)[-1]
            for s in range(seeds)]
    want = drift * math.sqrt(ticks * DT)
    assert abs(np.std(ends, ddof=1) - want) <= 4 * want / math.sqrt(2 * (seeds - 1))


def test_quantization_is_to_the_exact_step():
    step = 0.001
    values = np.linspace(-0.0137, 0.0291, 997)
    got = run(InstrumentSpec(resolution=step), values)
    for value, out in zip(values, got):
        k = round(out / step)
        assert out == k * step                      # a multiple of the step, exactly
        assert abs(out - value) <= step / 2 + 1e-15  # the nearest one


def test_the_latency_is_exactly_n_ticks():
    n = 7
    values = [math.sin(0.1 * k) for k in range(60)]
    spec = InstrumentSpec(noise=0.01, resolution=1e-4)
    prompt = run(spec, values)
    late = run(replace(spec, latency=n), values)
    assert late[:n] == [None] * n
    assert late[n:] == prompt[:-n]


@pytest.mark.parametrize('bandwidth', [5.0, 50.0, 400.0])
def test_the_low_pass_step_response_is_one_minus_exp(bandwidth):
    # Input 0, then 1 from the first tick on, held over each tick: y(k dt) = 1 - e^{-w k dt}.
    ticks = 200
    got = run(InstrumentSpec(bandwidth=bandwidth), [0.0] + [1.0] * ticks)
    w = 2 * math.pi * bandwidth
    for k in range(ticks + 1):
        assert got[k] == pytest.approx(1.0 - math.exp(-w * k * DT), abs=1e-12)


def test_sample_and_hold_at_the_instruments_own_rate():
    # A 100 Hz instrument on a 1 kHz tick, measuring a ramp x = t: it reports the value at the
    # last multiple of 10 ms and holds it until the next.
    ticks = 95
    got = run(InstrumentSpec(sample_rate=100.0), [k * DT for k in range(ticks)])
    for k, out in enumerate(got):
        assert out == pytest.approx((k // 10) * 10 * DT, abs=1e-15), k


def test_each_fault_and_back_to_none():
    bank = InstrumentBank(0)
    values = lambda t: {name: 10.0 + t for name in QUANTITIES}   # noqa: E731
    t = 0.0
    assert bank.measure(t, values(t))['x2'] == 10.0
    t = 0.01
    bank.configure('x2', t, fault='stuck')
    for t in (0.01, 0.02, 0.03):
        assert bank.measure(t, values(t))['x2'] == 10.0        # stuck at its last value
    bank.configure('x2', t, fault='dropout')
    assert bank.measure(0.04, values(0.04))['x2'] is None      # no measurement at all
    bank.configure('x2', 0.05, fault='offset', fault_value=-2.5)
    assert bank.measure(0.05, values(0.05))['x2'] == pytest.approx(10.05 - 2.5, abs=1e-12)
    bank.configure('x2', 0.06, fault='drift', fault_value=3.0)   # 3 units a second from 0.06
    for t in (0.06, 0.08, 0.16):
        assert bank.measure(t, values(t))['x2'] == pytest.approx(
            10.0 + t + 3.0 * (t - 0.06), abs=1e-12)
    bank.configure('x2', 0.2, fault='none', fault_value=0.0)
    assert bank.measure(0.2, values(0.2))['x2'] == 10.2
    # The other quantities never saw a fault.
    assert bank.measure(0.21, values(0.21))['x1'] == 10.21
    assert set(FAULTS) == {'none', 'stuck', 'dropout', 'offset', 'drift'}


@pytest.mark.parametrize('name, settings, words', [
    ('x2', {'noise': -0.1}, 'noise = -0.1 must be >= 0'),
    ('x2', {'bias': math.nan}, 'bias is not finite'),
    ('x2', {'resolution': -1e-6}, 'resolution = -1e-06 must be >= 0'),
    ('x2', {'sample_rate': math.inf}, 'sample_rate is not finite'),
    ('x2', {'bandwidth': 'fast'}, 'bandwidth must be a number'),
    ('x2', {'latency': 1.5}, 'latency must be a whole number of ticks'),
    ('x2', {'latency': -1}, 'latency -1 is out of range'),
    ('x2', {'noise': True}, 'noise must be a number'),
    ('x2', {'fault': 'broken'}, "fault 'broken' is not one of none, stuck"),
    ('x2', {'gain': 2.0}, 'no setting gain'),
    ('x3', {'noise': 0.1}, "no instrument for 'x3'"),
])
def test_a_bad_setting_is_refused_with_its_reason_and_changes_nothing(name, settings, words):
    bank = InstrumentBank(0, {'x2': InstrumentSpec(noise=0.2)})
    before = bank.specs
    with pytest.raises(ValueError) as error:
        bank.configure(name, 0.0, **settings)
    assert words in str(error.value)
    assert '\n' not in str(error.value)
    assert bank.specs == before


def test_a_bad_seed_or_quantity_is_refused_at_construction():
    with pytest.raises(ValueError, match='seed must be a whole number'):
        InstrumentBank(-1)
    with pytest.raises(ValueError, match='no instrument for velocity'):
        InstrumentBank(0, {'velocity': InstrumentSpec()})
