"""flake8 over the package's Python code, as ament_flake8 runs it in ROS 2 Jazzy."""

from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def linted_paths():
    """Return the folders and files to lint: the package, its tests and benchmarks."""
    names = ['stickslip_ros', 'test', 'bench', 'setup.py']
    return [str(REPO_ROOT / name) for name in names if (REPO_ROOT / name).exists()]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    # ament_flake8's own configuration: max line length 99, google import order, single quotes.
    rc, errors = main_with_errors(argv=linted_paths())
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
