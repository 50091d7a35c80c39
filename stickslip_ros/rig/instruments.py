# Copyright 2025 stickslip_ros contributors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Instruments that measure the rig as real ones do, and their faults.  No ROS in here.

A real rig's encoder, tachometer and load cell give neither the exact state nor every tick's
value: what they report is filtered by the sensor's own dynamics, offset, drifting and noisy,
sampled at the instrument's rate and held between samples, quantized by its resolution, and late
by its transport.  :class:`Instrument` is that chain for one measured quantity, applied once a
tick to the exact value, in this order:

1. a first-order low-pass of ``bandwidth`` Hz (a load cell's dynamics), exact for an input
   held over the tick (zero-order hold): y += (1 - exp(-2 pi f dt)) (x - y);
2. ``bias`` plus a random-walk ``drift`` (its standard deviation grows by ``drift`` per square
   root of a second) plus Gaussian ``noise`` of standard deviation ``noise``;
3. sampled at ``sample_rate`` Hz and held between samples (0: every tick);
4. quantized to multiples of ``resolution`` (an encoder's step, an ADC's least bit);
5. delayed by ``latency`` ticks (the first ``latency`` ticks have no measurement);
6. the fault, if one is set: ``stuck`` repeats the last value, ``dropout`` reports nothing,
   ``offset`` adds ``fault_value``, ``drift`` adds ``fault_value`` per second since the fault
   began.

Every random draw comes from the instrument's own generator, seeded by the bank's seed and the
quantity's index, so a seed fixes every measured value of a run and re-simulation reproduces
them.  All instruments are off by default (a measurement equals the exact value).  Values are
in the rig's published units (:mod:`stickslip_ros.rig.units`); times in simulated seconds.
"""

from collections import deque
from dataclasses import dataclass, fields, replace
import math
from typing import Dict, Mapping, Optional

import numpy as np

# The measured quantities, in the order their generators are seeded.
QUANTITIES = ('x1', 'x2', 'x1_dot', 'x2_dot', 'contact_force', 'drive_force')
FAULTS = ('none', 'stuck', 'dropout', 'offset', 'drift')
# The largest latency kept, in ticks (a delay line of that many values per quantity).
MAX_LATENCY_TICKS = 100_000


@dataclass(frozen=True)
class InstrumentSpec:
    """How one quantity is measured; the defaults measure it exactly."""

    noise: float = 0.0          # standard deviation of white noise, per sample
    bias: float = 0.0           # constant offset
    drift: float = 0.0          # random-walk intensity, per sqrt(second)
    resolution: float = 0.0     # quantization step (0: none)
    sample_rate: float = 0.0    # [Hz] own sample rate, held between samples (0: every tick)
    bandwidth: float = 0.0      # [Hz] first-order low-pass (0: none)
    latency: int = 0            # [ticks] transport delay
    fault: str = 'none'         # one of FAULTS
    fault_value: float = 0.0    # the offset, or the drift per second, of the fault

    @property
    def exact(self) -> bool:
        """Whether the measurement is the exact value (every setting off)."""
        return self == InstrumentSpec()

    def refusal(self) -> Optional[str]:
        """Return why these settings cannot be used, or None."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == 'fault':
                if value not in FAULTS:
                    return f"fault {value!r} is not one of {', '.join(FAULTS)}"
                continue
            if f.name == 'latency':
                if isinstance(value, bool) or not isinstance(value, int):
                    return f'latency must be a whole number of ticks, got {value!r}'
                if not 0 <= value <= MAX_LATENCY_TICKS:
                    return f'latency {value} is out of range [0, {MAX_LATENCY_TICKS}] ticks'
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{f.name} must be a number, got {value!r}'
            if not math.isfinite(value):
                return f'{f.name} is not finite: {value!r}'
            if f.name in ('noise', 'drift', 'resolution', 'sample_rate', 'bandwidth') \
                    and value < 0:
                return f'{f.name} = {value!r} must be >= 0'
        return None


class Instrument:
    """The measuring chain of one quantity (module docstring), stepped once a tick."""

    def __init__(self, spec: InstrumentSpec, rng: np.random.Generator):
        reason = spec.refusal()
        if reason is not None:
            raise ValueError(reason)
        self.spec = spec
        self._rng = rng
        self._filtered = None      # low-pass state
        self._drift = 0.0          # random-walk state
        self._held = None          # the sample being held
        self._next_sample_s = None
        self._delay = deque()
        self._last = None          # the last value reported (for a stuck fault)
        self._fault_since_s = None

    def configure(self, spec: InstrumentSpec, t: float) -> None:
        """Take new settings at time ``t``; the filter, drift and delay line carry on."""
        reason = spec.refusal()
        if reason is not None:
            raise ValueError(reason)
        if spec.fault != self.spec.fault:
            self._fault_since_s = t if spec.fault != 'none' else None
        if spec.sample_rate != self.spec.sample_rate:
            self._next_sample_s = None
        self.spec = spec
        while len(self._delay) > spec.latency:
            self._delay.popleft()

    def measure(self, t: float, dt: float, value: float) -> Optional[float]:
        """
        Return the measurement at time ``t`` of the exact ``value``, or None (none yet, dropout).

        ``dt`` is the time since the previous call [s] (the filter's and the drift's step).
        """
        s = self.spec
        if s.bandwidth > 0.0 and self._filtered is not None:
            self._filtered += -math.expm1(-2.0 * math.pi * s.bandwidth * dt) * (
                value - self._filtered)
        else:
            self._filtered = value
        if s.drift > 0.0 and dt > 0.0:
            self._drift += s.drift * math.sqrt(dt) * self._rng.standard_normal()
        if s.sample_rate <= 0.0:
            sample = self._read(self._filtered)
        else:
            if self._next_sample_s is None or t >= self._next_sample_s - 1e-12:
                self._held = self._read(self._filtered)
                # Sample instants on the instrument's own grid, k / sample_rate.
                self._next_sample_s = (math.floor(t * s.sample_rate + 1e-9) + 1) / s.sample_rate
            sample = self._held
        if s.resolution > 0.0:
            sample = s.resolution * round(sample / s.resolution)
        self._delay.append(sample)
        if len(self._delay) <= s.latency:
            return None
        out = self._delay.popleft()
        if s.fault == 'stuck' and self._last is not None:
            return self._last
        if s.fault == 'dropout':
            return None
        if s.fault == 'offset':
            out += s.fault_value
        elif s.fault == 'drift':
            if self._fault_since_s is None:       # drifting from the first measurement on
                self._fault_since_s = t
            out += s.fault_value * (t - self._fault_since_s)
        self._last = out
        return out

    def _read(self, value):
        noise = self.spec.noise * self._rng.standard_normal() if self.spec.noise > 0 else 0.0
        return value + self.spec.bias + self._drift + noise


class InstrumentBank:
    """The rig's instruments, one per quantity of :data:`QUANTITIES`, from one seed."""

    def __init__(self, seed: int = 0, specs: Optional[Mapping[str, InstrumentSpec]] = None):
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f'the instruments seed must be a whole number >= 0, got {seed!r}')
        self.seed = seed
        specs = dict(specs or {})
        unknown = set(specs) - set(QUANTITIES)
        if unknown:
            raise ValueError(f"no instrument for {', '.join(sorted(unknown))}; "
                             f"the quantities are {', '.join(QUANTITIES)}")
        self._instruments = {
            name: Instrument(specs.get(name, InstrumentSpec()),
                             np.random.default_rng([seed, index]))
            for index, name in enumerate(QUANTITIES)}
        self._t = None

    @property
    def specs(self) -> Dict[str, InstrumentSpec]:
        """Return the settings of every quantity."""
        return {name: i.spec for name, i in self._instruments.items()}

    @property
    def exact(self) -> bool:
        """Whether every instrument measures exactly (all off)."""
        return all(i.spec.exact for i in self._instruments.values())

    def configure(self, name: str, t: float, **settings) -> InstrumentSpec:
        """
        Change some settings of quantity ``name`` at time ``t``; return its new settings.

        Raises ValueError with the reason, changing nothing, for an unknown quantity or setting
        or a value :meth:`InstrumentSpec.refusal` refuses.
        """
        if name not in self._instruments:
            raise ValueError(f'no instrument for {name!r}; the quantities are '
                             f"{', '.join(QUANTITIES)}")
        known = {f.name for f in fields(InstrumentSpec)}
        unknown = set(settings) - known
        if unknown:
            raise ValueError(f"{name}: no setting {', '.join(sorted(unknown))}; the settings "
                             f"are {', '.join(sorted(known))}")
        spec = replace(self._instruments[name].spec, **settings)
        reason = spec.refusal()
        if reason is not None:
            raise ValueError(f'{name}: {reason}')
        self._instruments[name].configure(spec, t)
        return spec

    def measure(self, t: float, values: Mapping[str, float]) -> Dict[str, Optional[float]]:
        """Return the measurements at time ``t`` of the exact ``values`` (one call a tick)."""
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        return {name: self._instruments[name].measure(t, dt, values[name])
                for name in QUANTITIES}
