"""
The package's import graph: the layer order of docs/architecture.md and no cycles.

Read from the sources (every import, also those inside functions), so the test imports none
of the package.  A module importing one of its own parent packages is no edge: Python runs a
package's ``__init__`` before any of its modules anyway.
"""

import ast
import os

import pytest

ROOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'stickslip_ros')
# core -> rig -> sessions -> ros / studies: a layer imports only those before it (and itself);
# the two front ends, ros and studies, not each other.
RANK = {'core': 0, 'rig': 1, 'sessions': 2, 'ros': 3, 'studies': 3}


def modules():
    """Return {module name: file} of the package."""
    found = {}
    for folder, _, files in os.walk(ROOT):
        for name in files:
            if name.endswith('.py'):
                path = os.path.join(folder, name)
                module = os.path.relpath(path[:-3], os.path.dirname(ROOT)).replace(os.sep, '.')
                found[module[:-len('.__init__')] if module.endswith('.__init__') else module] = \
                    path
    return found


def imports(module, path, known):
    """Return the package modules ``module`` imports anywhere in its file."""
    with open(path, encoding='utf-8') as f:
        tree = ast.parse(f.read(), path)
    package = module if path.endswith('__init__.py') else module.rsplit('.', 1)[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(parts + ([base] if base else []))
            # `from pkg import name`: the submodule pkg.name where there is one, else pkg
            names = [f'{base}.{a.name}' if f'{base}.{a.name}' in known else base
                     for a in node.names]
        else:
            continue
        for name in names:
            if name in known and name != module and not module.startswith(name + '.'):
                out.add(name)
    return out


@pytest.fixture(scope='module')
def graph():
    known = modules()
    return {m: imports(m, p, known) for m, p in known.items()}


def layer(module):
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else None


def test_the_graph_is_read_whole(graph):
    # A graph read wrong (no edges, or the layers missing) would pass the checks below.
    assert {layer(m) for m in graph} >= set(RANK)
    assert 'stickslip_ros.core.integrator' in graph['stickslip_ros.core.batch']
    assert 'stickslip_ros.core.warmup' in graph['stickslip_ros.ros.rig_startup'] or \
        'stickslip_ros.core' in graph['stickslip_ros.ros.rig_startup']


def test_each_layer_imports_only_the_layers_before_it(graph):
    wrong = [(m, d) for m, deps in graph.items() for d in deps
             if layer(m) in RANK and layer(d) in RANK and layer(m) != layer(d)
             and RANK[layer(d)] >= RANK[layer(m)]]
    assert wrong == []


def test_there_is_no_import_cycle(graph):
    # Tarjan's strongly connected components: any of more than one module is a cycle.
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert cycles == []
