"""
Disturbances of a running integrator: what can be done to the rig at its present tau.

``IntegratorDisturbances`` is the disturbance half of ``HybridIntegrator``'s API (its base class):
the sudden disturbance of section 6 (``stop_mass``), velocity and displacement kicks, a new drive
setpoint, new parameters.  Each changes the run's state (``run_state.RunState``), the drive or the
parameters at the present tau, reports a ``disturbance`` event with the state before, and settles
the mode there (eqs. 5, 6, 9) as a switching point does, through the integrator's engine.
"""

import math
from typing import List, Sequence, Tuple

import numpy as np

from stickslip_ros.core.budget import STATE_LIMIT
from stickslip_ros.core.double_double import add
from stickslip_ros.core.energy import stored_energy
from stickslip_ros.core.equations import X_ETA, XI1, XI1_DOT, XI2, XI2_DOT
from stickslip_ros.core.model import Parameters, RANGES
from stickslip_ros.core.results import Event


class IntegratorDisturbances:
    """The disturbances of ``HybridIntegrator``: on its ``_state``, settled by its ``_settle``."""

    def stop_mass(self) -> List[Event]:
        """Sudden disturbance of section 6: xi2' := 0 now."""
        return self._disturb('stop', set_xi2_dot=0.0)

    def kick(self, d_xi1_dot: float = 0.0, d_xi2_dot: float = 0.0) -> List[Event]:
        """Velocity kick on the masses now (ValueError, with the reason, if refused)."""
        events, refused = self.kick_all([(d_xi1_dot, d_xi2_dot)])
        if refused:
            raise ValueError(refused[0])
        return events

    def displace(self, d_xi1: float = 0.0, d_xi2: float = 0.0) -> List[Event]:
        """Displacement kick on the masses now."""
        return self._disturb('displacement', dx=(d_xi1, d_xi2, 0.0, 0.0),
                             info={'d_xi1': d_xi1, 'd_xi2': d_xi2})

    def set_setpoint(self, velocity: float) -> List[Event]:
        """Set the drive velocity setpoint, reached at rate |a| from the present mean velocity."""
        lo, hi, meaning = RANGES['setpoint']
        if not lo <= velocity <= hi:
            raise ValueError(f'setpoint ({meaning}) must lie in [{lo:g}, {hi:g}], '
                             f'got {velocity!r}')
        return self._disturb('setpoint', drive=lambda d: d.with_setpoint(velocity),
                             info={'velocity': velocity})

    def set_parameters(self, params: Parameters) -> List[Event]:
        """Adopt new parameters now; the state is kept (a model change needs ``reset``)."""
        params = params.validate()
        old = self._state.params
        if params.model != old.model:
            raise ValueError('changing the model needs a reset')

        def drive(d):
            d = d.with_parameters(params)
            if params.setpoint != old.setpoint:
                d = d.with_setpoint(params.setpoint)
            return d
        return self._disturb('parameters', params=params, drive=drive,
                             info={'changed': {k: v for k, v in params.as_dict().items()
                                               if old.as_dict()[k] != v}})

    def kick_all(self, kicks: Sequence[Tuple[float, float]]) -> Tuple[List[Event], dict]:
        """
        Velocity kicks at one instant, applied together; the mode settles once, after them.

        No time passes between kicks at one instant, so the contact acts on the state after
        all of them: their velocities add, and eqs. (5), (6), (9) choose the mode there, once.
        ``kicks`` holds (d_xi1_dot, d_xi2_dot) pairs.  Return (events, refused): one
        ``disturbance`` event per applied kick, in order, each with the state at the instant
        before the kicks, then the settle's events; ``refused`` maps the index of a kick
        that is not applied to the reason (it would put the state beyond STATE_LIMIT, or
        kick the absent mass M of the one-mass model).
        """
        y, x = self._instant_state()
        changed = x.copy()
        infos, refused = [], {}
        positions_fine = all(abs(changed[i]) <= STATE_LIMIT for i in (XI1, XI2, X_ETA))
        one_mass = self._state.params.model == 'one_mass'
        for i, (d_xi1_dot, d_xi2_dot) in enumerate(kicks):
            info = {'d_xi1_dot': d_xi1_dot, 'd_xi2_dot': d_xi2_dot}
            if one_mass and d_xi1_dot:
                refused[i] = NO_XI1
                continue
            xi1_dot, xi2_dot = changed[XI1_DOT] + d_xi1_dot, changed[XI2_DOT] + d_xi2_dot
            if not (positions_fine and abs(xi1_dot) <= STATE_LIMIT
                    and abs(xi2_dot) <= STATE_LIMIT):
                refused[i] = _beyond('impulse', info)
                continue
            changed[XI1_DOT], changed[XI2_DOT] = xi1_dot, xi2_dot
            infos.append(info)
        if not infos:
            return [], refused
        return self._restart('impulse', y, x, changed, infos), refused

    def _instant_state(self):
        """Return the outputs and the state at the present tau."""
        st = self._state
        s = st.s
        y, x = st.state_at(s)
        if s <= math.ulp(st.now):
            # No time tau can show has passed since the phase began: its start state itself,
            # not its evaluation (whose roundoff would give a sliding mass at rest a velocity
            # of 1e-16, and a sign that chooses the next mode).
            x = st.x
        return y, x

    def _disturb(self, kind, dx=None, set_xi2_dot=None, drive=None, params=None, info=None):
        """Change state, drive or parameters at the current tau and restart."""
        y, x = self._instant_state()
        changed = x.copy()
        if dx is not None:
            # (kicks, xi1' among them, go through kick_all)
            if self._state.params.model == 'one_mass' and dx[0]:
                raise ValueError(NO_XI1)
            changed[[XI1, XI2, XI1_DOT, XI2_DOT]] += dx
        if set_xi2_dot is not None:
            changed[XI2_DOT] = set_xi2_dot
        if not np.abs(changed).max() <= STATE_LIMIT:
            raise ValueError(_beyond(kind, info))
        return self._restart(kind, y, x, changed, [info or {}], drive=drive, params=params)

    def _restart(self, kind, y, x, changed, infos, drive=None, params=None):
        """Restart the phase at the current tau from ``changed``; one event per ``infos``."""
        st = self._state
        s = st.s
        st.tau0 = add(st.tau0, s)
        st.s = 0.0
        st.drive = st.drive.advanced(s)
        st.drive = st.ramp.synced(st.drive, st.tau0)
        # (the energy balance exists only where the integrator audits it)
        energy_before = stored_energy(st.params, x) if st.audit_energy else 0.0
        x = changed
        st.x = x
        if params is not None:
            st.params = params
            self._engine.adopt()
        if drive is not None:
            st.drive = drive(st.drive)
            st.restart_ramp()
        if st.params.model == 'one_mass':
            x[XI1_DOT] = st.drive.velocity(st.tau0[0])
        if st.audit_energy:
            st.account.audit.disturbance_work += stored_energy(st.params, x) - energy_before
        tau = st.now
        before = st.mode
        snap_before = st.snapshot_from(y, tau, before)
        events = [Event(tau, 'disturbance', before, before, snap_before, {'type': kind, **info})
                  for info in infos]
        events.extend(self._settle(cause=kind, prior=events))
        return events


NO_XI1 = 'the one-mass model (Fig. 12) has no xi1 degree of freedom'


def _beyond(kind, info) -> str:
    return (f'{kind} refused: it would put the state beyond {STATE_LIMIT:g} '
            f'(or make it non-finite): {info}')
