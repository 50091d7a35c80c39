"""
What the integrator raises when it cannot go on: the errors a live rig catches.

Each leaves the integrator consistent at the tau it reached (``tau`` of the error): it can be
sampled there, disturbed, given new parameters or reset.  ``events`` holds the events of the
interrupted call up to that tau, which it could not return.
"""

from typing import Optional


class IntegrationError(RuntimeError):
    """The integrator stopped short of the requested tau; catch this for all of them."""

    def __init__(self, message: str, tau: Optional[float] = None, events=()):
        super().__init__(message)
        self.tau = tau
        self.events = list(events)


class WorkLimitExceeded(IntegrationError):
    """
    An ``advance`` needed more work than its budget allows.

    Raised when one call would finish more than ``max_phases`` phases (the parameters ask for
    more phases per tau than the budget, see ``work_per_tau``), when the phase switches chatter
    (many zero-length phases at one tau), or when the switching-point search of one phase
    splits its intervals more than ``root_search.MAX_SPLITS`` times.
    """


class StateDiverged(IntegrationError):
    """
    The state grew beyond ``integrator.STATE_LIMIT`` or stopped being finite.

    The model is linear within each phase: with negative damping (D* > D, sliding unstable in
    the small) the motion grows exponentially without bound until floating point overflows.
    """
