"""
The integrator's state to and from the kernel's arrays: what ``HybridIntegrator`` runs compiled.

``CompiledPhases`` is a part of ``HybridIntegrator``: it packs the integrator's state (times,
offset, drive, mode, phase, its end) into a ``KernelState``, runs a kernel action and unpacks
the result, new phase and events included.  A parameter set runs compiled when numba is
there, the caller did not ask for the numpy path (``compiled=False``) and every mode of its
model is modal (``SystemPack.usable``).
"""

from collections import OrderedDict
from typing import List

from stickslip_ros.core.double_double import add
from stickslip_ros.core.drive import DriveState
from stickslip_ros.core.equations import MODES
from stickslip_ros.core.errors import WorkLimitExceeded
from stickslip_ros.core.events import split_limit_message
from stickslip_ros.core.kernel import AVAILABLE, KernelState, layout as L, SystemPack
from stickslip_ros.core.kernel.outputs import audit_stretch, point_tuple, samples
from stickslip_ros.core.phase import Phase
from stickslip_ros.core.results import Event
from stickslip_ros.core.switching import PhaseEnd

_NO_PHASE = Phase(None, None, 0.0, 0.0, [])    # before the first phase: nothing to hand over
_PACKS = OrderedDict()      # SystemPack per (parameter set, phase method), a few kept
_PACKS_KEPT = 16


def system_pack(systems, params) -> SystemPack:
    """Return the SystemPack of ``params`` from a ``phase.SystemCache``."""
    key = (params, systems.method)
    pack = _PACKS.get(key)
    if pack is None:
        pack = SystemPack(params, {mode: systems.get(params, mode) for mode in MODES})
        _PACKS[key] = pack
        if len(_PACKS) > _PACKS_KEPT:
            _PACKS.popitem(last=False)
    return pack


class CompiledPhases:
    """The kernel side of ``HybridIntegrator`` (a mixin: it reads and sets its attributes)."""

    def _choose_path(self) -> None:
        """Run the present parameters compiled where the kernel can (``_pack`` else None)."""
        self._pack = None
        if self._compiled is not False and AVAILABLE:
            pack = system_pack(self._systems, self._params)
            if pack.usable:
                self._pack = pack
                if self._kernel is None:
                    self._kernel = KernelState()
                self._kernel.prm = pack.prm.copy()
                self._kernel.prm[L.PRM_AUDIT] = float(self.audit_energy)
        if self._compiled and self._pack is None:
            raise ValueError('compiled=True, but the kernel cannot run these parameters '
                             '(no numba, or a mode needs the augmented fallback)')

    def _pack_state(self) -> float:
        """Write the integrator's state into the kernel's arrays; return the build count."""
        ks = self._kernel
        st = ks.st
        end = self._end
        d, ramp = self._drive, self._ramp
        phase = self._phase
        if not isinstance(phase, Phase):
            # none yet, or an augmented one that the kernel replaces (settle, start)
            phase = _NO_PHASE
        if end is None:
            end_s, code, touch, tau_at_end = 0.0, L.END_UNKNOWN, False, 0.0
        else:
            end_s, code, touch = end.s, L.END_CODES[end.reason], end.touch
            if end is self._timed_end:
                tau_at_end = self._end_tau
            elif end.reason != 'setpoint':
                tau_at_end = add(self._tau0, end.s)[0]
            else:   # (the ramp has no end once its end is handled: a stale end, searched anew)
                ramp_end = self._ramp_end()
                tau_at_end = ramp_end[0] if ramp_end is not None else 0.0
        tau0, offset, origin = self._tau0, self._offset, ramp.origin
        st[:L.ST_X] = [
            tau0[0], tau0[1], offset[0], offset[1], self._s, self._now, d.w, d.target, d.rate,
            d.running, d.u, d.alpha, origin[0], origin[1], ramp.w, self._mode,
            self._inadmissible_reported, self.stick_count, end_s, code, touch, phase.theta0,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, tau_at_end]
        st[L.ST_X:L.ST_X + 5] = self._x
        if phase is not _NO_PHASE and phase is not self._kernel_phase:
            ks.R[:, :phase.R.shape[1]] = phase.R
            self._kernel_phase = phase
        w = self._search_work
        ks.work[:] = (w.scan_steps, w.splits, 0, self._phases)
        return st[L.ST_BUILDS]

    def _unpack_state(self, builds: float) -> list:
        """Read the integrator's state back from the kernel's arrays; return them as floats."""
        ks = self._kernel
        values = ks.st.tolist()
        self._tau0 = (values[L.ST_TAU0_HI], values[L.ST_TAU0_LO])
        self._offset = (values[L.ST_OFF_HI], values[L.ST_OFF_LO])
        self._s = values[L.ST_S]
        self._now = values[L.ST_NOW]
        d = self._drive
        running = values[L.ST_RUNNING] != 0.0
        if values[L.ST_W] != d.w or running != d.running:
            self._drive = DriveState(values[L.ST_W], d.target, d.rate, running, d.u, d.alpha)
        self._mode = int(values[L.ST_MODE])
        self._inadmissible_reported = values[L.ST_INADMISSIBLE] != 0.0
        self.stick_count = int(values[L.ST_STICKS])
        code = int(values[L.ST_END_REASON])
        if code == L.END_UNKNOWN:
            self._end = None
        else:
            self._end = self._timed_end = PhaseEnd(values[L.ST_END_S], L.END_NAMES[code],
                                                   values[L.ST_END_TOUCH] != 0.0)
            self._end_tau = values[L.ST_TAU_AT_END]
        self._x = ks.st[L.ST_X:L.ST_X + 5].copy()
        if values[L.ST_BUILDS] != builds:
            system = self._systems.get(self._params, self._mode)
            ended = self._phase
            self._phase = self._kernel_phase = Phase(
                ks.R[:, :5 + 2 * system.modes.size].copy(), system.modes,
                values[L.ST_THETA0], system.alpha, system.mode_rates)
            self._phase_system = system
            self._functions = None
            if ended is not None:
                ended.release()
        w = self._search_work
        w.scan_steps, w.splits, _, self._phases = ks.work.tolist()
        return values

    def _compiled_run(self, tau_end, limit, finished, zero_length, sample_at, pos, out, step):
        """Run phases compiled towards tau_end; return (stop code, finished, zero_length, pos)."""
        ks = self._kernel
        builds = self._pack_state()
        st = ks.st
        st[L.ST_FINISHED], st[L.ST_ZERO_LENGTH], st[L.ST_POS] = finished, zero_length, pos
        if out is None:
            code = ks.call(L.RUN, self._pack, tau_end, -1 if limit is None else limit)
        else:
            code = ks.call(L.RUN, self._pack, tau_end, -1 if limit is None else limit,
                           sample_at, step, out.tau.base, out.mode)
        values = self._unpack_state(builds)
        self._fold_audit()
        return (code, int(values[L.ST_FINISHED]), int(values[L.ST_ZERO_LENGTH]),
                int(values[L.ST_POS]))

    def _compiled_start(self, happened=()) -> None:
        """``_start`` compiled: build the phase of the present mode and search its end."""
        builds = self._pack_state()
        code = self._kernel.call(L.START, self._pack)
        self._unpack_state(builds)
        if code == L.STOP_SPLIT_LIMIT:
            raise self._split_limit(list(happened))

    def _compiled_search(self, s_from: float, happened=()) -> None:
        """``_search`` compiled."""
        builds = self._pack_state()
        self._kernel.st[L.ST_S] = s_from
        code = self._kernel.call(L.SEARCH, self._pack)
        self._unpack_state(builds)
        if code == L.STOP_SPLIT_LIMIT:
            raise self._split_limit(list(happened))

    def _compiled_settle(self, cause: str, prior=()) -> List[Event]:
        """``_settle`` compiled (no touch, nothing known to be violated)."""
        ks = self._kernel
        builds = self._pack_state()
        ks.st[L.ST_CAUSE] = L.END_CODES.get(cause, L.CAUSE_EXTERNAL)
        code = ks.call(L.SETTLE, self._pack)
        self._unpack_state(builds)
        events = ks.take_events(cause)
        if code == L.STOP_SPLIT_LIMIT:
            raise self._split_limit(list(prior) + events)
        return events

    def _split_limit(self, happened) -> WorkLimitExceeded:
        st = self._kernel.st
        message = split_limit_message(float(st[L.ST_SPLIT_A]), float(st[L.ST_SPLIT_B]))
        from stickslip_ros.core.equations import MODE_NAMES
        return WorkLimitExceeded(f'{message} at tau={self._now!r} ({MODE_NAMES[self._mode]})',
                                 tau=self._now, events=happened)

    def _compiled_point(self, s: float) -> tuple:
        """Return the outputs of the current phase at local time s (compiled)."""
        phase = self._phase
        return point_tuple(phase.R, phase.lam.size, phase.lam, phase.theta0, phase.alpha, s)

    def _compiled_samples(self, sample_at, pos: int, count: int, step: float, out) -> None:
        """Evaluate the next ``count`` samples in the current phase into ``out`` (compiled)."""
        phase = self._phase
        samples(phase.R, phase.lam.size, phase.lam, phase.theta0, phase.alpha, self._tau0[0],
                self._tau0[1], self._offset[0], self._offset[1], self._mode, sample_at, pos,
                count, step, out.tau.base, out.mode)

    def _compiled_audit(self, sa: float, sb: float) -> None:
        """Add the energy integrals over [sa, sb] of the current phase (compiled)."""
        phase, p = self._phase, self._params
        audit_stretch(phase.R, phase.lam.size, phase.lam, phase.theta0, phase.alpha, sa, sb,
                      self._pack.sysf[self._mode + 1, L.SYS_PANEL], p.model == 'one_mass',
                      p.sigma, p.D, self._kernel.audit)
        self._fold_audit()

    def _fold_audit(self) -> None:
        a = self._kernel.audit
        if a.any():
            e = self._account.audit
            e.drive_work += float(a[0])
            e.damper_dissipation += float(a[1])
            e.friction_dissipation += float(a[2])
            a[:] = 0.0
