"""
Model parameters of the decelerated two-mass friction system (paper, sections 2-4).

The paper works in dimensionless groups (section 3): time tau = omega0 t with omega0**2 = k/m,
positions xi = x / X0 with the static spring compression X0 = R_S / k, forces in units of the
static threshold R_S (normalised to 1).  ``Parameters`` holds those groups; ``PhysicalParameters``
holds the SI set (M, m, k, K, d, R_S, R_D, C, V, A, U, Omega) and converts both ways.
"""

from dataclasses import asdict, dataclass, fields, replace as dc_replace
import math

MODELS = ('two_mass', 'one_mass')
DIRECTIONS = ('forward_only', 'bidirectional')


@dataclass(frozen=True)
class FrictionLaw:
    """Dry friction law of eq. (1): F = -rho sgn(xi2') + 2 D* xi2' while sliding."""

    name: str
    rho: float      # R_D / R_S, dynamic friction at the origin (<= 1)
    D_star: float   # C / (2 m omega0), slope of the characteristic


# Section 2 and 4: the four laws with the paper's values.
LAWS = {
    'I': FrictionLaw('I', 1.0, 0.0),        # Coulomb, R_S = R_D, C = 0
    'II': FrictionLaw('II', 0.75, 0.0),     # R_S > R_D, C = 0
    'III': FrictionLaw('III', 1.0, 0.02),   # R_S = R_D, C > 0 (negative damping)
    'IV': FrictionLaw('IV', 0.75, -0.02),   # R_S > R_D, C < 0 (Stribeck-like)
}
LAW_NAMES = tuple(LAWS) + ('custom',)


@dataclass(frozen=True)
class Parameters:
    """
    Dimensionless parameters of eqs. (7)-(10).

    ``law`` selects rho and D_star from the presets I-IV; with ``law='custom'`` they are taken
    as given.  ``setpoint`` generalises the paper's drive: the mean drive velocity ramps at rate
    |a| from v towards it (the paper's run is the setpoint 0).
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
    rho: float = 0.75            # R_D / R_S
    D_star: float = 0.0          # C / (2 m omega0)
    direction: str = 'forward_only'

    def __post_init__(self):
        if self.law in LAWS:
            preset = LAWS[self.law]
            object.__setattr__(self, 'rho', preset.rho)
            object.__setattr__(self, 'D_star', preset.D_star)

    @classmethod
    def paper(cls, law='II', **overrides):
        """Return the paper's parameter set (section 4) for one friction law."""
        return cls(law=law, **overrides)

    def replace(self, **changes):
        """Return a copy with fields changed; naming rho or D_star makes the law custom."""
        if ('rho' in changes or 'D_star' in changes) and 'law' not in changes:
            current = (self.rho, self.D_star)
            wanted = (changes.get('rho', self.rho), changes.get('D_star', self.D_star))
            if wanted != current:
                changes['law'] = 'custom'
        if changes.get('law') == 'custom':
            changes.setdefault('rho', self.rho)
            changes.setdefault('D_star', self.D_star)
        return dc_replace(self, **changes)

    @property
    def friction_law(self):
        """Return the friction law in use."""
        return FrictionLaw(self.law, self.rho, self.D_star)

    @property
    def stop_time(self):
        """Dimensionless time tau_s = -v/a at which the paper's drive stops, eq. (7)."""
        if self.a == 0.0:
            return math.inf
        return abs(self.v - self.setpoint) / abs(self.a)

    def validate(self):
        """Raise ValueError naming the first impossible value; return self."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ('float', float):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f'{f.name} must be a number, got {value!r}')
                if not math.isfinite(value):
                    raise ValueError(f'{f.name} must be finite, got {value!r}')
        if self.model not in MODELS:
            raise ValueError(f'model must be one of {MODELS}, got {self.model!r}')
        if self.direction not in DIRECTIONS:
            raise ValueError(f'direction must be one of {DIRECTIONS}, got {self.direction!r}')
        if self.law not in LAW_NAMES:
            raise ValueError(f'law must be one of {LAW_NAMES}, got {self.law!r}')
        if self.mu <= 0.0:
            raise ValueError(f'mu = M/m must be > 0, got {self.mu}')
        if self.sigma <= 0.0:
            raise ValueError(f'sigma = K/k must be > 0, got {self.sigma}')
        if self.D < 0.0:
            raise ValueError(f'D (internal damping) must be >= 0, got {self.D}')
        if self.a > 0.0:
            raise ValueError(f'a (drive deceleration, eq. 7) must be <= 0: the ramp runs at |a| '
                             f'towards the setpoint, got {self.a}')
        if self.u < 0.0:
            raise ValueError(f'u (harmonic amplitude) must be >= 0, got {self.u}')
        if self.alpha < 0.0:
            raise ValueError(f'alpha (frequency ratio) must be >= 0, got {self.alpha}')
        if not 0.0 <= self.rho <= 1.0:
            raise ValueError(f'rho = R_D/R_S must lie in [0, 1], got {self.rho}')
        return self

    def as_dict(self):
        """Flat dict of parameter names (the node's ROS parameter names) to values."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values):
        """Build from a dict of parameter names, ignoring names that are not parameters."""
        names = {f.name for f in fields(cls)}
        kwargs = {k: v for k, v in values.items() if k in names}
        for key in ('mu', 'sigma', 'D', 'v', 'a', 'u', 'alpha', 'setpoint', 'rho', 'D_star'):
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
    def omega0(self):
        """Natural frequency omega0 = sqrt(k/m) in rad/s."""
        return math.sqrt(self.k / self.m)

    @property
    def X0(self):
        """Return the static spring compression X0 = R_S/k in metres."""
        return self.R_S / self.k

    def time(self, tau):
        """Seconds of dimensionless time tau."""
        return tau / self.omega0

    def tau(self, t):
        """Dimensionless time of t seconds."""
        return t * self.omega0

    def position(self, xi):
        """Metres of a dimensionless position."""
        return xi * self.X0

    def velocity(self, xi_dot):
        """Metres per second of a dimensionless velocity."""
        return xi_dot * self.X0 * self.omega0

    def force(self, F):
        """Newtons of a dimensionless force."""
        return F * self.R_S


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

    def to_dimensionless(self, **options):
        """Return (Parameters, Scales) by the definitions of section 3."""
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
        p = Parameters(
            mu=self.M / self.m, sigma=self.K / self.k, D=self.d / (2 * self.m * w0),
            v=self.V / (X0 * w0), a=self.A / (X0 * w0 ** 2), u=self.U / X0,
            alpha=self.Omega / w0, law='custom', rho=self.R_D / self.R_S,
            D_star=self.C / (2 * self.m * w0), **options)
        return p.validate(), scales

    @classmethod
    def from_dimensionless(cls, p, scales):
        """Invert :meth:`to_dimensionless` given the scales m, k, R_S."""
        w0, X0 = scales.omega0, scales.X0
        return cls(
            M=p.mu * scales.m, m=scales.m, k=scales.k, K=p.sigma * scales.k,
            d=2 * p.D * scales.m * w0, R_S=scales.R_S, R_D=p.rho * scales.R_S,
            C=2 * p.D_star * scales.m * w0, V=p.v * X0 * w0, A=p.a * X0 * w0 ** 2,
            U=p.u * X0, Omega=p.alpha * w0)
