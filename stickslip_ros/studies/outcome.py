"""
The outcome rule of the paper's studies: count stick phases, tell stick-slip from sliding.

Counting (sections 5-8).  Stick phases are counted in the plotted window, from its start up
to the drive stop tau_s = -v/a (eq. 7); a stick that begins at tau_s itself (the mass comes
to rest with the drive, Fig. 5) is not "before the stop".

Outcome rule.  The paper sorts every disturbed motion into two classes (section 6): "transient
damped vibrations tending to the smooth trivial motion" (permanent sliding) or "a permanent
stick-slip motion".  A run is ``stick_slip`` when at least one stick-slip cycle happens
before the drive stops, where a cycle is a stick phase that

1. is entered by the motion itself, through eq. (5) (xi2' reaches 0 while sliding).  The
   first stick of a sudden disturbance (Fig. 6: xi2' := 0 at eta0') is *forced*: it is the
   disturbance, not a response to it, and it always ends in slip because the drive goes on.
   Counting it would make every disturbed law stick-slip, against section 6;
2. ends in slip (breakaway, eq. 6) before the drive stops; and
3. begins while the mean drive velocity is at least ``terminal_fraction`` (5 %) of its value at
   the window start, i.e. of the velocity scale of the paper's plots.  Any residual damped
   vibration meets the vanishing drive velocity in the last moments before the stop and
   gives a few *terminal* sticks whose velocity excursions (at most that drive velocity) are
   invisible at the paper's scale; the paper calls such motions permanent sliding (Fig. 6,
   laws I and IV).  Terminal sticks are counted and reported, but are not stick-slip.

Everything else is ``sliding``.  The report states the raw counts next to the outcome, so a
reader can apply another rule.
"""

from dataclasses import asdict, dataclass
import math
from typing import Iterable

from stickslip_ros.core import Parameters, STICK

# The rule as the report quotes it.
RULES = (
    "A stick phase counts as stick-slip when (1) it is entered by eq. (5) (xi2' reaches 0 "
    "while sliding), not forced by the disturbance itself (xi2' := 0 of section 6); (2) it "
    'ends in breakaway (eq. 6) before the drive stops; (3) it begins while the mean drive '
    'velocity is at least {terminal:.0%} of its value at the window start (the velocity scale '
    'of the plot); later sticks are terminal: a residual damped vibration meeting the vanishing '
    "drive velocity, invisible at the paper's scale. Outcome stick_slip if there is at least "
    'one such phase, else sliding.')
OUTCOME_NAMES = ('sliding', 'stick_slip')


def mean_drive_velocity(params: Parameters, tau: float) -> float:
    """Mean drive velocity at tau: v ramped at |a| towards the setpoint (eq. 7, u = 0)."""
    if params.a == 0.0:
        return params.v
    if params.v >= params.setpoint:
        return max(params.setpoint, params.v - abs(params.a) * tau)
    return min(params.setpoint, params.v + abs(params.a) * tau)


@dataclass(frozen=True)
class StickStats:
    """Stick phases of one run in [window start, drive stop) and its outcome."""

    n_stick: int            # stick phases entered (all causes)
    n_forced: int           # ... begun by the disturbance itself (xi2' := 0)
    n_cycles: int           # ... stick-slip cycles (rule of the module docstring)
    n_terminal: int         # ... natural ones begun in the terminal zone
    tau_first: float        # first natural stick minus tau_stop (nan if none)
    onset_velocity: float   # mean drive velocity at that stick (nan if none)
    cycle_onset: float      # first stick-slip cycle's stick minus tau_stop (nan if none)
    n_inadmissible: int     # passive force reached +1 in forward_only mode (section 3)
    outcome: str            # 'sliding' | 'stick_slip'

    def as_dict(self) -> dict:
        """Plain dict (JSON-friendly: nan becomes None)."""
        return {key: None if isinstance(value, float) and not math.isfinite(value) else value
                for key, value in asdict(self).items()}


@dataclass
class _OpenStick:
    """The stick phase in progress while the events are scanned."""

    natural: bool           # entered by eq. (5)
    terminal: bool          # entered in the terminal zone
    tau: float


def classify(events: Iterable, params: Parameters, window_start: float,
             terminal_fraction: float) -> StickStats:
    """Count the stick phases of a run's events and classify the outcome (module docstring)."""
    tau_stop = params.stop_time
    eps = 1e-9 * max(1.0, abs(tau_stop)) if math.isfinite(tau_stop) else 0.0
    threshold = terminal_fraction * abs(mean_drive_velocity(params, window_start))
    n_stick = n_forced = n_cycles = n_terminal = n_inadmissible = 0
    tau_first = onset = cycle_onset = math.nan
    open_stick = None
    for e in events:
        before_stop = e.tau < tau_stop - eps
        if e.kind == 'inadmissible_stick' and window_start <= e.tau and before_stop:
            n_inadmissible += 1
        if e.mode_after == STICK and e.mode_before != STICK:
            open_stick = None
            if not (window_start <= e.tau and before_stop):
                continue
            n_stick += 1
            if e.info.get('cause') != 'zero_velocity':
                n_forced += 1
                open_stick = _OpenStick(natural=False, terminal=False, tau=e.tau)
                continue
            w = abs(mean_drive_velocity(params, e.tau))
            open_stick = _OpenStick(natural=True, terminal=w < threshold, tau=e.tau)
            n_terminal += open_stick.terminal
            if math.isnan(tau_first):
                tau_first, onset = e.tau - tau_stop, w
        elif e.mode_before == STICK and e.mode_after != STICK:
            if open_stick is not None and before_stop and open_stick.natural \
                    and not open_stick.terminal:
                n_cycles += 1
                if math.isnan(cycle_onset):
                    cycle_onset = open_stick.tau - tau_stop
            open_stick = None
    return StickStats(n_stick=n_stick, n_forced=n_forced, n_cycles=n_cycles,
                      n_terminal=n_terminal, tau_first=tau_first, onset_velocity=onset,
                      cycle_onset=cycle_onset, n_inadmissible=n_inadmissible,
                      outcome=OUTCOME_NAMES[n_cycles > 0])


def stick_stats(features, params: Parameters, window_start: float,
                terminal_fraction: float) -> StickStats:
    """``classify`` of a run's ``core.Features`` (its event rows, counted compiled)."""
    c = features.counts(window_start, params.stop_time, terminal_fraction, params.v, params.a,
                        params.setpoint)
    n_cycles = int(c[2])
    return StickStats(n_stick=int(c[0]), n_forced=int(c[1]), n_cycles=n_cycles,
                      n_terminal=int(c[3]), tau_first=float(c[4]), onset_velocity=float(c[5]),
                      cycle_onset=float(c[6]), n_inadmissible=int(c[7]),
                      outcome=OUTCOME_NAMES[n_cycles > 0])


def plural(n: int, word: str, plural_word: str = None) -> str:
    """Return '1 stick phase', '2 stick phases' (``plural_word`` for irregular plurals)."""
    return f'{n} {word if n == 1 else (plural_word or word + "s")}'


__all__ = ['classify', 'mean_drive_velocity', 'OUTCOME_NAMES', 'plural', 'RULES',
           'stick_stats', 'StickStats']
