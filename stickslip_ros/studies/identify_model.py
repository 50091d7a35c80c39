"""
What an identification is made of: its measurement, estimates, result and law class.

``stickslip_ros.studies.identify`` fits; this module holds the measurement, the estimates
with their intervals, the result, the law's class and where candidate runs go.  Shared by
``identify`` and ``identify_scales`` (the fit without the scales), which sit above it.
"""

from dataclasses import dataclass, field
import math
from typing import Dict, Optional

import numpy as np

from stickslip_ros.core import LAWS, Parameters

SIGNALS = ('x2', 'x2_dot', 'contact_force', 'drive_velocity')
MIN_SAMPLES = 100
MIN_STICKS = 2
LEVEL = 0.95
Z = 1.959963984540054           # the normal quantile of a 95 % interval
RHO_TOLERANCE = 0.01            # relative: the class test's least width
D_STAR_TOLERANCE = 0.002


class IdentifyError(ValueError):
    """A session that cannot be identified: one-line reason."""


@dataclass
class Measurement:
    """Measured signals, dimensionless (tau, xi2, xi2', F, eta'); None for one not given."""

    tau: np.ndarray
    signals: Dict[str, Optional[np.ndarray]]
    scales: Optional[Dict[str, float]] = None     # m, k, R_S [SI] where known
    source: str = ''
    unscaled: bool = False      # SI values (time in s) whose scales are to be estimated
    # disturbances the session's events say (core Disturbances, tau on the measurement's)
    disturbances: list = field(default_factory=list)

    def has(self, name: str) -> bool:
        """Whether signal ``name`` was measured."""
        return self.signals.get(name) is not None


@dataclass
class Estimate:
    """One identified parameter: value, 95 % interval and how the interval was found."""

    value: float
    low: float
    high: float
    method: str

    def covers(self, truth: float) -> bool:
        """Whether the interval holds ``truth``."""
        return self.low <= truth <= self.high


@dataclass
class Identification:
    """What ``identify`` found."""

    estimates: Dict[str, Estimate]
    law: str
    drive: Dict[str, float]
    undetermined: Dict[str, str]
    residual_rms: Dict[str, float] = field(default_factory=dict)
    params: Optional[Parameters] = None
    fitted: Optional[object] = None        # the fitted run's Samples at the measured taus
    measurement: Optional[Measurement] = None
    sticks: int = 0
    evaluations: int = 0
    scales: Optional[Dict[str, float]] = None      # m, k, R_S where they were estimated
    disturbances: list = field(default_factory=list)    # found in the data (identify_disturb)

    def value(self, name: str) -> float:
        """Return the estimate of ``name`` (nan if undetermined)."""
        e = self.estimates.get(name)
        return e.value if e is not None else math.nan


def law_class(rho: Estimate, d_star: Estimate) -> str:
    """Return the preset I-IV whose rho and D* lie in the intervals (module doc), or custom."""
    for name, law in LAWS.items():
        r_width = max(rho.high - rho.value, rho.value - rho.low,
                      RHO_TOLERANCE * law.rho)
        d_width = max(d_star.high - d_star.value, d_star.value - d_star.low, D_STAR_TOLERANCE)
        if abs(rho.value - law.rho) <= r_width and abs(d_star.value - law.D_star) <= d_width:
            return name
    return 'custom'


class CandidateMapper:
    """The ``workers`` of differential_evolution: 1, a process count, or a Dask client's map."""

    def __init__(self, workers, scheduler):
        self.workers, self.scheduler = workers, scheduler
        self.client = None

    def __enter__(self):
        if self.scheduler:
            from stickslip_ros.studies.sweep_exec import check_reachable
            try:
                from distributed import Client
            except ImportError:
                raise IdentifyError('--scheduler needs dask.distributed') from None
            check_reachable(self.scheduler)
            self.client = Client(self.scheduler, timeout='10s')
            client = self.client

            def mapper(function, values):
                return client.gather(client.map(function, list(values), pure=False))
            return mapper
        return int(self.workers) if self.workers and int(self.workers) > 1 else 1

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close(timeout=0.5)
