"""
The compiled phase engine: the integrator's state packed into the kernel's arrays, run, unpacked.

``CompiledEngine`` packs a ``RunState`` (times, offset, drive, mode, phase, its end) into a
``kernel.KernelState``, runs a kernel action (``layout.RUN``, ``START``, ``SEARCH``, ``SETTLE``)
and unpacks the result, new phase and events included.  A parameter set runs compiled when
numba is there and every mode of its model is modal (``SystemPack.usable``); for one that is
not (a mode needs the augmented fallback) the engine is the numpy engine it extends.
"""

from collections import OrderedDict
from typing import List, Optional, Sequence

import numpy as np

from stickslip_ros.core.double_double import add
from stickslip_ros.core.drive import DriveState
from stickslip_ros.core.engine import Ran, Sampler
from stickslip_ros.core.engine_numpy import NumpyEngine
from stickslip_ros.core.equations import MODE_NAMES, MODES
from stickslip_ros.core.errors import WorkLimitExceeded
from stickslip_ros.core.kernel import AVAILABLE, KernelState, layout as L, SystemPack
from stickslip_ros.core.kernel.outputs import (audit_stretch, point_tuple, samples,
                                               uniform_step)
from stickslip_ros.core.modal_phase import Phase
from stickslip_ros.core.results import Event, Samples
from stickslip_ros.core.root_search import split_limit_message
from stickslip_ros.core.run_state import RunState
from stickslip_ros.core.switching import PhaseEnd

_NO_PHASE = Phase(None, None, 0.0, 0.0, [])    # before the first phase: nothing to hand over
_PACKS = OrderedDict()      # SystemPack per (parameter set, phase method), a few kept
_PACKS_KEPT = 16
# the kernel's stops after which the integrator finishes the next phase itself (it decides
# the work limit and divergence, with their errors)
_INTEGRATOR_STEPS = (L.STOP_BUDGET, L.STOP_DIVERGED)


def system_pack(systems, params) -> SystemPack:
    """Return the SystemPack of ``params`` from a ``modal_phase.SystemCache``."""
    key = (params, systems.method)
    pack = _PACKS.get(key)
    if pack is None:
        pack = SystemPack(params, {mode: systems.get(params, mode) for mode in MODES})
        _PACKS[key] = pack
        if len(_PACKS) > _PACKS_KEPT:
            _PACKS.popitem(last=False)
    return pack


class RowSampler:
    """Samples evaluated into their rows of ``Samples`` phase by phase (compiled)."""

    def __init__(self, state: RunState, sample_at: np.ndarray, out: Samples = None,
                 step: float = None, pos: int = 0):
        self.at = sample_at
        self.pos = pos
        if out is None:
            out = Samples.allocate(sample_at.size)
            out.tau[:] = sample_at
            step = uniform_step(sample_at)
        self.out, self.step = out, step
        self._state = state

    def take(self, count: int) -> None:
        """Evaluate the next ``count`` samples in the present phase into their rows."""
        st = self._state
        phase, out = st.phase, self.out
        samples(phase.R, phase.lam.size, phase.lam, phase.theta0, phase.alpha, st.tau0[0],
                st.tau0[1], st.offset[0], st.offset[1], st.mode, self.at, self.pos, count,
                self.step, out.tau.base, out.mode)
        self.pos += count

    def result(self) -> Samples:
        """Return the samples, all evaluated."""
        return self.out


class CompiledEngine(NumpyEngine):
    """
    The compiled ``PhaseEngine`` of one integrator's ``RunState``.

    ``insist``: a parameter set the kernel cannot run is refused (ValueError) instead of run
    by the numpy engine.
    """

    def __init__(self, state: RunState, insist: bool = False):
        super().__init__(state)
        self.insist = insist
        self.pack: Optional[SystemPack] = None     # the present parameters' maps, or None
        self.kernel: Optional[KernelState] = None
        self._kernel_phase = None                  # the phase the kernel's R array holds
        self._adopted = None       # (params, (method, audit)) that pack and kernel.prm are of

    @property
    def compiled(self) -> bool:
        """Whether the present parameters run in the compiled kernel."""
        return self.pack is not None

    def adopt(self) -> None:
        """Run the present parameters compiled where the kernel can (``pack`` else None)."""
        st = self.state
        if (self._adopted is not None and self._adopted[0] is st.params
                and self._adopted[1] == (st.systems.method, st.audit_energy)):
            return      # a reset of the same parameters: the same pack (a sweep's points)
        self.pack = None
        self._adopted = None
        if AVAILABLE:
            pack = system_pack(st.systems, st.params)
            if pack.usable:
                self.pack = pack
                if self.kernel is None:
                    self.kernel = KernelState()
                self.kernel.prm = pack.prm.copy()
                self.kernel.prm[L.PRM_AUDIT] = float(st.audit_energy)
                self._adopted = (st.params, (st.systems.method, st.audit_energy))
        if self.insist and self.pack is None:
            raise ValueError('compiled=True, but the kernel cannot run these parameters '
                             '(no numba, or a mode needs the augmented fallback)')

    # ------------------------------------------------------------ PhaseEngine

    def start(self, happened: Sequence[Event] = ()) -> None:
        """Build the phase of the present mode and search its end, in the kernel."""
        if self.pack is None:
            return super().start(happened)
        builds = self._pack_state()
        code = self.kernel.call(L.START, self.pack)
        self._unpack_state(builds)
        if code == L.STOP_SPLIT_LIMIT:
            raise self._split_limit(list(happened))

    def search(self, s_from: float = 0.0, happened: Sequence[Event] = ()) -> None:
        """Search the end of the present phase from ``s_from``, in the kernel."""
        if self.pack is None:
            return super().search(s_from, happened)
        builds = self._pack_state()
        self.kernel.st[L.ST_S] = s_from
        code = self.kernel.call(L.SEARCH, self.pack)
        self._unpack_state(builds)
        if code == L.STOP_SPLIT_LIMIT:
            raise self._split_limit(list(happened))

    def settle(self, cause: str, touch: bool = False, leaving: Optional[str] = None,
               prior: Sequence[Event] = ()) -> List[Event]:
        """Choose the mode and start it, in the kernel (a touch, or a known violation: numpy)."""
        if self.pack is None or touch or leaving is not None:
            return super().settle(cause, touch, leaving, prior)
        ks = self.kernel
        builds = self._pack_state()
        ks.st[L.ST_CAUSE] = L.END_CODES.get(cause, L.CAUSE_EXTERNAL)
        code = ks.call(L.SETTLE, self.pack)
        self._unpack_state(builds)
        events = ks.take_events(cause)
        if code == L.STOP_SPLIT_LIMIT:
            raise self._split_limit(list(prior) + events)
        return events

    def point(self, s: float) -> Sequence[float]:
        """Return the outputs of the present phase at local time ``s``."""
        if self.pack is None:
            return super().point(s)
        phase = self.state.phase
        return point_tuple(phase.R, phase.lam.size, phase.lam, phase.theta0, phase.alpha, s)

    def audit(self, sa: float, sb: float) -> None:
        """Add the energy integrals over [sa, sb] of the present phase (compiled)."""
        if self.pack is None:
            return super().audit(sa, sb)
        st = self.state
        phase, p = st.phase, st.params
        audit_stretch(phase.R, phase.lam.size, phase.lam, phase.theta0, phase.alpha, sa, sb,
                      self.pack.sysf[st.mode + 1, L.SYS_PANEL], p.model == 'one_mass',
                      p.sigma, p.D, self.kernel.audit)
        self._fold_audit()

    def sampler(self, sample_at: np.ndarray) -> Sampler:
        """Return the sampler of one ``advance``: rows evaluated phase by phase."""
        if self.pack is None:
            return super().sampler(sample_at)
        return RowSampler(self.state, sample_at)

    def run(self, tau_end: float, limit: Optional[int], finished: int, zero_length: int,
            sampler: Optional[Sampler]) -> Ran:
        """Run the phases before ``tau_end`` in the kernel, up to what the integrator decides."""
        if self.pack is None:
            return super().run(tau_end, limit, finished, zero_length, sampler)
        code, finished, zero_length = self.run_kernel(tau_end, limit, finished, zero_length,
                                                      sampler)
        events = self.kernel.take_events()
        if code == L.STOP_SPLIT_LIMIT:
            raise self._split_limit(events)
        return Ran(events, finished, zero_length, code == L.STOP_CHATTER,
                   code in _INTEGRATOR_STEPS)

    # ------------------------------------------------------------ the kernel's arrays

    def run_kernel(self, tau_end: float, limit: Optional[int], finished: int, zero_length: int,
                   sampler: Optional[RowSampler]):
        """Run phases in the kernel towards tau_end; return (stop code, finished, zero_length)."""
        ks = self.kernel
        builds = self._pack_state()
        st = ks.st
        st[L.ST_FINISHED], st[L.ST_ZERO_LENGTH] = finished, zero_length
        st[L.ST_POS] = 0 if sampler is None else sampler.pos
        if sampler is None:
            code = ks.call(L.RUN, self.pack, tau_end, -1 if limit is None else limit)
        else:
            out = sampler.out
            code = ks.call(L.RUN, self.pack, tau_end, -1 if limit is None else limit,
                           sampler.at, sampler.step, out.tau.base, out.mode)
        values = self._unpack_state(builds)
        self._fold_audit()
        if sampler is not None:
            sampler.pos = int(values[L.ST_POS])
        return code, int(values[L.ST_FINISHED]), int(values[L.ST_ZERO_LENGTH])

    def _pack_state(self) -> float:
        """Write the run's state into the kernel's arrays; return the build count."""
        ks = self.kernel
        st = self.state
        kst = ks.st
        end = st.end
        d, ramp = st.drive, st.ramp
        phase = st.phase
        if not isinstance(phase, Phase):
            # none yet, or an augmented one that the kernel replaces (settle, start)
            phase = _NO_PHASE
        if end is None:
            end_s, code, touch, tau_at_end = 0.0, L.END_UNKNOWN, False, 0.0
        else:
            end_s, code, touch = end.s, L.END_CODES[end.reason], end.touch
            if end is st.timed_end:
                tau_at_end = st.end_tau
            elif end.reason != 'setpoint':
                tau_at_end = add(st.tau0, end.s)[0]
            else:   # (the ramp has no end once its end is handled: a stale end, searched anew)
                ramp_end = st.ramp_end()
                tau_at_end = ramp_end[0] if ramp_end is not None else 0.0
        tau0, offset, origin = st.tau0, st.offset, ramp.origin
        kst[:L.ST_X] = [
            tau0[0], tau0[1], offset[0], offset[1], st.s, st.now, d.w, d.target, d.rate,
            d.running, d.u, d.alpha, origin[0], origin[1], ramp.w, st.mode,
            st.inadmissible_reported, st.stick_count, end_s, code, touch, phase.theta0,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, tau_at_end]
        kst[L.ST_X:L.ST_X + 5] = st.x
        if phase is not _NO_PHASE and phase is not self._kernel_phase:
            ks.R[:, :phase.R.shape[1]] = phase.R
            self._kernel_phase = phase
        w = st.search_work
        ks.work[:] = (w.scan_steps, w.splits, 0, st.phases)
        return kst[L.ST_BUILDS]

    def _unpack_state(self, builds: float) -> list:
        """Read the run's state back from the kernel's arrays; return them as floats."""
        ks = self.kernel
        st = self.state
        values = ks.st.tolist()
        st.tau0 = (values[L.ST_TAU0_HI], values[L.ST_TAU0_LO])
        st.offset = (values[L.ST_OFF_HI], values[L.ST_OFF_LO])
        st.s = values[L.ST_S]
        st.now = values[L.ST_NOW]
        d = st.drive
        running = values[L.ST_RUNNING] != 0.0
        if values[L.ST_W] != d.w or running != d.running:
            st.drive = DriveState(values[L.ST_W], d.target, d.rate, running, d.u, d.alpha)
        st.mode = int(values[L.ST_MODE])
        st.inadmissible_reported = values[L.ST_INADMISSIBLE] != 0.0
        st.stick_count = int(values[L.ST_STICKS])
        code = int(values[L.ST_END_REASON])
        if code == L.END_UNKNOWN:
            st.end = None
        else:
            st.end = st.timed_end = PhaseEnd(values[L.ST_END_S], L.END_NAMES[code],
                                             values[L.ST_END_TOUCH] != 0.0)
            st.end_tau = values[L.ST_TAU_AT_END]
        st.x = ks.st[L.ST_X:L.ST_X + 5].copy()
        if values[L.ST_BUILDS] != builds:
            system = st.systems.get(st.params, st.mode)
            ended = st.phase
            st.phase = self._kernel_phase = Phase(
                ks.R[:, :5 + 2 * system.modes.size].copy(), system.modes,
                values[L.ST_THETA0], system.alpha, system.mode_rates)
            st.phase_system = system
            st.functions = None
            if ended is not None:
                ended.release()
        w = st.search_work
        w.scan_steps, w.splits, _, st.phases = ks.work.tolist()
        return values

    def _split_limit(self, happened) -> WorkLimitExceeded:
        kst, st = self.kernel.st, self.state
        message = split_limit_message(float(kst[L.ST_SPLIT_A]), float(kst[L.ST_SPLIT_B]))
        return WorkLimitExceeded(f'{message} at tau={st.now!r} ({MODE_NAMES[st.mode]})',
                                 tau=st.now, events=happened)

    def _fold_audit(self) -> None:
        a = self.kernel.audit
        if a.any():
            e = self.state.account.audit
            e.drive_work += float(a[0])
            e.damper_dissipation += float(a[1])
            e.friction_dissipation += float(a[2])
            a[:] = 0.0
