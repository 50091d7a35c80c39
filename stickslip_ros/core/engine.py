"""
What the integrator asks of a phase engine: build, search and settle phases, sample, audit.

``HybridIntegrator`` keeps the run's orchestration (the advance loop, phase ends, events,
disturbances, errors) and hands the per-phase work to one engine, chosen when it is built:
``engine_numpy.NumpyEngine`` (numpy and Python; the reference) or
``engine_compiled.CompiledEngine`` (the numba kernel, and the numpy engine for a parameter set
the kernel cannot run).  Both read and write the integrator's ``run_state.RunState``.
"""

from typing import List, NamedTuple, Optional, Protocol, Sequence

import numpy as np

from stickslip_ros.core.results import Event, Samples


class Ran(NamedTuple):
    """What ``PhaseEngine.run`` did: its events, the phase counters, why it stopped."""

    events: List[Event]
    finished: int       # phases finished in this ``advance`` so far
    zero_length: int    # zero-length phases in a row
    chatter: bool       # more than CHATTER_LIMIT zero-length phases in a row
    step: bool          # the integrator finishes the next phase itself


class Sampler(Protocol):
    """The samples of one ``advance``, assigned phase by phase to the present phase."""

    at: np.ndarray      # the sorted taus asked for
    pos: int            # the first sample not assigned yet

    def take(self, count: int) -> None:
        """Assign the next ``count`` samples to the present phase."""

    def result(self) -> Samples:
        """Return the samples, all assigned."""


class PhaseEngine(Protocol):
    """The per-phase work of a ``HybridIntegrator`` on its ``RunState``."""

    @property
    def compiled(self) -> bool:
        """Whether the present parameters run in the compiled kernel."""

    def adopt(self) -> None:
        """Take up the parameters of the state (ValueError where the engine cannot run them)."""

    def start(self, happened: Sequence[Event] = ()) -> None:
        """Build the phase of the present mode at the present state and search its end."""

    def search(self, s_from: float = 0.0, happened: Sequence[Event] = ()) -> None:
        """
        Search the end of the present phase from ``s_from`` (first event, restart, setpoint).

        On ``WorkLimitExceeded`` the end stays unknown (None); the error carries ``happened``.
        """

    def settle(self, cause: str, touch: bool = False, leaving: Optional[str] = None,
               prior: Sequence[Event] = ()) -> List[Event]:
        """Choose the mode at the present state (eqs. 5, 6, 9), start it; return its events."""

    def point(self, s: float) -> Sequence[float]:
        """Return the outputs of the present phase at local time ``s``."""

    def audit(self, sa: float, sb: float) -> None:
        """Add the energy integrals over [sa, sb] of the present phase to the account."""

    def sampler(self, sample_at: np.ndarray) -> Sampler:
        """Return the sampler of one ``advance`` to the taus ``sample_at``."""

    def run(self, tau_end: float, limit: Optional[int], finished: int, zero_length: int,
            sampler: Optional[Sampler]) -> Ran:
        """Finish the phases before ``tau_end`` that the engine runs on its own (maybe none)."""
