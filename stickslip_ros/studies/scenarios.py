"""
Scenario files: the paper's studies as ROS 2 parameter files (config/scenarios/*.yaml).

A scenario file is a valid ``--params-file`` for the rig node, so the same file starts a live
rig in the figure's configuration (``rig --ros-args --params-file fig06_sudden_stop.yaml``):

.. code-block:: yaml

    rig:                      # the node's parameters: Parameters field names, plain numbers
      ros__parameters: {model: two_mass, mu: 5.0, ..., law: II, rho: 0.75, D_star: 0.0}
    study:                    # no node is called 'study': rcl parses it, nothing uses it
      ros__parameters:
        figure: '6'
        laws: [I, II, III, IV]
        window: ['stop - 300 pi', 'stop + 60']
        disturbance: {type: stop, drive_velocity: 0.15 pi}
        expect: {I: sliding, II: stick_slip, III: stick_slip, IV: sliding}

The study section has to be in ``ros__parameters`` form too: rcl's YAML parser refuses a
node entry that holds values without it ("Cannot have a value before ros__parameters"), so
every value is a scalar, a non-empty list of one type, or a map of those.  Numbers of the
study may be written as expressions of ``pi`` and ``stop`` (the drive stop tau_s = -v/a of
eq. (7)), e.g. ``'stop - 300 pi'``; the rig section holds plain numbers, and floats must be
written as floats (``5.0``), because the node declares them as double parameters.

A study may have ``cases`` (panels (a), (b), ... of one figure, e.g. Fig. 13 a-c): each case
overrides study keys and model parameters.  ``load_scenario`` validates everything and
resolves it into :class:`Scenario` / :class:`Case`; errors are :class:`ScenarioError` with a
one-line message naming the file and the key.
"""

import os
import re

from stickslip_ros.studies.expressions import evaluate
from stickslip_ros.studies.scenario_schema import (Case, parse_scenario, Scenario,
                                                   ScenarioError)
import yaml

__all__ = ['Case', 'evaluate', 'find_scenario', 'list_scenarios', 'load_scenario',
           'parse_scenario', 'Scenario', 'scenario_directory', 'ScenarioError']


# ---------------------------------------------------------------------------------- files

def scenario_directory():
    """Return the folder of the shipped scenarios (source tree, else the installed share)."""
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    source = os.path.join(os.path.dirname(package), 'config', 'scenarios')
    if os.path.isdir(source):
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory('stickslip_ros'), 'config',
                            'scenarios')
    except Exception:  # noqa: B902 - PackageNotFoundError or no ament index at all
        return source


def list_scenarios(directory=None):
    """Paths of the shipped scenario files, sorted by name."""
    directory = directory or scenario_directory()
    if not os.path.isdir(directory):
        return []
    return sorted(os.path.join(directory, n) for n in os.listdir(directory)
                  if n.endswith('.yaml'))


def find_scenario(name, directory=None):
    """Path of a scenario given a path, a file stem, or a figure ('fig6', '6', 'fig09')."""
    if os.path.isfile(name):
        return name
    if os.sep in name or name.endswith(('.yaml', '.yml')):
        if os.path.isdir(name):
            raise ScenarioError(f'{name}: is a folder, not a scenario file')
        if not os.path.exists(name) and os.path.basename(name) not in (
                os.path.basename(p) for p in list_scenarios(directory)):
            raise ScenarioError(f'{name}: no such file')
    paths = list_scenarios(directory)
    stems = {os.path.splitext(os.path.basename(p))[0]: p for p in paths}
    if name in stems:
        return stems[name]
    stem = os.path.splitext(os.path.basename(name))[0]
    if stem in stems:
        return stems[stem]
    m = re.fullmatch(r'(?:fig(?:ure)?)?\s*0*(\d+)', name.strip().lower())
    if m:
        wanted = int(m.group(1))
        for path in paths:
            try:
                figure = _read(path).get('study', {}).get('ros__parameters', {}).get('figure')
            except ScenarioError:
                continue
            if wanted in (int(n) for n in re.findall(r'\d+', str(figure))):
                return path
    known = ', '.join(sorted(stems)) or 'none found'
    raise ScenarioError(f'unknown scenario {name!r} (known: {known})')


def _read(path):
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ScenarioError(f'{path}: cannot read: {exc.strerror or exc}') from None
    except yaml.YAMLError as exc:
        where = getattr(exc, 'problem_mark', None)
        line = f' at line {where.line + 1}' if where is not None else ''
        raise ScenarioError(f'{path}: not valid YAML{line}') from None
    if not isinstance(data, dict):
        raise ScenarioError(f'{path}: expected a mapping with the keys rig and study')
    return data


def load_scenario(name, directory=None):
    """Load and validate a scenario by path, stem or figure number; returns a Scenario."""
    path = find_scenario(name, directory)
    data = _read(path)
    return parse_scenario(data, path)
