"""
Model parameters of the decelerated two-mass friction system (paper, sections 2-4).

The paper works in dimensionless groups (section 3): time tau = omega0 t with omega0**2 = k/m,
positions xi = x / X0 with the static spring compression X0 = R_S / k, forces in units of the
static threshold R_S (normalised to 1).  ``Parameters`` holds those groups, within the ranges
of ``RANGES``; ``PhysicalParameters`` holds the SI set (M, m, k, K, d, R_S, R_D, C, V, A, U,
Omega) and converts both ways.
"""

from dataclasses import asdict, dataclass, fields, replace as dc_replace
from functools import cached_property
import math
from typing import NamedTuple, Optional, Tuple

from stickslip_ros.core.drive import ramp_duration

MODELS = ('two_mass', 'one_mass')
DIRECTIONS = ('forward_only', 'bidirectional')


@dataclass(frozen=True)
class FrictionLaw:
    """
    Dry friction law of eq. (1) in the paper's normalisation (forces in units of R_S).

    Sticking, the passive force of eq. (10) must stay within +-``static`` (eq. 6; R_S / R_S = 1).
    Sliding with sgn xi2' = direction, the contact force is affine in the sliding velocity,
    F = constant(direction) + slope xi2' = -rho sgn(xi2') + 2 D* xi2'.
    """

    name: str
    rho: float      # R_D / R_S, dynamic friction at the origin (<= 1)
    D_star: float   # C / (2 m omega0), slope of the characteristic
    static: float = 1.0     # R_S in units of R_S: the breakaway threshold

    def constant(self, direction: int) -> float:
        """Return the part of F that does not depend on xi2' while sliding in ``direction``."""
        return -direction * self.rho

    @property
    def slope(self) -> float:
        """Return dF/dxi2' while sliding: 2 D* (D* > 0 acts as negative damping)."""
        return 2.0 * self.D_star


# Section 2 and 4: the four laws with the paper's values.
LAWS = {
    'I': FrictionLaw('I', 1.0, 0.0),        # Coulomb, R_S = R_D, C = 0
    'II': FrictionLaw('II', 0.75, 0.0),     # R_S > R_D, C = 0
    'III': FrictionLaw('III', 1.0, 0.02),   # R_S = R_D, C > 0 (negative damping)
    'IV': FrictionLaw('IV', 0.75, -0.02),   # R_S > R_D, C < 0 (Stribeck-like)
}
LAW_NAMES = tuple(LAWS) + ('custom',)
# rho and D* of a custom law that does not name them (law II's)
_CUSTOM_DEFAULT = LAWS['II']


class ParameterRange(NamedTuple):
    """Closed range [lo, hi] of one dimensionless parameter and what the parameter is."""

    lo: float
    hi: float
    meaning: str


# The accepted range of every numeric parameter: what ``Parameters.validate`` enforces and what
# the rig node declares.  All groups are dimensionless (section 3).
RANGES = {
    'mu': ParameterRange(1e-6, 1e6, 'mass ratio M/m'),
    'sigma': ParameterRange(1e-6, 1e6, 'stiffness ratio K/k'),
    'D': ParameterRange(0.0, 100.0, 'internal damping d/(2 m omega0)'),
    'v': ParameterRange(-1e4, 1e4, 'initial drive velocity V/(X0 omega0)'),
    'a': ParameterRange(-1e3, 0.0, 'drive deceleration A/(X0 omega0^2), eq. (7); the mean '
                                   'drive velocity ramps at |a| towards the setpoint'),
    'u': ParameterRange(0.0, 1e4, 'harmonic disturbance amplitude U/X0, eq. (7)'),
    'alpha': ParameterRange(0.0, 1e3, 'harmonic frequency ratio Omega/omega0, eq. (7)'),
    'setpoint': ParameterRange(-1e4, 1e4, 'target mean drive velocity'),
    'rho': ParameterRange(0.0, 1.0, 'R_D/R_S, dynamic friction at the origin'),
    'D_star': ParameterRange(-100.0, 100.0, 'friction slope C/(2 m omega0)'),
}


@dataclass(frozen=True)
class Parameters:
    """
    Dimensionless parameters of eqs. (7)-(10).

    ``law`` names a preset I-IV, which fixes rho and D_star: giving either with a different
    value is refused (ValueError); leave them out, or name ``law='custom'`` to set them.
    ``setpoint`` generalises the paper's drive: the mean drive velocity ramps at rate |a| from v
    towards it (the paper's run is the setpoint 0).
    """

    model: str = 'two_mass'
    mu: float = 5.0              # M / m
    sigma: float = 10.0          # K / k
    D: float = 0.01              # d / (2 m omega0)
    v: float = 0.3 * math.pi     # initial drive velocity V / (X0 omega0)
    a: float = -0.001            # drive deceleration A / (X0 omega0**2)
    u: float = 0.0               # harmonic disturbance amplitude U / X0
    alpha: float = 0.85          # harmonic frequency ratio Omega / omega0
    setpoint: float = 0.0        # target mean drive velocity
    law: str = 'II'
    rho: float = None            # R_D / R_S; None: the law's
    D_star: float = None         # C / (2 m omega0); None: the law's
    direction: str = 'forward_only'

    def __post_init__(self):
        preset = LAWS.get(self.law)
        for name in ('rho', 'D_star'):
            given = getattr(self, name)
            if preset is None:
                if given is None:
                    object.__setattr__(self, name, getattr(_CUSTOM_DEFAULT, name))
                continue
            wanted = getattr(preset, name)
            if given is None:
                object.__setattr__(self, name, wanted)
            elif given != wanted:
                raise ValueError(f'{name} = {given!r} conflicts with law {self.law} ({name} = '
                                 f'{wanted!r}); set law to custom to give {name} yourself')

    @classmethod
    def paper(cls, law: str = 'II', **overrides) -> 'Parameters':
        """Return the paper's parameter set (section 4) for one friction law."""
        return cls(law=law, **overrides)

    def replace(self, **changes) -> 'Parameters':
        """
        Return a copy with fields changed.

        Naming rho or D_star with a new value makes the law 'custom'; naming a preset law takes
        its rho and D_star (naming them too with other values is refused).
        """
        law = changes.get('law', self.law)
        if 'law' not in changes and ('rho' in changes or 'D_star' in changes):
            current = (self.rho, self.D_star)
            wanted = (changes.get('rho', self.rho), changes.get('D_star', self.D_star))
            if wanted != current:
                law = changes['law'] = 'custom'
        if law in LAWS:
            changes.setdefault('rho', None)
            changes.setdefault('D_star', None)
        return dc_replace(self, **changes)

    @cached_property
    def friction_law(self) -> FrictionLaw:
        """Return the friction law in use (eq. 1)."""
        return FrictionLaw(self.law, self.rho, self.D_star)

    @property
    def stop_time(self) -> float:
        """Dimensionless time tau_s = -v/a at which the paper's drive stops, eq. (7)."""
        return ramp_duration(self.v, self.setpoint, abs(self.a))

    def validate(self) -> 'Parameters':
        """Return self, or raise ValueError naming the first value outside ``RANGES``."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ('float', float):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f'{f.name} must be a number, got {value!r}')
                if not math.isfinite(value):
                    raise ValueError(f'{f.name} must be finite, got {value!r}')
        for name, choices in (('model', MODELS), ('direction', DIRECTIONS), ('law', LAW_NAMES)):
            if getattr(self, name) not in choices:
                raise ValueError(f'{name} must be one of {choices}, got {getattr(self, name)!r}')
        for name, (lo, hi, meaning) in RANGES.items():
            value = getattr(self, name)
            if not lo <= value <= hi:
                raise ValueError(f'{name} ({meaning}) must lie in [{lo:g}, {hi:g}], '
                                 f'got {value!r}')
        return self

    def as_dict(self) -> dict:
        """Flat dict of parameter names (the node's ROS parameter names) to values."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> 'Parameters':
        """Build from a dict of parameter names, ignoring names that are not parameters."""
        names = {f.name for f in fields(cls)}
        kwargs = {k: v for k, v in values.items() if k in names}
        for key in RANGES:
            value = kwargs.get(key)
            if isinstance(value, int) and not isinstance(value, bool):
                kwargs[key] = float(kwargs[key])
        return cls(**kwargs)


@dataclass(frozen=True)
class Scales:
    """Units of the dimensionless quantities (section 3)."""

    m: float      # kg, mass of the frictional device
    k: float      # N/m, coupling spring
    R_S: float    # N, static friction threshold

    def __post_init__(self):
        for name in ('m', 'k', 'R_S'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')

    @property
    def omega0(self) -> float:
        """Natural frequency omega0 = sqrt(k/m) in rad/s."""
        return math.sqrt(self.k / self.m)

    @property
    def X0(self) -> float:
        """Return the static spring compression X0 = R_S/k in metres."""
        return self.R_S / self.k


def _preset_named(rho: float, D_star: float) -> Optional[str]:
    """Name of the law I-IV with this rho and D* to within the conversion's rounding, else None."""
    for name, law in LAWS.items():
        if (math.isclose(rho, law.rho, rel_tol=1e-12, abs_tol=1e-15)
                and math.isclose(D_star, law.D_star, rel_tol=1e-12, abs_tol=1e-15)):
            return name
    return None


@dataclass(frozen=True)
class PhysicalParameters:
    """The SI parameter set of eqs. (1)-(4) and Fig. 2."""

    M: float        # kg
    m: float        # kg
    k: float        # N/m
    K: float        # N/m
    d: float        # N s/m
    R_S: float      # N
    R_D: float      # N
    C: float        # N s/m
    V: float        # m/s
    A: float        # m/s^2
    U: float = 0.0  # m
    Omega: float = 0.0  # rad/s

    def to_dimensionless(self, **options) -> Tuple[Parameters, Scales]:
        """
        Return (Parameters, Scales) by the definitions of section 3.

        The law is the preset I-IV whose rho and D* the conversion gives (to within its
        rounding, 1e-12 relative), with the preset's exact values; otherwise 'custom'.  So
        ``from_dimensionless(p, s).to_dimensionless()`` keeps the law's name.
        """
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f'{f.name} must be finite, got {value!r}')
        for name in ('M', 'm', 'k', 'K', 'R_S'):
            if getattr(self, name) <= 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        if self.R_D > self.R_S:
            raise ValueError(f'R_D must not exceed R_S (rho <= 1), '
                             f'got R_D={self.R_D} > R_S={self.R_S}')
        scales = Scales(self.m, self.k, self.R_S)
        w0, X0 = scales.omega0, scales.X0
        rho, D_star = self.R_D / self.R_S, self.C / (2 * self.m * w0)
        preset = _preset_named(rho, D_star)
        law = {'law': preset} if preset else {'law': 'custom', 'rho': rho, 'D_star': D_star}
        p = Parameters(
            mu=self.M / self.m, sigma=self.K / self.k, D=self.d / (2 * self.m * w0),
            v=self.V / (X0 * w0), a=self.A / (X0 * w0 ** 2), u=self.U / X0,
            alpha=self.Omega / w0, **law, **options)
        return p.validate(), scales

    @classmethod
    def from_dimensionless(cls, p: Parameters, scales: Scales) -> 'PhysicalParameters':
        """Invert :meth:`to_dimensionless` given the scales m, k, R_S."""
        w0, X0 = scales.omega0, scales.X0
        return cls(
            M=p.mu * scales.m, m=scales.m, k=scales.k, K=p.sigma * scales.k,
            d=2 * p.D * scales.m * w0, R_S=scales.R_S, R_D=p.rho * scales.R_S,
            C=2 * p.D_star * scales.m * w0, V=p.v * X0 * w0, A=p.a * X0 * w0 ** 2,
            U=p.u * X0, Omega=p.alpha * w0)
