"""
Reference solution of the hybrid stick-slip system with scipy ``solve_ivp`` and events.

Written independently of ``stickslip_ros``: it integrates the smooth phases with a general
Runge-Kutta solver (DOP853) and finds the switching points with ``solve_ivp``'s event location,
exactly what the core avoids.  Only the paper's drive is modelled (setpoint 0, eq. (7)).

State while sliding (mode +1 forward, -1 backward): y = (xi1, xi2, xi1', xi2').  Eq. (8) with
the general sign law of eq. (1)::

    mu xi1'' + 2 D (xi1' - xi2') + (1 + sigma) xi1 - xi2 = sigma eta
    xi2'' - 2 D (xi1' - xi2') - xi1 + xi2 = F,    F = -rho sgn(xi2') + 2 D* xi2'

State while sticking (mode 0): y = (xi1, xi1') with xi2 = xi2* fixed, eq. (9); the passive
contact force is F = xi2* - xi1 - 2 D xi1' (eq. (10)).

Switching (section 3): slide -> stick when xi2' = 0, stick -> slide when F reaches -1
(forward) or, in the bidirectional mode, +1 (backward).  In ``forward_only`` the paper's
restriction holds: a stick whose passive force exceeds +1 is kept but reported as
``inadmissible_stick`` (once per stick phase).  In ``bidirectional`` a slide that reaches
xi2' = 0 with |F| > 1 reverses at once.  A kick that makes xi2' negative starts a backward
slide under the sgn law in either mode; at its end F < -1 means an immediate forward slide.
"""

from dataclasses import dataclass, field
import math

import numpy as np
from scipy.integrate import solve_ivp

STICK, FORWARD, BACKWARD = 0, 1, -1
SLIP_KIND = {FORWARD: 'slip_forward', BACKWARD: 'slip_backward'}


@dataclass
class RefDisturbance:
    """A disturbance applied at tau: 'stop' (xi2' := 0), 'impulse' or 'displacement'."""

    kind: str
    tau: float
    d1: float = 0.0   # change of xi1' (impulse) or xi1 (displacement)
    d2: float = 0.0   # change of xi2' (impulse) or xi2 (displacement)


@dataclass
class RefEvent:
    """One switching point or discrete change of the reference solution."""

    tau: float
    kind: str
    mode_before: int
    mode_after: int
    state: np.ndarray          # (xi1, xi2, xi1', xi2') at tau, after the change
    info: dict = field(default_factory=dict)


@dataclass
class RefRun:
    """Sampled trajectory and event list of one reference run."""

    events: list
    tau: np.ndarray
    xi1: np.ndarray
    xi2: np.ndarray
    xi1_dot: np.ndarray
    xi2_dot: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    contact_force: np.ndarray
    mode: np.ndarray
    nfev: int = 0

    @property
    def stick_count(self):
        """Return the number of stick phases entered."""
        return sum(1 for e in self.events if e.mode_after == STICK and e.mode_before != STICK)

    def switching(self):
        """(tau, kind) of the mode changes only."""
        return [(e.tau, e.kind) for e in self.events if e.mode_before != e.mode_after]


class Groups:
    """The dimensionless groups of section 3, read from any Parameters-like object."""

    def __init__(self, p):
        if getattr(p, 'model', 'two_mass') != 'two_mass':
            raise ValueError('the scipy reference models the two-mass system only')
        if getattr(p, 'setpoint', 0.0) != 0.0:
            raise ValueError('the scipy reference models the paper drive only (setpoint 0)')
        self.mu, self.sigma, self.D = float(p.mu), float(p.sigma), float(p.D)
        self.v, self.a, self.u, self.alpha = float(p.v), float(p.a), float(p.u), float(p.alpha)
        self.rho, self.D_star = float(p.rho), float(p.D_star)
        self.direction = getattr(p, 'direction', 'forward_only')
        # Eq. (7): the mean drive velocity v + a tau reaches 0 at tau_s = -v/a.
        self.tau_s = -self.v / self.a if self.a < 0.0 else math.inf
        self.eta_s = self.drive_on(self.tau_s)[0] if math.isfinite(self.tau_s) else 0.0

    def drive_on(self, tau):
        """Drive position and velocity of eq. (7) before the stop."""
        eta = self.v * tau + 0.5 * self.a * tau * tau + self.u * math.sin(self.alpha * tau)
        eta_dot = self.v + self.a * tau + self.u * self.alpha * math.cos(self.alpha * tau)
        return eta, eta_dot

    def drive(self, tau):
        """Drive position and velocity; after tau_s it holds its last position."""
        if tau >= self.tau_s:
            return self.eta_s, 0.0
        return self.drive_on(tau)

    def trivial_solution(self):
        """
        Polynomial particular solution of eq. (8) for u = 0, derived by coefficient matching.

        With q(tau) = q0 + q1 tau + q2 tau^2 and the forcing f = f0 + f1 tau + f2 tau^2 of
        M q'' + C q' + K q = f, equating powers of tau gives K q2 = f2, K q1 + 2 C q2 = f1,
        K q0 + C q1 + 2 M q2 = f0.  Returns (q0, q1, q2), each (xi1, xi2).
        """
        mu, sigma, D, Ds = self.mu, self.sigma, self.D, self.D_star
        mass = np.diag([mu, 1.0])
        damping = np.array([[2 * D, -2 * D], [-2 * D, 2 * (D - Ds)]])  # D* term moved left
        stiffness = np.array([[1 + sigma, -1.0], [-1.0, 1.0]])
        f2 = np.array([sigma * self.a / 2, 0.0])
        f1 = np.array([sigma * self.v, 0.0])
        f0 = np.array([0.0, -self.rho])
        q2 = np.linalg.solve(stiffness, f2)
        q1 = np.linalg.solve(stiffness, f1 - 2 * damping @ q2)
        q0 = np.linalg.solve(stiffness, f0 - damping @ q1 - 2 * mass @ q2)
        return q0, q1, q2

    def initial_state(self):
        """Eq. (13): positions and velocities of the trivial solution at tau = 0."""
        q0, q1, _ = self.trivial_solution()
        return np.array([q0[0], q0[1], q1[0], q1[1]])

    def passive_force(self, xi1, xi2, xi1_dot):
        """Eq. (10) while sticking."""
        return xi2 - xi1 - 2 * self.D * xi1_dot


def _stop_tau(g, drive_velocity):
    """Tau at which the mean drive velocity v + a tau equals the given value (section 6)."""
    return (drive_velocity - g.v) / g.a


def simulate_reference(p, tau_end, dt=0.05, t_out_start=0.0, disturbances=(),
                       stop_at_drive_velocity=None, rtol=1e-10, atol=1e-12,
                       method='DOP853', max_step=np.inf):
    """Integrate from the trivial solution to tau_end; sample every dt from t_out_start."""
    g = Groups(p)
    dist = [d if isinstance(d, RefDisturbance) else RefDisturbance(*d) for d in disturbances]
    if stop_at_drive_velocity is not None:
        dist.append(RefDisturbance('stop', _stop_tau(g, stop_at_drive_velocity)))
    fixed = [(d.tau, 1, i, d) for i, d in enumerate(dist)]
    if g.tau_s <= tau_end:
        fixed.append((g.tau_s, 0, -1, None))       # the drive stop before same-tau disturbances
    fixed.sort(key=lambda item: item[:3])

    n_out = int(math.floor((tau_end - t_out_start) / dt + 1e-9)) + 1
    grid = t_out_start + dt * np.arange(max(n_out, 0))
    out_t, out_y, out_mode = [], [], []
    events = []
    nfev = 0

    y = g.initial_state()
    mode = FORWARD if y[3] > 0 else (BACKWARD if y[3] < 0 else STICK)
    drive_stopped = False
    inadmissible_seen = False
    tau = 0.0
    mu, sigma, D, Ds, rho = g.mu, g.sigma, g.D, g.D_star, g.rho

    def eta_of(t):
        if drive_stopped:
            return g.eta_s
        return g.v * t + 0.5 * g.a * t * t + g.u * math.sin(g.alpha * t)

    def record(kind, before, after, state, **info):
        events.append(RefEvent(tau, kind, before, after, np.array(state, dtype=float), info))

    def settle(state, before):
        """Mode entered from a state with a changed velocity or force (after disturbances)."""
        if state[3] > 0:
            return FORWARD
        if state[3] < 0:
            return BACKWARD
        F = g.passive_force(state[0], state[1], state[2])
        if F <= -1.0:
            return FORWARD
        if F >= 1.0 and g.direction == 'bidirectional':
            return BACKWARD
        return STICK

    while True:
        i_fixed = next((k for k, item in enumerate(fixed) if item[0] >= tau), None)
        t_stop = min(fixed[i_fixed][0], tau_end) if i_fixed is not None else tau_end
        last = t_stop >= tau_end and (i_fixed is None or fixed[i_fixed][0] > tau_end)
        sel = (grid >= tau) & ((grid < t_stop) | (last & (grid <= t_stop)))
        t_eval = grid[sel]
        hit = None
        if t_stop > tau:
            if mode == STICK:
                x2s = y[1]

                def rhs(t, z, x2s=x2s):
                    a1 = (sigma * eta_of(t) - 2 * D * z[1] - (1 + sigma) * z[0] + x2s) / mu
                    return [z[1], a1]

                def breakaway_fwd(t, z, x2s=x2s):
                    return x2s - z[0] - 2 * D * z[1] + 1.0
                breakaway_fwd.terminal, breakaway_fwd.direction = True, -1

                def breakaway_back(t, z, x2s=x2s):
                    return x2s - z[0] - 2 * D * z[1] - 1.0
                breakaway_back.terminal = g.direction == 'bidirectional'
                breakaway_back.direction = 1

                def full(z, x2s=x2s):
                    z = np.atleast_2d(z.T).T
                    return np.vstack([z[0], np.full_like(z[0], x2s), z[1], np.zeros_like(z[0])])
                sol = solve_ivp(rhs, (tau, t_stop), [y[0], y[2]], method=method, rtol=rtol,
                                atol=atol, events=[breakaway_fwd, breakaway_back],
                                dense_output=True, max_step=max_step)
                if sol.status == 1:
                    k = 0 if sol.t_events[0].size else 1
                    hit = (sol.t_events[k][-1], k)
                if g.direction == 'forward_only' and not inadmissible_seen:
                    # Reported once per stick phase: its first crossing of +1.
                    for t_in, z_in in zip(sol.t_events[1][:1], sol.y_events[1][:1]):
                        inadmissible_seen = True
                        events.append(RefEvent(t_in, 'inadmissible_stick', STICK, STICK,
                                               full(z_in)[:, 0], {'contact_force': 1.0}))
            else:
                s = float(mode)

                def rhs(t, z, s=s):
                    rel = 2 * D * (z[2] - z[3])
                    a1 = (sigma * eta_of(t) - rel - (1 + sigma) * z[0] + z[1]) / mu
                    a2 = rel + z[0] - z[1] - rho * s + 2 * Ds * z[3]
                    return [z[2], z[3], a1, a2]

                def velocity_zero(t, z):
                    return z[3]
                velocity_zero.terminal, velocity_zero.direction = True, -s

                def full(z):
                    return np.atleast_2d(z.T).T
                sol = solve_ivp(rhs, (tau, t_stop), y, method=method, rtol=rtol, atol=atol,
                                events=[velocity_zero], dense_output=True, max_step=max_step)
                if sol.status == 1:
                    hit = (sol.t_events[0][-1], 0)
            if sol.status < 0:
                raise RuntimeError(f'solve_ivp failed at tau={tau}: {sol.message}')
            nfev += sol.nfev
            t_end_phase = hit[0] if hit is not None else t_stop
            if hit is not None or not last:
                t_eval = t_eval[t_eval < t_end_phase]
            if t_eval.size:
                out_t.append(t_eval)
                out_y.append(full(sol.sol(t_eval)))
                out_mode.append(np.full(t_eval.size, mode))
            # The last solver point is the event (terminal) or t_stop.
            y_end = full(sol.y[:, -1])[:, 0].copy()
            if hit is not None:
                y_hit = y_end
            else:
                y = y_end
        elif t_eval.size:
            out_t.append(t_eval)
            out_y.append(np.repeat(y[:, None], t_eval.size, axis=1))
            out_mode.append(np.full(t_eval.size, mode))

        if hit is not None:
            tau, k = hit
            if tau > tau_end:
                tau = tau_end
                break
            before = mode
            y = y_hit
            F = g.passive_force(y[0], y[1], y[2])
            if before == STICK:
                mode = FORWARD if k == 0 else BACKWARD
                y[3] = 0.0
                record(SLIP_KIND[mode], before, mode, y, contact_force=-1.0 if k == 0 else 1.0)
            else:
                y[3] = 0.0
                if g.direction == 'bidirectional' and F > 1.0:
                    mode = BACKWARD
                elif F < -1.0 or (before == FORWARD and F <= -1.0):
                    # The spring pulls m forward beyond the threshold: no stick.  From a
                    # backward slide this is a reversal; from a forward one a grazing touch
                    # with zero acceleration (rho = 1, F = -rho), sliding on.
                    if before == FORWARD:
                        record('touch', before, before, y, contact_force=F)
                        continue
                    mode = FORWARD
                else:
                    mode = STICK
                if mode == STICK:
                    record('stick', before, mode, y, contact_force=F)
                    inadmissible_seen = g.direction == 'forward_only' and F >= 1.0
                    if inadmissible_seen:
                        record('inadmissible_stick', STICK, STICK, y, contact_force=F)
                else:
                    record(SLIP_KIND[mode], before, mode, y, contact_force=F)
            continue

        tau = t_stop
        if i_fixed is None or fixed[i_fixed][0] > tau_end:
            break
        # Apply every fixed-time change at this tau, in order.
        while i_fixed < len(fixed) and fixed[i_fixed][0] == tau:
            _, prio, _, d = fixed[i_fixed]
            i_fixed += 1
            before = mode
            if d is None:
                drive_stopped = True
                record('drive_stop', before, before, y)
                continue
            y = y.copy()
            if d.kind == 'stop':
                y[3] = 0.0
            elif d.kind == 'impulse':
                y[2] += d.d1
                y[3] += d.d2
            elif d.kind == 'displacement':
                y[0] += d.d1
                y[1] += d.d2
            else:
                raise ValueError(f'unknown disturbance {d.kind!r}')
            if mode == STICK and y[3] == 0.0:
                F = g.passive_force(y[0], y[1], y[2])
                new = FORWARD if F <= -1.0 else (
                    BACKWARD if F >= 1.0 and g.direction == 'bidirectional' else STICK)
            elif mode != STICK and y[3] * mode > 0:
                new = mode
            else:
                new = settle(y, before)
            names = ('d_xi1_dot', 'd_xi2_dot') if d.kind == 'impulse' else ('d_xi1', 'd_xi2')
            record('disturbance', before, before, y, type=d.kind,
                   **({} if d.kind == 'stop' else dict(zip(names, (d.d1, d.d2)))))
            if new != before:
                kind = 'stick' if new == STICK else SLIP_KIND[new]
                record(kind, before, new, y)
                if new == STICK:
                    F = g.passive_force(y[0], y[1], y[2])
                    inadmissible_seen = g.direction == 'forward_only' and F >= 1.0
                    if inadmissible_seen:
                        record('inadmissible_stick', STICK, STICK, y, contact_force=F)
            mode = new
        fixed = fixed[i_fixed:]
        if tau >= tau_end:
            break

    t = np.concatenate(out_t) if out_t else np.zeros(0)
    ys = np.hstack(out_y) if out_y else np.zeros((4, 0))
    modes = np.concatenate(out_mode) if out_mode else np.zeros(0, int)
    eta = np.array([g.drive(ti)[0] for ti in t])
    eta_dot = np.array([g.drive(ti)[1] for ti in t])
    F = np.where(modes == STICK, g.passive_force(ys[0], ys[1], ys[2]),
                 -rho * modes + 2 * Ds * ys[3])
    return RefRun(events, t, ys[0], ys[1], ys[2], ys[3], eta, eta_dot, F, modes.astype(int),
                  nfev)
