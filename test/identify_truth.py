"""
Ground truth for ``stickslip identify``: sessions of known parameters, exact and measured.

``truth_sets`` draws parameter sets from the paper's ranges (section 4: mu around 5, sigma
around 10, D of the order of 0.01, the laws I-IV, the permanent disturbance of section 7),
seeded, and keeps a set only where its run has at least ``cycles`` stick-slip cycles; the
session is that run sampled every ``dt`` up to shortly after the last counted cycle.
``measured`` adds what instruments do to the values: white noise and quantization at the
levels of ``NOISE`` (in the dimensionless units: X0 = 1 mm, omega0 = 100 rad/s, R_S = 10 N,
so 1e-3 is 1 um of position, 0.1 mm/s of velocity, 10 mN of force).
"""

import numpy as np
from stickslip_ros.core import Parameters, run_features, simulate

# standard deviation of the noise, and the quantization step (half of it), per signal
NOISE = {'x2': 1e-3, 'x2_dot': 5e-3, 'contact_force': 5e-3, 'drive_velocity': 1e-3}
RANGES = {'mu': (2.0, 10.0), 'sigma': (5.0, 20.0), 'D': (0.005, 0.03), 'u': (0.1, 0.3),
          'v': (0.15 * np.pi, 0.3 * np.pi)}
LAWS = ('I', 'II', 'III', 'IV')


def truth_sets(seed: int, count: int, cycles: int = 10, dt: float = 0.1, horizon=200.0):
    """Return ``count`` (Parameters, Samples) pairs, each with at least ``cycles`` cycles."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        law = LAWS[len(out) % 4]
        draw = {name: float(rng.uniform(*RANGES[name])) for name in RANGES}
        p = Parameters.paper(law=law).replace(alpha=0.85, **draw)
        sticks = run_features(p, horizon).sticks()
        ends = sticks['end'][sticks['natural'] & ~np.isnan(sticks['end'])]
        if ends.size < cycles + 1:
            continue
        tau_end = float(ends[cycles]) + 1.0
        samples = simulate(p, tau_end, dt=dt, audit_energy=False).samples
        out.append((p, samples))
    return out


def exact(samples) -> dict:
    """Return the four signals the identification takes, as simulated (dimensionless)."""
    return {'x2': samples.xi2.copy(), 'x2_dot': samples.xi2_dot.copy(),
            'contact_force': samples.contact_force.copy(),
            'drive_velocity': samples.eta_dot.copy()}


def measured(samples, rng: np.random.Generator) -> dict:
    """Return the four signals with white noise and quantization (``NOISE``)."""
    out = {}
    for name, values in exact(samples).items():
        level = NOISE[name]
        step = 0.5 * level
        out[name] = np.round((values + rng.normal(0.0, level, values.size)) / step) * step
    return out
