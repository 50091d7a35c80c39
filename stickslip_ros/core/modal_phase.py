"""
Exact solution of one smooth phase: sliding (eq. 8) or sticking (eq. 9), in modal form.

Within a phase the motion obeys a linear system with constant matrix (``equations``),

    x' = A x + B phi(s),   phi(s) = [1, s, s**2, sin(theta0 + alpha s), cos(theta0 + alpha s)],

because the drive (eq. 7) is a quadratic polynomial plus a harmonic.  Its solution is exact in
modal form, x(s) = P phi(s) + V exp(Lambda s) c, with the particular part P solved in closed form
(polynomial and harmonic columns separately) and c = V^-1 (x(0) - P phi(0)).

Every output (positions, velocities, contact force of eq. (10), drive) is then an exponential
polynomial y(s) = q . phi(s) + Re sum_k gamma_k exp(lambda_k s), which the event search evaluates
in vectorised form and bounds rigorously (``event_functions.ScalarFunction``).  Where the modal
form is ill-conditioned the phase falls back to the augmented exponential (``augmented``).
"""

import cmath
import math
from typing import Optional, Sequence, Union

import numpy as np

from stickslip_ros.core.augmented import AugmentedPhase
from stickslip_ros.core.equations import equations, N_OUT
from stickslip_ros.core.event_functions import ScalarFunction

_ALL_ROWS = slice(None)
METHODS = ('auto', 'modal', 'augmented')
# A phase is restarted after this many scan steps (its end searched on a tabulated grid) ...
RESTART_STEPS = 512
# ... or once its fastest growing mode has grown by exp(GROWTH_PER_PHASE), so that values
# within a phase stay far from overflow however unstable the sliding.
GROWTH_PER_PHASE = 32.0


def basis(s, theta0: float, alpha: float) -> np.ndarray:
    """Evaluate the forcing basis phi(s), shape (5, len(s))."""
    s = np.asarray(s, dtype=float)
    theta = theta0 + alpha * s
    out = np.empty((5,) + s.shape)
    out[0] = 1.0
    out[1] = s
    np.multiply(s, s, out=out[2])
    np.sin(theta, out=out[3])
    np.cos(theta, out=out[4])
    return out


def grid_step(fastest: float) -> float:
    """
    Step of the event scan for a system whose fastest rate is ``fastest`` (1/tau).

    A fraction of the shortest period, so that the chord bound of ``root_search`` is tight: the
    scan costs 1 / grid_step steps per unit tau.
    """
    return min(1.0, 0.5 / max(fastest, 1e-3))


class ScanGrid:
    """
    The forcing and modal basis of one mode system tabulated on the scan grid s_j = j h.

    Every phase of a system is scanned on the same local grid, so the basis (1, s, s**2,
    cos(alpha s), sin(alpha s), exp(sigma_k s) cos(omega_k s), exp(sigma_k s) sin(omega_k s)) is
    computed once; an event function and its derivative on the whole grid are then one small
    matrix product (``ScalarFunction.scan_coefficients``).  Below the basis, ``extended`` holds
    growth[k, j], the largest exp(sigma_k s) on [s_j, s_(j+1)], for the chord bound of
    ``root_search``, and a row of ones.
    """

    def __init__(self, lam: np.ndarray, alpha: float, h: float, steps: int):
        self.h, self.steps = h, steps
        s = h * np.arange(steps + 1)
        table = np.empty((5 + 2 * lam.size, steps + 1))
        table[0] = 1.0
        table[1] = s
        table[2] = s * s
        table[3] = np.cos(alpha * s)
        table[4] = np.sin(alpha * s)
        growth = np.empty((lam.size, steps))
        for k, mode in enumerate(lam.tolist()):
            decay = np.exp(mode.real * s)
            table[5 + 2 * k] = decay * np.cos(mode.imag * s)
            table[6 + 2 * k] = decay * np.sin(mode.imag * s)
            growth[k] = np.maximum(decay[:-1], decay[1:])
        self.s = s
        # [table; growth; 1] with growth padded by one column: one product gives g, g' and the
        # |g''| bound of every interval (see ScalarFunction.scan_coefficients)
        self.extended = np.vstack([table, np.hstack([growth, growth[:, -1:]]),
                                   np.ones((1, steps + 1))])


class ModeSystem:
    """
    The constant matrices of one mode (stick, slip forward or backward) of one model.

    Eigen-decompositions and inverses are computed once per parameter set and mode; each phase
    then costs a few small matrix-vector products.  ``method``: 'modal', 'augmented', or 'auto'
    (modal unless the eigenvector matrix is ill-conditioned or the harmonic resonates).
    """

    def __init__(self, params, mode: int, method: str = 'auto'):
        if method not in METHODS:
            raise ValueError(f'method must be one of {METHODS}, got {method!r}')
        self.params = params
        self.mode = mode
        self._scan = None    # the ScanGrid, tabulated on first use
        eq = equations(params, mode)
        self.n = eq.n
        self.A = A = eq.A
        self.b_eta, self.b_eta_dot, self.b_const, self.b_star = (eq.b_eta, eq.b_eta_dot,
                                                                 eq.b_const, eq.b_star)
        self.Cx = eq.Cx
        self.d_const, self.d_star, self.d_eta, self.d_eta_dot = (eq.d_const, eq.d_star,
                                                                 eq.d_eta, eq.d_eta_dot)
        # the full state's components that form x: a slice where they are contiguous (cheaper)
        rows = list(eq.state_rows)
        contiguous = rows == list(range(rows[0], rows[0] + len(rows))) if rows else True
        self.state_index = slice(rows[0], rows[0] + len(rows)) if rows and contiguous else (
            rows if rows else slice(0, 0))
        self.alpha = alpha = params.alpha
        # Modal form unless the matrix is (nearly) defective (critical damping) or the
        # harmonic resonates with an undamped eigenvalue; then the augmented exponential.
        self.modal = True
        if self.n:
            lam, V = np.linalg.eig(A)
            self.lam = lam
            self.V = V
            self.Ainv = np.linalg.inv(A)
            self.modal = method == 'modal' or (
                method == 'auto' and np.linalg.cond(V) < 1e8
                and np.min(np.abs(lam - 1j * alpha)) > 1e-6)
            if self.modal:
                Vinv = np.linalg.inv(V)
                self.harmonic_inverse = np.linalg.inv(1j * alpha * np.eye(self.n) - A)
                # A is real: keep one eigenvalue of each conjugate pair with weight 2
                # (Re(g e^ls) + Re(conj(g) e^conj(l)s) = 2 Re(g e^ls)): half the work.
                sel = np.flatnonzero(lam.imag >= 0.0)
                if np.count_nonzero(lam.imag > 0) != np.count_nonzero(lam.imag < 0):
                    sel = np.arange(self.n)
                weight = np.where(lam.imag[sel] > 0.0, 2.0, 1.0)
                if sel.size == self.n:
                    weight = np.ones(self.n)
                self.modes = lam[sel]
                self.mode_rates = self.modes.tolist()
                self.Vinv_modes = Vinv[sel]
                self.CV_modes = (self.Cx @ V)[:, sel] * weight
            fastest = max(float(np.max(np.abs(lam))), alpha)
            if not self.modal:
                # the augmented bound grows as exp(|M| h): keep |M| h of order one
                fastest = max(fastest, float(np.linalg.norm(A, 2)))
            self.growth = max(0.0, float(np.max(lam.real)))
        else:
            self.lam = np.zeros(0, complex)
            self.modes = self.lam
            self.mode_rates = []
            self.CV_modes = np.zeros((N_OUT, 0), complex)
            fastest = alpha
            self.growth = 0.0
        self.grid_step = grid_step(fastest)
        # the local time after which a phase of this system is restarted
        self.restart_length = RESTART_STEPS * self.grid_step
        if self.growth > 0.0:
            self.restart_length = min(self.restart_length, GROWTH_PER_PHASE / self.growth)
        if self.modal:
            self._linear_maps()

    def scan_grid(self, steps: int) -> Optional[ScanGrid]:
        """Return the ScanGrid with ``steps`` intervals of grid_step (None if augmented)."""
        grid = self._scan
        if grid is None or grid.steps != steps:
            grid = self._scan = (ScanGrid(self.modes, self.alpha, self.grid_step, steps)
                                 if self.modal else None)
        return grid

    def _linear_maps(self):
        """
        Q and the columns 0, 3, 4 of P as matrices acting on f = [eta, eta', 1, xi2*].

        Both are linear in the forcing coefficients, so each phase then costs two small
        matrix-vector products instead of the column-by-column solution.
        """
        n = self.n
        self.Q_map = np.zeros((N_OUT * 5, 12))
        self.P_map = np.zeros((3 * n, 12))
        for k in range(12):
            f = np.zeros(12)
            f[k] = 1.0
            B = self.b_eta[:, None] * f[:5] + self.b_eta_dot[:, None] * f[5:10]
            B[:, 0] += self.b_const * f[10] + self.b_star * f[11]
            Dphi = self.d_eta[:, None] * f[:5] + self.d_eta_dot[:, None] * f[5:10]
            Dphi[:, 0] += self.d_const * f[10] + self.d_star * f[11]
            Q = Dphi
            if n:
                P = self._polynomial_particular(B)
                W = self.harmonic_inverse @ (B[:, 3] + 1j * B[:, 4])
                P[:, 3] = W.real
                P[:, 4] = W.imag
                Q = self.Cx @ P + Dphi
                self.P_map[:, k] = P[:, [0, 3, 4]].T.ravel()
            self.Q_map[:, k] = Q.ravel()
        if n:
            self.R_map = self._real_coefficient_map()

    def _real_coefficient_map(self):
        """
        Return the matrix that maps z = [x0, f, sin(theta0) f, cos(theta0) f] to a phase's R.

        R = [Q | Re Gamma_0, -Im Gamma_0, ...] (see ``Phase``) is linear in z: Q = Q_map f,
        and Gamma = CV (Vinv (x0 - P phi(0))) with P phi(0) = P_0 f + sin(theta0) P_3 f
        + cos(theta0) P_4 f.  One real product per phase then gives all its coefficients.
        """
        n, k = self.n, self.modes.size
        P0, P3, P4 = self.P_map.reshape(3, n, 12)
        Vinv = self.Vinv_modes
        Cz = np.hstack([Vinv, -Vinv @ P0, -Vinv @ P3, -Vinv @ P4])    # modal coefficients
        prod = self.CV_modes[:, :, None] * Cz[None, :, :]
        R_map = np.zeros((N_OUT, 5 + 2 * k, n + 36))
        R_map[:, :5, n:n + 12] = self.Q_map.reshape(N_OUT, 5, 12)
        R_map[:, 5::2, :] = prod.real
        R_map[:, 6::2, :] = -prod.imag
        return R_map.reshape(N_OUT * (5 + 2 * k), n + 36)

    def _polynomial_particular(self, B):
        """Columns 0-2 of P for the quadratic part of the forcing (A is never singular)."""
        Ainv = self.Ainv
        P = np.zeros((self.n, 5))
        P[:, 2] = -Ainv @ B[:, 2]
        P[:, 1] = Ainv @ (2.0 * P[:, 2] - B[:, 1])
        P[:, 0] = Ainv @ (P[:, 1] - B[:, 0])
        return P

    def _forcing(self, eta_coef, eta_dot_coef, xi2_star):
        B = self.b_eta[:, None] * eta_coef + self.b_eta_dot[:, None] * eta_dot_coef
        B[:, 0] += self.b_const + self.b_star * xi2_star
        Dphi = self.d_eta[:, None] * eta_coef + self.d_eta_dot[:, None] * eta_dot_coef
        Dphi[:, 0] += self.d_const + self.d_star * xi2_star
        return B, Dphi

    def particular_outputs(self, eta_coef, eta_dot_coef, xi2_star: float = 0.0) -> np.ndarray:
        """Return Q of the polynomial particular solution (harmonic part of the forcing zero)."""
        B, Dphi = self._forcing(eta_coef, eta_dot_coef, xi2_star)
        if not self.n:
            return Dphi
        return self.Cx @ self._polynomial_particular(B) + Dphi

    def phase(self, x0: np.ndarray, eta_coef, eta_dot_coef, xi2_star: float,
              theta0: float) -> Union['Phase', AugmentedPhase]:
        """Exact phase from state x0 with the given forcing coefficients."""
        if self.n and not self.modal:
            B, Dphi = self._forcing(eta_coef, eta_dot_coef, xi2_star)
            return AugmentedPhase(self.A, B, self.Cx, Dphi, x0, theta0, self.alpha)
        f = [*eta_coef, *eta_dot_coef, 1.0, float(xi2_star)]
        if not self.n:
            R = (self.Q_map @ np.array(f)).reshape(N_OUT, 5)
        else:
            sn, cs = math.sin(theta0), math.cos(theta0)
            z = np.array([*x0.tolist(), *f, *[sn * v for v in f], *[cs * v for v in f]])
            R = (self.R_map @ z).reshape(N_OUT, 5 + 2 * self.modes.size)
        return Phase(R, self.modes, theta0, self.alpha, self.mode_rates)


class Phase:
    """
    Outputs y(s) = Q phi(s) + Re(Gamma exp(lambda s)) of one phase.

    Held in real form, R = [Q | Re Gamma_0, -Im Gamma_0, Re Gamma_1, ...], so that
    y(s) = R [phi(s); Re e^(lambda_0 s), Im e^(lambda_0 s), ...] (see ``piecewise_outputs``).
    """

    __slots__ = ('R', 'lam', 'theta0', 'alpha', '_functions', '_rates')

    def __init__(self, R, lam, theta0, alpha, rates=None):
        self.R, self.lam = R, lam
        self._rates = lam.tolist() if rates is None else rates    # lam as a list
        self.theta0, self.alpha = theta0, alpha
        # the same phase is asked for its event functions by the admissibility check and
        # by the event search: build each once
        self._functions = {}

    @property
    def Q(self):
        """Coefficients of phi(s), (N_OUT, 5)."""
        return self.R[:, :5]

    @property
    def Gamma(self):
        """Complex modal coefficients, (N_OUT, len(lam))."""
        return self.R[:, 5::2] - 1j * self.R[:, 6::2]

    def release(self) -> None:
        """Drop the event functions (the phase has ended; it is only sampled from now on)."""
        self._functions = {}

    def outputs(self, s, rows=_ALL_ROWS) -> np.ndarray:
        """Evaluate the outputs at local times s: array (rows, len(s))."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        Q, Gamma = self.Q, self.Gamma
        if rows is not _ALL_ROWS:
            Q, Gamma = Q[rows], Gamma[rows]
        y = Q @ basis(s, self.theta0, self.alpha)
        if self.lam.size:
            y += (Gamma @ np.exp(self.lam[:, None] * s)).real
        return y

    def point(self, s: float) -> np.ndarray:
        """Evaluate all outputs at one local time s: array (N_OUT,), the per-switch case."""
        # the basis of the real form R from scalar math: one small product, no arrays of
        # exponentials (twice as fast for the few modes of a phase)
        theta = self.theta0 + self.alpha * s
        b = [1.0, s, s * s, math.sin(theta), math.cos(theta)]
        for rate in self._rates:
            z = cmath.exp(rate * s)
            b += (z.real, z.imag)
        return self.R @ np.array(b)

    def function(self, row: int, sign: float = 1.0, const: float = 0.0) -> ScalarFunction:
        """Return the event function sign*y_row + const as a ScalarFunction."""
        key = (row, sign, const)
        f = self._functions.get(key)
        if f is None:
            r = [sign * v for v in self.R[row].tolist()]
            q = r[:5]
            q[0] += const
            gamma = [complex(a, -b) for a, b in zip(r[5::2], r[6::2])]
            f = ScalarFunction(q, gamma, self.lam, self.theta0, self.alpha, rates=self._rates)
            self._functions[key] = f
        return f


def piecewise_outputs(phases: Sequence, s: np.ndarray, counts, step: Optional[float] = None,
                      out: Optional[np.ndarray] = None) -> np.ndarray:
    """
    Evaluate the outputs of many phases at once: phase k at the next counts[k] local times s.

    What sampling and the energy audit need after a run of many short phases.  The samples
    of all phases of one mode system are evaluated in one vectorised pass, in real form

        y(s) = Q phi(s) + sum_k exp(sigma_k s) (Re g_k cos(omega_k s) - Im g_k sin(omega_k s)),

    the same numbers as ``Phase.outputs``; each phase then costs one small matrix product.
    ``step``: the local times of each phase are its first one plus j * step (a uniform
    output grid); exp(lambda s) and the harmonic then come from a table of exp(lambda j step)
    times one value per phase, without a transcendental function per sample.  Returns an
    array (N_OUT, len(s)), ``out`` if given.
    """
    s = np.asarray(s, dtype=float)
    counts = np.asarray(counts, dtype=np.intp)
    ends = np.cumsum(counts)
    starts = ends - counts
    y = np.empty((N_OUT, s.size)) if out is None else out
    groups = {}
    for k, phase in enumerate(phases):
        if not counts[k]:
            continue
        if isinstance(phase, Phase):
            groups.setdefault(id(phase.lam), []).append(k)
        else:
            y[:, starts[k]:ends[k]] = phase.outputs(s[starts[k]:ends[k]])
    for members in groups.values():
        n = counts[members]
        first = np.cumsum(n) - n
        if len(members) == len(phases):
            index = None
            local = s
        else:
            index = np.repeat(starts[members] - first, n) + np.arange(int(n.sum()))
            local = s[index]
        lam = phases[members[0]].lam
        alpha = phases[members[0]].alpha
        theta0 = np.array([phases[k].theta0 for k in members])
        basis_rows = np.empty((5 + 2 * lam.size, local.size))
        basis_rows[0] = 1.0
        basis_rows[1] = local
        np.multiply(local, local, out=basis_rows[2])
        if step is None:
            theta = np.repeat(theta0, n)
            theta += alpha * local
            np.sin(theta, out=basis_rows[3])
            np.cos(theta, out=basis_rows[4])
            for j, mode in enumerate(lam.tolist()):
                decay = np.exp(mode.real * local)
                angle = mode.imag * local
                np.multiply(decay, np.cos(angle), out=basis_rows[5 + 2 * j])
                np.multiply(decay, np.sin(angle), out=basis_rows[6 + 2 * j])
        else:
            s0 = local[first]
            j_of = np.arange(local.size) - np.repeat(first, n)
            powers = step * np.arange(int(n.max()))
            rates = np.concatenate(([1j * alpha], lam))
            starts_of = np.exp(rates[:, None] * s0)      # one exp per phase and rate
            starts_of[0] *= np.exp(1j * theta0)
            for r, rate in enumerate(rates.tolist()):
                z = np.repeat(starts_of[r], n)
                z *= np.exp(rate * powers)[j_of]
                if r == 0:
                    basis_rows[3], basis_rows[4] = z.imag, z.real
                else:
                    basis_rows[3 + 2 * r], basis_rows[4 + 2 * r] = z.real, z.imag
        # each phase's samples are contiguous in s: its product goes straight to its columns
        for k, a, b, start in zip(members, first.tolist(), (first + n).tolist(),
                                  starts[members].tolist()):
            np.matmul(phases[k].R, basis_rows[:, a:b],
                      out=y[:, start:start + b - a])
    return y


# The ModeSystems built in this process, shared by all integrators (a sweep's integrators and
# a batch run's new ones find theirs built); cleared whole when full.
_BUILT = {}
_BUILT_KEPT = 96


def mode_system(params, mode: int, method: str = 'auto') -> ModeSystem:
    """Return the ModeSystem of ``params`` in ``mode``, built once per process."""
    key = (params, mode, method)
    system = _BUILT.get(key)
    if system is None:
        if len(_BUILT) >= _BUILT_KEPT:
            _BUILT.clear()
        system = _BUILT[key] = ModeSystem(params, mode, method)
    return system


class SystemCache:
    """The ModeSystems of the parameter sets in use, built once each (eigen-decompositions)."""

    def __init__(self, method: str = 'auto'):
        self.method = method
        self._params, self._now = None, {}

    def get(self, params, mode: int) -> ModeSystem:
        """Return the ModeSystem of ``params`` in ``mode``."""
        if params is self._params:
            # the same Parameters object: skip hashing all its fields
            system = self._now.get(mode)
            if system is not None:
                return system
        else:
            self._params, self._now = params, {}
        system = self._now[mode] = mode_system(params, mode, self.method)
        return system
