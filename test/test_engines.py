"""
The integrator's two phase engines: one interface, chosen once, the same run on both.

``HybridIntegrator(compiled=False)`` takes the numpy engine (the reference), otherwise the
compiled one, which runs a parameter set the kernel cannot (a mode that needs the augmented
fallback) on the numpy engine it extends.  ``test_kernel`` compares the two over random runs;
here, the interface itself and a run that crosses between the kernel and the fallback.
"""

import inspect

from stickslip_ros.core import HybridIntegrator, Parameters
from stickslip_ros.core.engine import PhaseEngine
from stickslip_ros.core.engine_compiled import CompiledEngine
from stickslip_ros.core.engine_numpy import NumpyEngine

# What the integrator asks of an engine, written out: a method added to one engine only, or
# asked of the engines without being part of the interface, shows here.
ASKED = {'adopt', 'audit', 'compiled', 'point', 'run', 'sampler', 'search', 'settle', 'start'}


def test_both_engines_offer_what_the_integrator_asks_with_the_same_arguments():
    assert {n for n in dir(PhaseEngine) if not n.startswith('_')} == ASKED
    for engine in (NumpyEngine, CompiledEngine):
        for name in ASKED - {'compiled'}:
            asked = inspect.signature(getattr(PhaseEngine, name))
            offered = inspect.signature(getattr(engine, name))
            assert list(offered.parameters) == list(asked.parameters), (engine, name)


def test_the_engine_is_chosen_once_when_the_integrator_is_built():
    reference = HybridIntegrator(compiled=False)
    assert type(reference._engine) is NumpyEngine and not reference.compiled
    rig = HybridIntegrator()
    engine = rig._engine
    assert type(engine) is CompiledEngine and rig.compiled
    # critically damped one-mass sliding: the modal form cannot hold it (test_kernel)
    rig = HybridIntegrator(Parameters(model='one_mass', law='I'))
    engine = rig._engine
    rig.set_parameters(rig.params.replace(D=1.0))
    assert rig._engine is engine and not rig.compiled
    rig.set_parameters(rig.params.replace(D=0.5))
    assert rig._engine is engine and rig.compiled


def test_a_run_that_leaves_the_kernel_and_comes_back_is_the_reference_run():
    # The compiled engine hands the parameter set it cannot run to the numpy engine and takes
    # the next one back: the events are those of the numpy engine throughout.
    # one-mass sliding is critically damped at D - D* = 1 (law III: D* = 0.02)
    base = Parameters.paper(law='III', model='one_mass', u=0.1)
    runs = []
    for compiled in (None, False):
        rig = HybridIntegrator(base, compiled=compiled)
        events, kernel = [], []
        for tau, D in ((60.0, 1.0 + base.D_star), (90.0, base.D), (240.0, None)):
            events += rig.advance(tau)
            kernel.append(rig.compiled)
            if D is not None:
                events += rig.set_parameters(rig.params.replace(D=D))
                kernel.append(rig.compiled)
        runs.append((events, kernel, rig.stick_count))
    (events, kernel, sticks), (reference, plain, reference_sticks) = runs
    assert kernel == [True, False, False, True, True] and not any(plain)
    assert [e.kind for e in events] == [e.kind for e in reference]
    assert sum(e.kind == 'stick' for e in events) >= 2      # it does stick-slip
    assert max(abs(a.tau - b.tau) for a, b in zip(events, reference)) <= 1e-11
    assert sticks == reference_sticks
