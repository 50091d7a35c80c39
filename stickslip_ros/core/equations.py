"""
Equations of motion of each model and mode, as the constant matrices of one smooth phase.

Within a phase the motion is linear with constant coefficients in the forcing
f = [eta, eta', 1, xi2*] (drive position and velocity, a constant, the stuck position):

    x' = A x + b_eta eta + b_eta_dot eta' + b_const + b_star xi2*,
    y  = Cx x + d_eta eta + d_eta_dot eta' + d_const + d_star xi2*,

with the outputs y = [xi1, xi2, xi1', xi2', F, eta, eta'] (F the contact force of eq. (10)).
The models are the paper's two masses (Fig. 2) and the one-mass system of Fig. 12 (M -> 0,
K -> inf, so xi1 = eta); the modes are sliding forward or backward (eq. 8, sgn xi2' = mode)
and sticking (eq. 9, xi2 = xi2*).  The friction law enters only through F while sliding,
F = law.constant(mode) + law.slope xi2' (eq. 1), and the threshold of the passive force.
"""

from typing import NamedTuple, Tuple

import numpy as np

from stickslip_ros.core.model import FrictionLaw, Parameters

# Output rows of every phase.
XI1, XI2, XI1_DOT, XI2_DOT, CONTACT_FORCE, ETA, ETA_DOT = range(7)
OUTPUTS = ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force', 'eta', 'eta_dot')
N_OUT = len(OUTPUTS)
# The full state between phases is [xi1, xi2, xi1', xi2', eta]: rows XI1..XI2_DOT, then eta.
X_ETA = 4
STATE_OUTPUTS = (XI1, XI2, XI1_DOT, XI2_DOT, ETA)     # outputs -> full state

STICK, SLIP_FORWARD, SLIP_BACKWARD = 0, 1, -1
MODES = (SLIP_FORWARD, STICK, SLIP_BACKWARD)
MODE_NAMES = {SLIP_FORWARD: 'slip_forward', STICK: 'stick', SLIP_BACKWARD: 'slip_backward'}


class Equations(NamedTuple):
    """The matrices of one model in one mode (see the module docstring)."""

    A: np.ndarray           # (n, n)
    b_eta: np.ndarray       # (n,)
    b_eta_dot: np.ndarray   # (n,)
    b_const: np.ndarray     # (n,)
    b_star: np.ndarray      # (n,)
    Cx: np.ndarray          # (N_OUT, n)
    d_eta: np.ndarray       # (N_OUT,)
    d_eta_dot: np.ndarray   # (N_OUT,)
    d_const: np.ndarray     # (N_OUT,)
    d_star: np.ndarray      # (N_OUT,)
    state_rows: Tuple[int, ...]   # the outputs that form x, in order

    @property
    def n(self) -> int:
        """Return the dimension of the state x."""
        return self.A.shape[0]


def _blank(n: int) -> dict:
    """All matrices of an n-dimensional mode zero but the drive's own outputs."""
    zeros = np.zeros
    out = {'A': zeros((n, n)), 'b_eta': zeros(n), 'b_eta_dot': zeros(n), 'b_const': zeros(n),
           'b_star': zeros(n), 'Cx': zeros((N_OUT, n)), 'd_eta': zeros(N_OUT),
           'd_eta_dot': zeros(N_OUT), 'd_const': zeros(N_OUT), 'd_star': zeros(N_OUT)}
    out['d_eta'][ETA] = 1.0
    out['d_eta_dot'][ETA_DOT] = 1.0
    return out


def _two_mass_sliding(p: Parameters, law: FrictionLaw, mode: int) -> Equations:
    """Eq. (8), x = [xi1, xi2, xi1', xi2']: both masses move, m slides with sgn xi2' = mode."""
    m = _blank(4)
    mu, sigma, D = p.mu, p.sigma, p.D
    m['A'][:] = [
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        # mu xi1'' = sigma (eta - xi1) - (xi1 - xi2) - 2 D (xi1' - xi2')
        [-(1.0 + sigma) / mu, 1.0 / mu, -2.0 * D / mu, 2.0 * D / mu],
        # xi2'' = (xi1 - xi2) + 2 D (xi1' - xi2') + F,  F = constant + slope xi2':
        # the xi2' column is -2 (D - D*) of eq. (8)
        [1.0, -1.0, 2.0 * D, -2.0 * (D - 0.5 * law.slope)]]
    m['b_eta'][2] = sigma / mu
    m['b_const'][3] = law.constant(mode)
    m['Cx'][[XI1, XI2, XI1_DOT, XI2_DOT], [0, 1, 2, 3]] = 1.0
    m['Cx'][CONTACT_FORCE, 3] = law.slope
    m['d_const'][CONTACT_FORCE] = law.constant(mode)
    return Equations(**m, state_rows=(XI1, XI2, XI1_DOT, XI2_DOT))


def _two_mass_sticking(p: Parameters, law: FrictionLaw, mode: int) -> Equations:
    """Eq. (9), x = [xi1, xi1']: m sticks at xi2 = xi2*; F is the passive force, eq. (10)."""
    m = _blank(2)
    mu, sigma, D = p.mu, p.sigma, p.D
    m['A'][:] = [[0.0, 1.0], [-(1.0 + sigma) / mu, -2.0 * D / mu]]
    m['b_eta'][1] = sigma / mu
    m['b_star'][1] = 1.0 / mu
    m['Cx'][XI1, 0] = m['Cx'][XI1_DOT, 1] = 1.0
    # the force that keeps m at rest: F = -(xi1 - xi2*) - 2 D xi1'
    m['Cx'][CONTACT_FORCE] = [-1.0, -2.0 * D]
    m['d_star'][XI2] = m['d_star'][CONTACT_FORCE] = 1.0
    return Equations(**m, state_rows=(XI1, XI1_DOT))


def _one_mass_sliding(p: Parameters, law: FrictionLaw, mode: int) -> Equations:
    """Fig. 12, x = [xi2, xi2']: m on the drive spring and damper (xi1 = eta), sliding."""
    m = _blank(2)
    D = p.D
    # xi2'' = (eta - xi2) + 2 D (eta' - xi2') + F,  F = constant + slope xi2'
    m['A'][:] = [[0.0, 1.0], [-1.0, -2.0 * (D - 0.5 * law.slope)]]
    m['b_eta'][1] = 1.0
    m['b_eta_dot'][1] = 2.0 * D
    m['b_const'][1] = law.constant(mode)
    m['Cx'][XI2, 0] = m['Cx'][XI2_DOT, 1] = 1.0
    m['Cx'][CONTACT_FORCE, 1] = law.slope
    m['d_const'][CONTACT_FORCE] = law.constant(mode)
    m['d_eta'][XI1] = m['d_eta_dot'][XI1_DOT] = 1.0
    return Equations(**m, state_rows=(XI2, XI2_DOT))


def _one_mass_sticking(p: Parameters, law: FrictionLaw, mode: int) -> Equations:
    """Fig. 12 sticking: no state; the passive force F = xi2* - eta - 2 D eta'."""
    m = _blank(0)
    m['d_star'][XI2] = m['d_star'][CONTACT_FORCE] = 1.0
    m['d_eta'][XI1] = m['d_eta_dot'][XI1_DOT] = 1.0
    m['d_eta'][CONTACT_FORCE] = -1.0
    m['d_eta_dot'][CONTACT_FORCE] = -2.0 * p.D
    return Equations(**m, state_rows=())


_BUILDERS = {
    ('two_mass', True): _two_mass_sliding, ('two_mass', False): _two_mass_sticking,
    ('one_mass', True): _one_mass_sliding, ('one_mass', False): _one_mass_sticking,
}


def equations(params: Parameters, mode: int) -> Equations:
    """Return the matrices of ``params.model`` in ``mode`` with ``params.friction_law``."""
    if mode not in MODE_NAMES:
        raise ValueError(f'mode must be one of {tuple(MODE_NAMES)}, got {mode!r}')
    build = _BUILDERS[params.model, mode != STICK]
    return build(params, params.friction_law, mode)
