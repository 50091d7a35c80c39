"""
The schema of a scenario file: validated and resolved into :class:`Scenario` and :class:`Case`.

``parse_scenario`` checks every key of the rig and study sections (``stickslip_ros.studies.
scenarios`` describes the file) and resolves expressions, disturbances and cases to numbers;
anything it cannot use is a :class:`ScenarioError` naming the file and the key.
"""

from dataclasses import dataclass, field, fields
import math
import os
import re

from stickslip_ros.core import Displacement, Impulse, LAW_NAMES, Parameters, Perturbation, Stop
from stickslip_ros.studies.expressions import evaluate

OUTCOMES = ('sliding', 'stick_slip')
QUANTITIES = ('xi2_dot', 'contact_force', 'eta_dot', 'xi1_dot', 'xi1', 'xi2', 'eta')
DISTURBANCE_TYPES = ('none', 'stop', 'impulse', 'displacement')
# Fraction of the plot's velocity scale below which a stick-slip onset counts as terminal
# (see stickslip_ros.studies.outcome.classify).
DEFAULT_TERMINAL_FRACTION = 0.05
DEFAULT_DT = 0.1

_PARAMETER_FIELDS = {f.name: f for f in fields(Parameters)}
_FLOAT_FIELDS = tuple(n for n, f in _PARAMETER_FIELDS.items() if f.type in ('float', float))
_STUDY_KEYS = ('figure', 'title', 'paper_statement', 'laws', 'quantities', 'extra_quantities',
               'panels', 'captions', 'window', 'output_start', 'tau_end', 'dt', 'disturbance',
               'perturbation', 'expect', 'same_count_tolerance', 'terminal_fraction', 'note',
               'cases')
_CASE_KEYS = ('title', 'reference', 'parameters', 'window', 'output_start', 'tau_end', 'dt',
              'disturbance', 'perturbation', 'expect', 'note')
_NAME = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')


class ScenarioError(ValueError):
    """An unknown or invalid scenario: the message is one line naming file and key."""


# --------------------------------------------------------------------------------- results

@dataclass(frozen=True)
class Case:
    """One panel group of a study: parameters, disturbance and window, resolved to numbers."""

    key: str                 # '' when the study has no cases, else 'a', 'b', ...
    title: str
    reference: bool          # a run added for comparison, not one of the paper's panels
    base: Parameters         # the rig section with the case's overrides (law from the rig)
    window: tuple            # (tau_start, tau_end) of the plots and of the counting
    output_start: float      # samples before this tau are not kept (section 7: 2000 pi)
    tau_end: float           # end of the integration
    dt: float                # sample step of trajectories and sessions
    disturbance: object      # Stop / Impulse / Displacement (stickslip_ros.core), or None
    perturbation: Perturbation
    perturbed_laws: tuple    # laws the seeded perturbation applies to
    expect: dict             # law -> 'sliding' | 'stick_slip'
    note: str = ''

    @property
    def label(self) -> str:
        """Panel label: '(a) title' for the paper's panels, 'reference run: title' else."""
        if self.reference:
            return f'reference run (not in the paper): {self.title}'
        if len(self.key) == 1:
            return f'({self.key}) {self.title}'
        return self.title

    @property
    def tau_stop(self):
        """Drive stop tau_s of eq. (7)."""
        return self.base.stop_time

    def parameters(self, law):
        """Parameters for one law: presets I-IV, or the rig's rho and D* for 'custom'."""
        if law == 'custom':
            return self.base.replace(law='custom', rho=self.base.rho, D_star=self.base.D_star)
        return self.base.replace(law=law)

    def perturbation_for(self, law):
        """Return the seeded perturbation if it applies to this law, else None."""
        if self.perturbation is not None and law in self.perturbed_laws:
            return self.perturbation
        return None

    def disturbances(self):
        """List of disturbance objects for stickslip_ros.core.simulate."""
        return [] if self.disturbance is None else [self.disturbance]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file."""

    name: str                # file stem, e.g. 'fig06_sudden_stop'
    path: str
    figure: str              # the paper's figure number(s), e.g. '6' or '9, 10'
    title: str
    paper_statement: str
    laws: tuple
    quantities: tuple        # what the paper's figure shows
    cases: tuple             # of Case
    extra_quantities: tuple  # plotted too, marked as not in the paper's figure
    panels: dict             # quantity -> the paper's panel letter, when a figure has (a), (b)
    captions: dict           # quantity -> the paper's caption of its own figure (Figs. 4, 5)
    rig_parameters: dict     # the rig section as written
    same_count_tolerance: float = None   # section 7: about the same stick count for all laws
    terminal_fraction: float = DEFAULT_TERMINAL_FRACTION
    note: str = ''
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def figure_numbers(self):
        """Return the figure numbers as ints."""
        return tuple(int(n) for n in re.findall(r'\d+', self.figure))

    @property
    def paper_cases(self):
        """Return the cases that are panels of the paper's figure (not reference runs)."""
        return tuple(c for c in self.cases if not c.reference)


# ------------------------------------------------------------------------------ validation

def check_ros_form(value, where):
    """Raise ScenarioError unless ``value`` can be a ROS 2 parameter (or a map of them)."""
    if isinstance(value, dict):
        if not value:
            raise ScenarioError(f'{where}: an empty map is not a ROS parameter')
        for key, item in value.items():
            if not isinstance(key, str) or not _NAME.match(key):
                raise ScenarioError(f'{where}: {key!r} is not a valid parameter name')
            check_ros_form(item, f'{where}.{key}')
        return
    if isinstance(value, list):
        if not value:
            raise ScenarioError(f'{where}: empty lists are not ROS parameters')
        kinds = {type(v) for v in value}
        if len(kinds) != 1 or kinds.pop() not in (bool, int, float, str):
            raise ScenarioError(f'{where}: a ROS parameter list must hold one scalar type '
                                f'(write 1.0 not 1 among floats), got {value!r}')
        return
    if value is None or not isinstance(value, (bool, int, float, str)):
        raise ScenarioError(f'{where}: {value!r} is not a ROS parameter value')


def _section(data, name, path):
    node = data.get(name)
    if not isinstance(node, dict) or set(node) != {'ros__parameters'} \
            or not isinstance(node['ros__parameters'], dict):
        raise ScenarioError(f'{path}: {name}: expected {name}: {{ros__parameters: {{...}}}}')
    return node['ros__parameters']


def _rig_parameters(rig, path):
    for key, value in rig.items():
        if key not in _PARAMETER_FIELDS:
            raise ScenarioError(f'{path}: rig.{key}: not a model parameter (known: '
                                f'{", ".join(_PARAMETER_FIELDS)})')
        if key in _FLOAT_FIELDS and not isinstance(value, float):
            raise ScenarioError(f'{path}: rig.{key}: must be a float written as such (e.g. '
                                f'5.0), the node declares it as a double, got {value!r}')
        if key not in _FLOAT_FIELDS and not isinstance(value, str):
            raise ScenarioError(f'{path}: rig.{key}: must be a string, got {value!r}')
    try:
        return Parameters.from_dict(rig).validate()
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f'{path}: rig: {exc}') from None


def _override(base, overrides, where):
    if not isinstance(overrides, dict):
        raise ScenarioError(f'{where}: expected a map of model parameters')
    changes = {}
    for key, value in overrides.items():
        if key not in _PARAMETER_FIELDS:
            raise ScenarioError(f'{where}.{key}: not a model parameter')
        if key in _FLOAT_FIELDS:
            try:
                changes[key] = evaluate(value)
            except ValueError as exc:
                raise ScenarioError(f'{where}.{key}: {exc}') from None
        else:
            changes[key] = value
    try:
        return base.replace(**changes).validate()
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f'{where}: {exc}') from None


def _number(value, where, stop=None):
    try:
        return evaluate(value, stop)
    except ValueError as exc:
        raise ScenarioError(f'{where}: {exc}') from None


def _disturbance(spec, where, stop):
    if spec is None:
        return None
    if not isinstance(spec, dict) or 'type' not in spec:
        raise ScenarioError(f'{where}: expected a map with a type '
                            f'({", ".join(DISTURBANCE_TYPES)})')
    kind = spec['type']
    allowed = {'none': (), 'stop': ('drive_velocity', 'tau'), 'impulse':
               ('tau', 'd_xi1_dot', 'd_xi2_dot'), 'displacement': ('tau', 'd_xi1', 'd_xi2')}
    if kind not in allowed:
        raise ScenarioError(f'{where}.type: {kind!r} is not one of {", ".join(DISTURBANCE_TYPES)}')
    for key in spec:
        if key != 'type' and key not in allowed[kind]:
            raise ScenarioError(f'{where}.{key}: not a field of a {kind} disturbance')
    values = {k: _number(v, f'{where}.{k}', stop) for k, v in spec.items() if k != 'type'}
    if kind == 'none':
        return None
    if kind == 'stop':
        if len(values) != 1:
            raise ScenarioError(f"{where}: a stop needs exactly one of drive_velocity (eta0') "
                                'or tau')
        if 'drive_velocity' in values:
            return Stop(drive_velocity=values['drive_velocity'])
        return Stop(tau=values['tau'])
    if 'tau' not in values:
        raise ScenarioError(f'{where}: an {kind} needs tau')
    if kind == 'impulse':
        return Impulse(values['tau'], values.get('d_xi1_dot', 0.0), values.get('d_xi2_dot', 0.0))
    return Displacement(values['tau'], values.get('d_xi1', 0.0), values.get('d_xi2', 0.0))


def _perturbation(spec, where, laws):
    if spec is None:
        return None, ()
    if not isinstance(spec, dict):
        raise ScenarioError(f'{where}: expected {{size: ..., seed: ..., laws: [...]}}')
    for key in spec:
        if key not in ('size', 'seed', 'laws'):
            raise ScenarioError(f'{where}.{key}: not a perturbation field (size, seed, laws)')
    size = _number(spec.get('size', 1e-6), f'{where}.size')
    if not size > 0.0:
        raise ScenarioError(f'{where}.size: must be > 0, got {size}')
    seed = spec.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f'{where}.seed: must be an integer >= 0, got {seed!r}')
    applies = spec.get('laws', list(laws))
    if not isinstance(applies, list) or any(law not in laws for law in applies):
        raise ScenarioError(f'{where}.laws: must list laws of the study ({", ".join(laws)})')
    return Perturbation(size=size, seed=seed), tuple(applies)


def _expect(spec, where, laws):
    if spec is None:
        return {}
    if not isinstance(spec, dict):
        raise ScenarioError(f'{where}: expected a map law -> {" | ".join(OUTCOMES)}')
    for law, outcome in spec.items():
        if law not in laws:
            raise ScenarioError(f'{where}.{law}: not one of the study\'s laws ({", ".join(laws)})')
        if outcome not in OUTCOMES:
            raise ScenarioError(f'{where}.{law}: {outcome!r} is not one of '
                                f'{", ".join(OUTCOMES)}')
    return dict(spec)


def _case(key, spec, study, rig, laws, path):
    where = f'{path}: study' + (f'.cases.{key}' if key else '')
    merged = {k: v for k, v in study.items() if k in _CASE_KEYS}
    merged.update(spec)
    base = rig
    if 'parameters' in spec:
        base = _override(rig, spec['parameters'], f'{where}.parameters')
    stop = base.stop_time
    if not math.isfinite(stop):
        raise ScenarioError(f'{where}: the drive never stops (a = 0); a study needs a < 0')
    window = merged.get('window', ['stop - 300 pi', 'stop + 60'])
    if not isinstance(window, list) or len(window) != 2:
        raise ScenarioError(f'{where}.window: expected [start, end]')
    window = tuple(_number(w, f'{where}.window', stop) for w in window)
    if not 0.0 <= window[0] < window[1]:
        raise ScenarioError(f'{where}.window: need 0 <= start < end, got {window}')
    output_start = _number(merged.get('output_start', window[0]), f'{where}.output_start',
                           stop)
    tau_end = _number(merged.get('tau_end', window[1]), f'{where}.tau_end', stop)
    if not 0.0 <= output_start <= window[0] or tau_end < window[1]:
        raise ScenarioError(f'{where}: need 0 <= output_start <= window start and tau_end >= '
                            f'window end, got output_start={output_start}, tau_end={tau_end}')
    dt = _number(merged.get('dt', DEFAULT_DT), f'{where}.dt')
    if not 0.0 < dt <= 10.0:
        raise ScenarioError(f'{where}.dt: must lie in (0, 10], got {dt}')
    disturbance = _disturbance(merged.get('disturbance'), f'{where}.disturbance', stop)
    if disturbance is not None:
        try:
            tau_d = disturbance.time(base)
        except ValueError as exc:
            raise ScenarioError(f'{where}.disturbance: {exc}') from None
        if not 0.0 <= tau_d <= tau_end:
            raise ScenarioError(f'{where}.disturbance: it happens at tau={tau_d:.6g}, outside '
                                f'[0, {tau_end:.6g}]')
    perturbation, perturbed = _perturbation(merged.get('perturbation'),
                                            f'{where}.perturbation', laws)
    expect = _expect(merged.get('expect'), f'{where}.expect', laws)
    title = merged.get('title', study.get('title', ''))
    reference = spec.get('reference', False)
    if not isinstance(reference, bool):
        raise ScenarioError(f'{where}.reference: must be true or false, got {reference!r}')
    return Case(key=key, title=str(title), reference=reference, base=base, window=window,
                output_start=output_start,
                tau_end=tau_end, dt=dt, disturbance=disturbance, perturbation=perturbation,
                perturbed_laws=perturbed, expect=expect, note=str(spec.get('note', '')))


def _plotted(study, path):
    """Return (quantities, extra_quantities, panels, captions) of a study, validated."""
    lists = {}
    for key, default in (('quantities', ['xi2_dot', 'contact_force']),
                         ('extra_quantities', [])):
        value = study.get(key, default)
        if not isinstance(value, list) or any(q not in QUANTITIES for q in value) \
                or len(set(value)) != len(value):
            raise ScenarioError(f'{path}: study.{key}: a list of distinct names out of '
                                f'{", ".join(QUANTITIES)}')
        lists[key] = tuple(value)
    quantities, extra = lists['quantities'], lists['extra_quantities']
    if not quantities or set(quantities) & set(extra):
        raise ScenarioError(f'{path}: study.extra_quantities: must not repeat quantities, '
                            'and quantities must not be empty')
    panels = study.get('panels', {})
    if not isinstance(panels, dict) or any(q not in quantities for q in panels):
        raise ScenarioError(f'{path}: study.panels: a map from the quantities to the '
                            "paper's panel letters")
    letters = list(panels.values())
    if any(not (isinstance(x, str) and re.fullmatch(r'[a-z]', x)) for x in letters) \
            or len(set(letters)) != len(letters):
        raise ScenarioError(f'{path}: study.panels: distinct single letters (a, b, ...), got '
                            f'{letters!r}')
    captions = study.get('captions', {})
    if not isinstance(captions, dict) or any(q not in quantities or not isinstance(text, str)
                                             for q, text in captions.items()):
        raise ScenarioError(f'{path}: study.captions: a map from the quantities to the '
                            "paper's captions")
    return (quantities, extra, dict(sorted(panels.items(), key=lambda item: item[1])),
            dict(captions))


def parse_scenario(data, path='<scenario>'):
    """Validate a scenario's YAML content; returns a Scenario."""
    for key in data:
        if key not in ('rig', 'study'):
            raise ScenarioError(f'{path}: {key}: unknown top-level key (expected rig, study)')
    rig_values = _section(data, 'rig', path)
    study = _section(data, 'study', path)
    check_ros_form(rig_values, f'{path}: rig')
    check_ros_form(study, f'{path}: study')
    rig = _rig_parameters(rig_values, path)
    for key in study:
        if key not in _STUDY_KEYS:
            raise ScenarioError(f'{path}: study.{key}: unknown key '
                                f'(known: {", ".join(_STUDY_KEYS)})')
    for key in ('figure', 'title', 'laws'):
        if key not in study:
            raise ScenarioError(f'{path}: study.{key}: missing')
    laws = study['laws']
    if not isinstance(laws, list) or any(law not in LAW_NAMES for law in laws) \
            or len(set(laws)) != len(laws):
        raise ScenarioError(f'{path}: study.laws: a list of distinct laws out of '
                            f'{", ".join(LAW_NAMES)}')
    if 'custom' in laws and rig.law != 'custom':
        raise ScenarioError(f'{path}: study.laws: custom needs rig law: custom (rho, D_star)')
    quantities, extra, panels, captions = _plotted(study, path)
    cases_spec = study.get('cases', {'': {}})
    if not isinstance(cases_spec, dict):
        raise ScenarioError(f'{path}: study.cases: expected a map of case name -> overrides')
    cases = []
    for key, spec in cases_spec.items():
        if not isinstance(spec, dict):
            raise ScenarioError(f'{path}: study.cases.{key}: expected a map')
        for k in spec:
            if k not in _CASE_KEYS:
                raise ScenarioError(f'{path}: study.cases.{key}.{k}: unknown key (known: '
                                    f'{", ".join(_CASE_KEYS)})')
        cases.append(_case(key, spec, study, rig, tuple(laws), path))
    tolerance = study.get('same_count_tolerance')
    if tolerance is not None:
        tolerance = _number(tolerance, f'{path}: study.same_count_tolerance')
        if not 0.0 < tolerance < 1.0:
            raise ScenarioError(f'{path}: study.same_count_tolerance: must lie in (0, 1)')
    terminal = _number(study.get('terminal_fraction', DEFAULT_TERMINAL_FRACTION),
                       f'{path}: study.terminal_fraction')
    if not 0.0 <= terminal < 1.0:
        raise ScenarioError(f'{path}: study.terminal_fraction: must lie in [0, 1)')
    name = os.path.splitext(os.path.basename(path))[0]
    return Scenario(name=name, path=path, figure=str(study['figure']),
                    title=str(study['title']),
                    paper_statement=' '.join(str(study.get('paper_statement', '')).split()),
                    laws=tuple(laws), quantities=quantities, cases=tuple(cases),
                    extra_quantities=extra, panels=panels, captions=captions,
                    rig_parameters=dict(rig_values), same_count_tolerance=tolerance,
                    terminal_fraction=terminal, note=' '.join(str(study.get('note', '')).split()),
                    raw=data)
