"""
The state of a run between two calls: what the integrator keeps and a phase engine advances.

``HybridIntegrator`` owns one ``RunState``; its engine (``engine.PhaseEngine``) reads it to
build, search and settle phases and writes back what they change.  Absolute time and the
position offset are double-double pairs (``double_double``); ``x`` is the full state relative
to the offset where the present phase started, ``s`` the local time reached in it.
"""

from typing import Optional

import numpy as np

from stickslip_ros.core.double_double import add, Pair
from stickslip_ros.core.drive import DriveState, Ramp
from stickslip_ros.core.energy import EnergyAccount
from stickslip_ros.core.equations import STATE_OUTPUTS, X_ETA, XI1, XI2
from stickslip_ros.core.modal_phase import SystemCache
from stickslip_ros.core.model import Parameters
from stickslip_ros.core.results import Snapshot, snapshot_of
from stickslip_ros.core.root_search import SearchWork
from stickslip_ros.core.switching import PhaseEnd

STATE_ROWS = np.array(STATE_OUTPUTS)


class RunState:
    """Times, drive, mode, the present phase and its end, the counters of one integrator."""

    def __init__(self, params: Parameters, phase_method: str, audit_energy: bool):
        self.params = params
        self.audit_energy = audit_energy
        self.systems = SystemCache(phase_method)
        self.search_work = SearchWork()
        self.phases = 0           # phases finished since construction
        self.phase = None         # the present phase (``modal_phase.Phase`` or augmented)
        self.phase_system = None  # its ModeSystem
        self.functions = None     # its event functions, (function, name), where built
        self.end: Optional[PhaseEnd] = None     # None: not searched (or its search raised)
        self.timed_end: Optional[PhaseEnd] = None
        self.end_tau = 0.0        # the tau at which ``timed_end`` ends the phase
        self.tau0: Pair = (0.0, 0.0)
        self.offset: Pair = (0.0, 0.0)
        self.s = 0.0
        # the reported time: exactly the tau last advanced to, which the pair tau0 + s may
        # not round to (at a tie it rounds to even), so advance(t) leaves tau == t
        self.now = 0.0
        self.drive: Optional[DriveState] = None
        self.ramp: Optional[Ramp] = None
        self.mode = 0
        self.x = None
        self.stick_count = 0
        self.inadmissible_reported = False
        self.account = EnergyAccount()

    def restart_ramp(self) -> None:
        """Remember where the present drive ramp starts: its end is timed from there."""
        self.ramp = Ramp(self.tau0, self.drive.w)

    def ramp_end(self) -> Optional[Pair]:
        """Return the absolute (hi, lo) time the ramp reaches its setpoint, or None."""
        return self.ramp.end(self.drive)

    def tau_at(self, end: PhaseEnd) -> float:
        """
        Return the tau at which the phase ends at ``end`` (the ramp's end is kept exact).

        Kept for the present end: a tick inside a phase only compares with it.
        """
        if end is not self.timed_end:
            if end.reason == 'setpoint':
                self.end_tau = self.ramp_end()[0]
            else:
                self.end_tau = add(self.tau0, end.s)[0]
            self.timed_end = end
        return self.end_tau

    def shift_offset(self) -> None:
        """Move the position offset to xi2 so that relative positions stay of order one."""
        x = self.x
        shift = x[XI2]
        if shift != 0.0:
            self.offset = add(self.offset, shift)
            x[XI1] -= shift
            x[X_ETA] -= shift
            x[XI2] = 0.0

    def state_at(self, s: float):
        """Return the outputs and the full relative state of the present phase at ``s``."""
        y = self.phase.point(s)
        return y, y[STATE_ROWS]

    def snapshot_from(self, y, tau: float, mode: int) -> Snapshot:
        """Return the snapshot of the outputs ``y`` (relative positions) at ``tau``."""
        hi, lo = self.offset
        if isinstance(y, np.ndarray):
            y = y.tolist()
        xi1, xi2, xi1_dot, xi2_dot, force, eta, eta_dot = y     # the order of OUTPUTS
        return snapshot_of((float(tau), (xi1 + lo) + hi, (xi2 + lo) + hi, xi1_dot, xi2_dot,
                            (eta + lo) + hi, eta_dot, force, int(mode)))
