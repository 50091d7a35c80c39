"""
Every dotted name ``stickslip_ros.<module>.<name>`` the package's sources mention exists.

Docstrings and comments point readers at modules, classes and functions by their dotted names;
a name that was moved or renamed leaves a pointer to nothing.  Read from the sources (the
modules' top-level definitions and imports, a class's own attributes), importing none of the
package.
"""

import ast
import functools
from pathlib import Path
import re

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'stickslip_ros'
DOTTED = re.compile(r'\bstickslip_ros(?:\.\w+)+')


def module_file(parts):
    """Return the file of the module ``parts`` (a list of names), or None."""
    path = PACKAGE.parent.joinpath(*parts)
    for candidate in (path.with_suffix('.py'), path / '__init__.py'):
        if candidate.is_file():
            return candidate
    return None


@functools.lru_cache(maxsize=None)
def defined(path):
    """Return the names a module's body defines or imports, and each class's own attributes."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    names, members = set(), {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
            if isinstance(node, ast.ClassDef):
                members[node.name] = {n.name for n in node.body if isinstance(
                    n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))} | {
                    t.id for n in node.body if isinstance(n, (ast.Assign, ast.AnnAssign))
                    for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
                    if isinstance(t, ast.Name)}
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                names.update(t.id for t in ast.walk(target) if isinstance(t, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split('.')[0] for a in node.names)
    if '__getattr__' in names:
        # names resolved on first use (the package's public API): the keys of its tables
        names.update(k.value for node in tree.body if isinstance(node, ast.Assign)
                     and isinstance(node.value, ast.Dict) for k in node.value.keys
                     if isinstance(k, ast.Constant) and isinstance(k.value, str))
    return names, members


def unresolved(reference):
    """Return why ``reference`` names nothing, or None."""
    parts = reference.split('.')
    for n in range(len(parts), 0, -1):
        path = module_file(parts[:n])
        if path is not None:
            break
    rest = parts[n:]
    if not rest:
        return None
    names, members = defined(path)
    if rest[0] not in names and module_file(parts[:n] + rest[:1]) is None:
        return f'{".".join(parts[:n])} has no {rest[0]}'
    if len(rest) > 1 and rest[0] in members and rest[1] not in members[rest[0]]:
        return f'{".".join(parts[:n + 1])} has no {rest[1]}'
    return None


def references():
    """Return (file:line, dotted name) of every mention in the package's sources."""
    found = []
    for path in sorted(PACKAGE.rglob('*.py')):
        for number, line in enumerate(path.read_text(encoding='utf-8').splitlines(), 1):
            for match in DOTTED.finditer(line):
                where = f'{path.relative_to(PACKAGE.parent)}:{number}'
                found.append((where, match.group(0).rstrip('.')))
    return found


def test_the_check_reads_the_references_and_finds_a_stale_one():
    assert len(references()) > 50
    assert unresolved('stickslip_ros.ros.foxglove_stream.TickStream') is None
    assert unresolved('stickslip_ros.rig.controller.RigController.tick') is None
    assert unresolved('stickslip_ros.core.RANGES') is None
    assert unresolved('stickslip_ros.load_session') is None      # resolved on first use
    assert unresolved('stickslip_ros.rig.foxglove.TickStream') == \
        'stickslip_ros.rig has no foxglove'
    assert unresolved('stickslip_ros.rig.controller.Nothing') == \
        'stickslip_ros.rig.controller has no Nothing'
    assert unresolved('stickslip_ros.rig.controller.RigController.nothing') == \
        'stickslip_ros.rig.controller.RigController has no nothing'


@pytest.mark.parametrize('where, reference', references(), ids=lambda x: x)
def test_every_dotted_name_resolves(where, reference):
    assert unresolved(reference) is None, f'{where}: {reference}'
