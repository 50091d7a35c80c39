"""
The compiled phase kernel: the per-phase work of the integrator over plain arrays (numba).

``HybridIntegrator`` hands its state to the kernel (``KernelState``), which builds phases from
the mode systems' maps (``SystemPack``), searches their ends with the rigorous bound, refines
the roots, switches and samples, all compiled; the Python layer keeps the orchestration, the
disturbances, the drive ramp's end, the errors and the API.  The numpy path of ``modal_phase``,
``root_search`` and ``switching`` is the reference the kernel is tested against (the same events
at the same times), and what runs where the kernel cannot: without numba (``AVAILABLE``
False: not installed, or ``STICKSLIP_NO_KERNEL=1``), and for a parameter set whose modes
need the augmented fallback.

``stickslip_ros.core.warmup.warm_up()`` compiles (or loads from the disk cache) every
compiled function before a live caller's first tick.
"""

from typing import List

import numpy as np

from stickslip_ros.core.equations import MODE_NAMES
from stickslip_ros.core.jit import AVAILABLE, cache_location, REASON
from stickslip_ros.core.kernel import layout as L
from stickslip_ros.core.kernel.outputs import ANCHOR, COARSE
from stickslip_ros.core.modal_phase import RESTART_STEPS
from stickslip_ros.core.results import Event, event_of, snapshot_of

__all__ = ['AVAILABLE', 'cache_location', 'KernelState', 'REASON', 'SystemPack']

if AVAILABLE:
    from stickslip_ros.core.kernel.outputs import point, samples
    from stickslip_ros.core.kernel.phases import step
else:   # the numpy path serves; nothing calls these
    point = samples = step = None

_NO_SAMPLES = np.zeros(0)
_NO_BLOCK = np.zeros((8, 0))
_NO_MODES = np.zeros(0, dtype=np.int8)
_NAMES = L.CAUSE_NAMES


class SystemPack:
    """The three mode systems of one parameter set as the kernel's arrays (``layout.SYS_*``)."""

    def __init__(self, params, systems):
        self.usable = all(s.modal for s in systems.values())
        self.systems = systems
        self.sysf = np.zeros((3, L.SYS_SIZE))
        self.sysi = np.zeros((3, L.MAX_N), dtype=np.int64)
        # the phase maps transposed (a column of z at a time: rows of R summed in order)
        self.rmap = np.zeros((3, L.MAX_MAP_COLUMNS, 7 * L.MAX_COLUMNS))
        self.modes = np.zeros((3, L.MAX_N), dtype=np.complex128)
        self.ext = np.zeros((3, L.MAX_TABLE_ROWS, RESTART_STEPS + 1))
        self.prm = np.zeros(L.PRM_SIZE)
        # each mode system's powers of the last sample step (outputs.fill_powers)
        self.powers = np.zeros((3, L.MAX_N + 1, 2, ANCHOR + COARSE))
        self.powers_step = np.zeros(3)
        law = params.friction_law
        self.prm[[L.PRM_STATIC, L.PRM_BIDIRECTIONAL, L.PRM_ONE_MASS, L.PRM_SIGMA, L.PRM_D]] = (
            law.static, params.direction == 'bidirectional', params.model == 'one_mass',
            params.sigma, params.D)
        if not self.usable:
            return
        from stickslip_ros.core.energy import panel_length
        for mode, system in systems.items():
            i = mode + 1
            k = system.modes.size
            self.sysf[i] = (system.n, k, system.grid_step, system.restart_length,
                            system.growth, panel_length(system.grid_step))
            rows = np.arange(5)[system.state_index]
            self.sysi[i, :rows.size] = rows
            rmap = system.R_map if system.n else system.Q_map
            self.rmap[i, :rmap.shape[1], :rmap.shape[0]] = rmap.T
            self.modes[i, :k] = system.modes
            table = system.scan_grid(RESTART_STEPS).extended
            self.ext[i, :table.shape[0]] = table


class KernelState:
    """The arrays one integrator's kernel calls work on (state, phase, counters, events)."""

    def __init__(self):
        self.st = np.zeros(L.ST_SIZE)
        self.R = np.zeros((7, L.MAX_COLUMNS))
        self.work = np.zeros(L.WORK_SIZE, dtype=np.int64)
        self.events = np.zeros((L.EVENT_CAPACITY, L.EV_SIZE))
        self.audit = np.zeros(3)
        self.prm = np.zeros(L.PRM_SIZE)      # the pack's, with this integrator's audit flag

    def call(self, action: int, pack: SystemPack, tau_end: float = 0.0, limit: int = -1,
             sample_at=_NO_SAMPLES, sample_step: float = 0.0, out=_NO_BLOCK,
             out_mode=_NO_MODES) -> int:
        """Run one kernel action (``layout.RUN``, ``SETTLE``, ``SEARCH``); return its stop code."""
        return int(step(action, self.st, self.R, self.work, pack.sysf, pack.sysi, pack.rmap,
                        pack.modes, pack.ext, self.prm, float(tau_end), int(limit), sample_at,
                        float(sample_step), out, out_mode, self.audit, self.events,
                        pack.powers, pack.powers_step))

    def take_events(self, cause_name: str = '') -> List[Event]:
        """Return the buffered events as ``Event`` objects and empty the buffer."""
        count = int(self.st[L.ST_EVENTS])
        self.st[L.ST_EVENTS] = 0.0
        if not count:
            return []
        out = []
        for row in self.events[:count].tolist():
            tau = row[L.EV_TAU]
            kind, before, after = int(row[L.EV_KIND]), int(row[L.EV_BEFORE]), int(row[L.EV_AFTER])
            hi, lo = row[L.EV_OFF_HI], row[L.EV_OFF_LO]
            xi1, xi2, xi1_dot, xi2_dot, force, eta, eta_dot = row[L.EV_Y:L.EV_Y + 7]
            snap = snapshot_of((tau, (xi1 + lo) + hi, (xi2 + lo) + hi, xi1_dot, xi2_dot,
                                (eta + lo) + hi, eta_dot, force, int(row[L.EV_SNAP_MODE])))
            if kind == L.KIND_INADMISSIBLE:
                out.append(event_of(tau, 'inadmissible_stick', before, after, snap,
                                    {'contact_force': force}))
                continue
            if kind == L.KIND_DRIVE_STOP or kind == L.KIND_SETPOINT_REACHED:
                out.append(event_of(tau, _NAMES[kind], before, after, snap,
                                    {'drive_velocity': row[L.EV_VALUE]}))
                continue
            cause = int(row[L.EV_CAUSE])
            info = {'cause': cause_name if cause == L.CAUSE_EXTERNAL else _NAMES[cause]}
            flags = int(row[L.EV_FLAGS])
            if flags:
                if flags & L.FLAG_DEGENERATE:
                    info['degenerate'] = True
                if flags & L.FLAG_REVERSAL:
                    info['reversal'] = True
                if flags & L.FLAG_TOUCH:
                    info['touch'] = True
            out.append(event_of(tau, MODE_NAMES[after] if kind == L.KIND_MODE else 'touch',
                                before, after, snap, info))
        return out
