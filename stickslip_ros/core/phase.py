"""
Exact solution of one smooth phase: sliding (eq. 8) or sticking (eq. 9).

Within a phase the motion obeys a linear system with constant matrix,

    x' = A x + B phi(s),   phi(s) = [1, s, s**2, sin(theta0 + alpha s), cos(theta0 + alpha s)],

because the drive (eq. 7) is a quadratic polynomial plus a harmonic.  Its solution is exact in
modal form, x(s) = P phi(s) + V exp(Lambda s) c, with the particular part P solved in closed form
(polynomial and harmonic columns separately) and c = V^-1 (x(0) - P phi(0)).

Every output (positions, velocities, contact force of eq. (10), drive) is then an exponential
polynomial y(s) = q . phi(s) + Re sum_k gamma_k exp(lambda_k s), which the event search evaluates
in vectorised form and bounds rigorously (see ``Phase.second_derivative_bound``).
"""

import cmath
import math

import numpy as np
from scipy.linalg import expm

# Output rows of every phase.
XI1, XI2, XI1_DOT, XI2_DOT, CONTACT_FORCE, ETA, ETA_DOT = range(7)
OUTPUTS = ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force', 'eta', 'eta_dot')
N_OUT = len(OUTPUTS)

STICK, SLIP_FORWARD, SLIP_BACKWARD = 0, 1, -1
_ALL_ROWS = slice(None)


def basis(s, theta0, alpha):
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


def basis_generator(alpha):
    """Matrix G with phi' = G phi."""
    G = np.zeros((5, 5))
    G[1, 0] = 1.0
    G[2, 1] = 2.0
    G[3, 4] = alpha
    G[4, 3] = -alpha
    return G


class ScanGrid:
    """
    The forcing and modal basis of one mode system tabulated on the scan grid s_j = j h.

    Every phase of a system is scanned on the same local grid, so the basis (1, s, s**2,
    cos(alpha s), sin(alpha s), exp(sigma_k s) cos(omega_k s), exp(sigma_k s) sin(omega_k s)) is
    computed once; an event function and its derivative on the whole grid are then one small
    matrix product (``ScalarFunction.scan_coefficients``).  Below the basis, ``extended`` holds
    growth[k, j], the largest exp(sigma_k s) on [s_j, s_(j+1)], for the chord bound of
    ``events``, and a row of ones.
    """

    def __init__(self, lam, alpha, h, steps):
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
    then costs a few small matrix-vector products.
    """

    def __init__(self, params, mode, method='auto'):
        if method not in ('auto', 'modal', 'augmented'):
            raise ValueError(f"method must be 'auto', 'modal' or 'augmented', got {method!r}")
        self.params = params
        self.mode = mode
        self._scan = None    # the ScanGrid, tabulated on first use
        p = params
        mu, sigma, D, Ds, rho = p.mu, p.sigma, p.D, p.D_star, p.rho
        two_mass = p.model == 'two_mass'
        zeros = np.zeros
        if two_mass and mode != STICK:
            # eq. (8) with sgn xi2' = mode; x = [xi1, xi2, xi1', xi2']
            A = np.array([
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [-(1.0 + sigma) / mu, 1.0 / mu, -2.0 * D / mu, 2.0 * D / mu],
                [1.0, -1.0, 2.0 * D, -2.0 * (D - Ds)]])
            b_eta = np.array([0.0, 0.0, sigma / mu, 0.0])
            b_eta_dot = zeros(4)
            b_const = np.array([0.0, 0.0, 0.0, -mode * rho])
            b_star = zeros(4)
            Cx = zeros((N_OUT, 4))
            Cx[XI1, 0] = Cx[XI2, 1] = Cx[XI1_DOT, 2] = Cx[XI2_DOT, 3] = 1.0
            Cx[CONTACT_FORCE, 3] = 2.0 * Ds
            d_const = zeros(N_OUT)
            d_const[CONTACT_FORCE] = -mode * rho
            d_star = zeros(N_OUT)
            d_eta, d_eta_dot = zeros(N_OUT), zeros(N_OUT)
        elif two_mass:
            # eq. (9); x = [xi1, xi1'], xi2 = xi2* constant
            A = np.array([[0.0, 1.0], [-(1.0 + sigma) / mu, -2.0 * D / mu]])
            b_eta = np.array([0.0, sigma / mu])
            b_eta_dot = zeros(2)
            b_const = zeros(2)
            b_star = np.array([0.0, 1.0 / mu])
            Cx = zeros((N_OUT, 2))
            Cx[XI1, 0] = Cx[XI1_DOT, 1] = 1.0
            Cx[CONTACT_FORCE] = [-1.0, -2.0 * D]    # eq. (10), passive force
            d_const = zeros(N_OUT)
            d_star = zeros(N_OUT)
            d_star[XI2] = d_star[CONTACT_FORCE] = 1.0
            d_eta, d_eta_dot = zeros(N_OUT), zeros(N_OUT)
        elif mode != STICK:
            # Fig. 12: M -> 0, K -> inf, so xi1 = eta; x = [xi2, xi2']
            A = np.array([[0.0, 1.0], [-1.0, -2.0 * (D - Ds)]])
            b_eta = np.array([0.0, 1.0])
            b_eta_dot = np.array([0.0, 2.0 * D])
            b_const = np.array([0.0, -mode * rho])
            b_star = zeros(2)
            Cx = zeros((N_OUT, 2))
            Cx[XI2, 0] = Cx[XI2_DOT, 1] = 1.0
            Cx[CONTACT_FORCE, 1] = 2.0 * Ds
            d_const = zeros(N_OUT)
            d_const[CONTACT_FORCE] = -mode * rho
            d_star = zeros(N_OUT)
            d_eta, d_eta_dot = zeros(N_OUT), zeros(N_OUT)
            d_eta[XI1] = d_eta_dot[XI1_DOT] = 1.0
        else:
            # one-mass sticking: no state; F = xi2* - eta - 2 D eta'
            A = zeros((0, 0))
            b_eta = b_eta_dot = b_const = b_star = zeros(0)
            Cx = zeros((N_OUT, 0))
            d_const = zeros(N_OUT)
            d_star = zeros(N_OUT)
            d_star[XI2] = d_star[CONTACT_FORCE] = 1.0
            d_eta, d_eta_dot = zeros(N_OUT), zeros(N_OUT)
            d_eta[XI1] = d_eta_dot[XI1_DOT] = 1.0
            d_eta[CONTACT_FORCE] = -1.0
            d_eta_dot[CONTACT_FORCE] = -2.0 * D
        d_eta[ETA] = 1.0
        d_eta_dot[ETA_DOT] = 1.0
        self.n = A.shape[0]
        self.A = A
        self.b_eta, self.b_eta_dot, self.b_const, self.b_star = b_eta, b_eta_dot, b_const, b_star
        self.Cx = Cx
        self.d_const, self.d_star, self.d_eta, self.d_eta_dot = d_const, d_star, d_eta, d_eta_dot
        self.alpha = p.alpha
        self.G = basis_generator(p.alpha)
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
                and np.min(np.abs(lam - 1j * p.alpha)) > 1e-6)
            if self.modal:
                Vinv = np.linalg.inv(V)
                self.harmonic_inverse = np.linalg.inv(1j * p.alpha * np.eye(self.n) - A)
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
                self.CV_modes = (Cx @ V)[:, sel] * weight
            omega_max = max(float(np.max(np.abs(lam))), p.alpha)
        else:
            self.lam = np.zeros(0, complex)
            self.modes = self.lam
            self.mode_rates = []
            self.CV_modes = np.zeros((N_OUT, 0), complex)
            omega_max = p.alpha
        # Scan grid step: a fraction of the shortest period, so the chord bound is tight.
        self.grid_step = min(1.0, 0.5 / max(omega_max, 1e-3))
        if self.modal:
            self._linear_maps()

    def scan_grid(self, steps):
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

    def particular_outputs(self, eta_coef, eta_dot_coef, xi2_star=0.0):
        """Return Q of the polynomial particular solution (harmonic part of the forcing zero)."""
        B, Dphi = self._forcing(eta_coef, eta_dot_coef, xi2_star)
        if not self.n:
            return Dphi
        return self.Cx @ self._polynomial_particular(B) + Dphi

    def phase(self, x0, eta_coef, eta_dot_coef, xi2_star, theta0):
        """Exact phase from state x0 with the given forcing coefficients."""
        if self.n and not self.modal:
            B, Dphi = self._forcing(eta_coef, eta_dot_coef, xi2_star)
            return AugmentedPhase(self.A, B, self.Cx, Dphi, x0, theta0, self.alpha, self.G)
        f = [*eta_coef, *eta_dot_coef, 1.0, float(xi2_star)]
        if not self.n:
            R = (self.Q_map @ np.array(f)).reshape(N_OUT, 5)
        else:
            sn, cs = math.sin(theta0), math.cos(theta0)
            z = np.array([*x0.tolist(), *f, *[sn * v for v in f], *[cs * v for v in f]])
            R = (self.R_map @ z).reshape(N_OUT, 5 + 2 * self.modes.size)
        return Phase(R, self.modes, theta0, self.alpha, self.G, self.mode_rates)


class Phase:
    """
    Outputs y(s) = Q phi(s) + Re(Gamma exp(lambda s)) of one phase.

    Held in real form, R = [Q | Re Gamma_0, -Im Gamma_0, Re Gamma_1, ...], so that
    y(s) = R [phi(s); Re e^(lambda_0 s), Im e^(lambda_0 s), ...] (see ``piecewise_outputs``).
    """

    __slots__ = ('R', 'lam', 'theta0', 'alpha', 'G', '_functions', '_rates')

    def __init__(self, R, lam, theta0, alpha, G, rates=None):
        self.R, self.lam = R, lam
        self._rates = lam.tolist() if rates is None else rates    # lam as a list
        self.theta0, self.alpha, self.G = theta0, alpha, G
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

    def release(self):
        """Drop the event functions (the phase has ended; it is only sampled from now on)."""
        self._functions = {}

    def outputs(self, s, rows=_ALL_ROWS):
        """Evaluate the outputs at local times s: array (rows, len(s))."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        Q, Gamma = self.Q, self.Gamma
        if rows is not _ALL_ROWS:
            Q, Gamma = Q[rows], Gamma[rows]
        y = Q @ basis(s, self.theta0, self.alpha)
        if self.lam.size:
            y += (Gamma @ np.exp(self.lam[:, None] * s)).real
        return y

    def point(self, s):
        """Evaluate all outputs at one local time s: array (N_OUT,), the per-switch case."""
        # the basis of the real form R from scalar math: one small product, no arrays of
        # exponentials (twice as fast for the few modes of a phase)
        theta = self.theta0 + self.alpha * s
        b = [1.0, s, s * s, math.sin(theta), math.cos(theta)]
        for rate in self._rates:
            z = cmath.exp(rate * s)
            b += (z.real, z.imag)
        return self.R @ np.array(b)

    def function(self, row, sign=1.0, const=0.0):
        """Return the event function sign*y_row + const as a ScalarFunction."""
        key = (row, sign, const)
        f = self._functions.get(key)
        if f is None:
            r = [sign * v for v in self.R[row].tolist()]
            q = r[:5]
            q[0] += const
            gamma = [complex(a, -b) for a, b in zip(r[5::2], r[6::2])]
            f = ScalarFunction(q, gamma, self.lam, self.theta0, self.alpha, self.G,
                               rates=self._rates)
            self._functions[key] = f
        return f


def piecewise_outputs(phases, s, counts, step=None, out=None):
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


class ScalarFunction:
    """g(s) = q . phi(s) + Re sum gamma_k exp(lambda_k s), with derivatives and bounds."""

    def __init__(self, q, gamma, lam, theta0, alpha, G, rates=None):
        """
        Build from q (5,) and gamma (len(lam),), arrays or lists; ``rates``: lam as a list.

        Kept as Python floats (the scalar evaluation inside root finding, and the one scan
        per phase, run on them); the arrays ``q`` and ``gamma`` are made when asked for.
        """
        self.lam = lam
        self.theta0, self.alpha, self.G = theta0, alpha, G
        q_list = q.tolist() if isinstance(q, np.ndarray) else list(q)
        gamma = gamma.tolist() if isinstance(gamma, np.ndarray) else gamma
        self._terms = list(zip(gamma, lam.tolist() if rates is None else rates))
        self._scalar = (q_list, [term for term in self._terms if term[0] != 0])
        self._harm = math.hypot(q_list[3], q_list[4])
        self._bound_terms = None    # built on first use
        self._at_zero = {}
        self._scan = None

    @property
    def q(self):
        """Coefficients of phi(s) (array (5,))."""
        return np.array(self._scalar[0])

    @property
    def gamma(self):
        """Modal coefficients (complex array, one per lambda)."""
        return np.array([g for g, _ in self._terms], dtype=complex)

    def scan_coefficients(self):
        """
        Return the rows [c; c'; m] with which ``ScanGrid.extended`` gives g, g' and |g''|.

        On the grid g = c @ table and g' = c' @ table, the harmonic re-expressed from
        sin/cos(theta0 + alpha s) by the angle sum; m @ [growth; 1] = w @ growth + w0 bounds
        |g''| on each interval.
        """
        block = self._scan
        if block is None:
            q = self._scalar[0]
            sn, cs = math.sin(self.theta0), math.cos(self.theta0)
            a_cos = q[3] * sn + q[4] * cs
            a_sin = q[3] * cs - q[4] * sn
            alpha = self.alpha
            c = [q[0], q[1], q[2], a_cos, a_sin]
            dc = [q[1], 2.0 * q[2], 0.0, alpha * a_sin, -alpha * a_cos]
            m = [0.0] * len(c)
            for g, la in self._terms:
                gl = g * la
                c += (g.real, -g.imag)
                dc += (gl.real, -gl.imag)
                m += (0.0, 0.0)
            m += [abs(g) * abs(la) ** 2 for g, la in self._terms]
            m.append(2.0 * abs(q[2]) + self._harm * alpha ** 2)
            pad = [0.0] * (len(self._terms) + 1)
            block = self._scan = np.array([c + pad, dc + pad, m])
        return block

    def values(self, s):
        """Vectorised g(s) and g'(s)."""
        s = np.asarray(s, dtype=float)
        theta = self.theta0 + self.alpha * s
        sn, cs = np.sin(theta), np.cos(theta)
        q0, q1, q2, q3, q4 = self._scalar[0]
        g = q0 + s * (q1 + s * q2) + q3 * sn + q4 * cs
        dg = q1 + 2.0 * q2 * s + self.alpha * (q3 * cs - q4 * sn)
        if self.lam.size:
            e = np.exp(self.lam[:, None] * s)
            g = g + (self.gamma @ e).real
            dg = dg + ((self.gamma * self.lam) @ e).real
        return g, dg

    def __call__(self, s):
        q, terms = self._scalar
        theta = self.theta0 + self.alpha * s
        g = q[0] + s * (q[1] + s * q[2]) + q[3] * math.sin(theta) + q[4] * math.cos(theta)
        for gam, la in terms:
            g += (gam * cmath.exp(la * s)).real
        return g

    def value_and_derivative(self, s):
        """Scalar g(s), g'(s)."""
        q, terms = self._scalar
        theta = self.theta0 + self.alpha * s
        sn, cs = math.sin(theta), math.cos(theta)
        g = q[0] + s * (q[1] + s * q[2]) + q[3] * sn + q[4] * cs
        dg = q[1] + 2.0 * q[2] * s + self.alpha * (q[3] * cs - q[4] * sn)
        for gam, la in terms:
            e = gam * cmath.exp(la * s)
            g += e.real
            dg += (e * la).real
        return g, dg

    def derivative_at_zero(self, j):
        """Return g^(j)(0) alone (the search mostly needs only j = 0)."""
        value = self._at_zero.get(j)
        if value is None:
            q, terms = self._scalar
            # j-th derivative of q3 sin(theta) + q4 cos(theta) is the same rotated by j pi/2
            angle = self.theta0 + 0.5 * math.pi * j
            poly = (q[0], q[1], 2.0 * q[2])
            value = (poly[j] if j < 3 else 0.0) + self.alpha ** j * (
                q[3] * math.sin(angle) + q[4] * math.cos(angle))
            for gam, la in terms:
                value += (gam * la ** j).real
            self._at_zero[j] = value
        return value

    def derivative_bound_scalar(self, j, a, b):
        """Upper bound of |g^(j)| on one interval [a, b], as a float (same bound, no arrays)."""
        if self._bound_terms is None:
            self._bound_terms = ([abs(v) for v in self._scalar[0]],
                                 [(abs(g), abs(la), la.real) for g, la in self._terms])
        q, terms = self._bound_terms
        m = max(abs(a), abs(b))
        if j == 0:
            poly = q[0] + m * (q[1] + q[2] * m)
        elif j == 1:
            poly = q[1] + 2.0 * q[2] * m
        elif j == 2:
            poly = 2.0 * q[2]
        else:
            poly = 0.0
        bound = poly + self._harm * self.alpha ** j
        for abs_gamma, abs_lam, re in terms:
            bound += abs_gamma * abs_lam ** j * math.exp(max(re * a, re * b))
        return bound

    def derivative_bound(self, j, a, b):
        """Upper bound of |g^(j)| on [a, b] (vectorised in a, b)."""
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        q = self.q
        if j == 0:
            poly = abs(q[0]) + np.maximum(abs(a), abs(b)) * (abs(q[1]) + abs(q[2]) * np.maximum(
                abs(a), abs(b)))
        elif j == 1:
            poly = abs(q[1]) + 2.0 * abs(q[2]) * np.maximum(abs(a), abs(b))
        elif j == 2:
            poly = 2.0 * abs(q[2]) + 0.0 * a
        else:
            poly = 0.0 * a
        bound = poly + self._harm * self.alpha ** j
        if self.lam.size:
            re = self.lam.real[:, None]
            growth = np.exp(np.maximum(re * a, re * b))
            bound = bound + (np.abs(self.gamma) * np.abs(self.lam) ** j) @ growth
        return bound


class AugmentedPhase:
    """
    Phase solved by the augmented matrix exponential, z' = [[A, B], [0, G]] z, z = [x; phi].

    Used where the modal form is ill-conditioned: a (nearly) defective matrix or a harmonic
    forcing in resonance with an undamped eigenvalue.  Exact too, but slower.
    """

    def __init__(self, A, B, Cx, Dphi, x0, theta0, alpha, G):
        n = A.shape[0]
        self.M = np.zeros((n + 5, n + 5))
        self.M[:n, :n] = A
        self.M[:n, n:] = B
        self.M[n:, n:] = G
        self.C = np.hstack([Cx, Dphi])
        self.z0 = np.concatenate([np.asarray(x0, float),
                                  [1.0, 0.0, 0.0, math.sin(theta0), math.cos(theta0)]])
        self.norm = float(np.linalg.norm(self.M, 2))

    def release(self):
        """Nothing to drop: an augmented phase caches no event functions."""

    def states(self, s):
        """Return the augmented states z(s), shape (len(s), n + 5)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return expm(s[:, None, None] * self.M) @ self.z0

    def outputs(self, s, rows=slice(None)):
        """Evaluate the outputs at local times s: array (rows, len(s))."""
        return self.C[rows] @ self.states(s).T

    def point(self, s):
        """Evaluate all outputs at one local time s: array (N_OUT,)."""
        return self.outputs(s)[:, 0]

    def function(self, row, sign=1.0, const=0.0):
        """Return the event function sign*y_row + const."""
        c = sign * self.C[row].copy()
        return AugmentedFunction(self, c, const)


class AugmentedFunction:
    """Event function c . z(s) + const of an AugmentedPhase, with the ScalarFunction API."""

    def __init__(self, phase, c, const):
        self.phase, self.c, self.const = phase, c, const
        self.dc = c @ phase.M

    def values(self, s):
        """Vectorised g(s) and g'(s)."""
        z = self.phase.states(s)
        return z @ self.c + self.const, z @ self.dc

    def __call__(self, s):
        return float(self.values([s])[0][0])

    def value_and_derivative(self, s):
        """Scalar g(s), g'(s)."""
        g, dg = self.values([s])
        return float(g[0]), float(dg[0])

    def derivatives_at_zero(self, order):
        """Return g^(j)(0) for j = 0..order."""
        out, c = [], self.c
        for j in range(order + 1):
            out.append(float(c @ self.phase.z0) + (self.const if j == 0 else 0.0))
            c = c @ self.phase.M
        return out

    def derivative_bound_scalar(self, j, a, b):
        """Bound of |g^(j)| on one interval [a, b], as a float."""
        return float(np.max(self.derivative_bound(j, a, b)))

    def derivative_bound(self, j, a, b):
        """Bound |g^(j)| on [a, b] by |c M^j| |z(a)| exp(|M| (b - a)) (vectorised)."""
        a = np.atleast_1d(np.asarray(a, float))
        b = np.atleast_1d(np.asarray(b, float))
        cj = self.c @ np.linalg.matrix_power(self.phase.M, j)
        za = np.linalg.norm(self.phase.states(a), axis=1)
        bound = np.linalg.norm(cj) * za * np.exp(self.phase.norm * (b - a))
        if j == 0:
            bound = bound + abs(self.const)
        return bound
