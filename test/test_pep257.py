"""Docstring style (PEP 257) as ament_pep257 checks it in ROS 2 Jazzy."""

import logging
from pathlib import Path

from ament_pep257.main import main
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def linted_paths():
    """Return the folders to check: the package, its tests and benchmarks."""
    names = ['stickslip_ros', 'test', 'bench']
    return [str(REPO_ROOT / name) for name in names if (REPO_ROOT / name).exists()]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    # The 'ament' convention; the errors themselves are printed to stderr (shown on failure).
    # ament_pep257 sets pydocstyle's logger to INFO: one 'Checking file' record per file would
    # bury them.
    logging.getLogger('pydocstyle.utils').setLevel(logging.WARNING)
    rc = main(argv=linted_paths())
    assert rc == 0, 'Found code style errors / warnings'
