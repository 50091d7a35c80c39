"""
The compiled core's disk cache follows the core's sources: a changed source compiles afresh.

numba keeps a cached function while its own file is unchanged; the kernel's functions depend
on other files of the core too.  ``jit`` caches them in a directory named after the hash of
all the core's sources, given to numba as its cache directory.  Each test runs a copy of the
package in a subprocess, so the copy's own ``__pycache__`` holds the cache it makes.
"""

import glob
import hashlib
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest
from stickslip_ros.core import jit

REPO_ROOT = Path(__file__).resolve().parents[1]
# g(s) = c0 + c1 s + c2 s**2 of an event function row without harmonic and modes: one compiled
# function of the kernel (kernel.event_rows.value), compiled or loaded from the cache.
CODE = ('import numpy as np; from stickslip_ros.core import jit; '
        'from stickslip_ros.core.kernel import event_rows; '
        'print(event_rows.value(np.array([1.0, 2.0, 3.0, 0.0, 0.0]), 0, '
        'np.zeros(0, dtype=complex), 0.0, 1.0, 0.5)); print(jit.CACHE_DIR)')


@pytest.fixture
def package(tmp_path):
    """Return the root of a copy of the package, without any cache."""
    shutil.copytree(REPO_ROOT / 'stickslip_ros', tmp_path / 'stickslip_ros',
                    ignore=shutil.ignore_patterns('__pycache__'))
    return tmp_path


def _sources_hash(root: Path) -> str:
    """Return the SHA-256 of the core's sources, hashed file by file in sorted path order."""
    core = root / 'stickslip_ros' / 'core'
    digest = hashlib.sha256()
    for path in sorted(glob.glob(str(core / '*.py')) + glob.glob(str(core / 'kernel' / '*.py'))):
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


def _run(root: Path) -> Path:
    """Run CODE on the copy at ``root``; return the cache directory it used."""
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['PYTHONPATH'] = str(root)
    out = subprocess.run([sys.executable, '-c', CODE], cwd=root, env=env, check=True,
                         capture_output=True, text=True, timeout=600).stdout.split('\n')
    assert float(out[0]) == 1.0 + 2.0 * 0.5 + 3.0 * 0.25     # 2.75, by hand
    return Path(out[1])


def _cache_files(directory: Path) -> dict:
    """Return {file: (mtime_ns, bytes)} of numba's index and data files of ``value``."""
    files = list(directory.rglob('event_rows.value-*.nbi')) + list(
        directory.rglob('event_rows.value-*.nbc'))
    return {path: (path.stat().st_mtime_ns, path.read_bytes()) for path in files}


def test_the_cache_is_named_after_the_core_sources_and_reused_while_they_stay(package):
    assert jit.AVAILABLE, f'the compiled kernel is off: {jit.REASON}'
    first = _run(package)
    kernel_cache = package / 'stickslip_ros' / 'core' / 'kernel' / '__pycache__'
    assert first == kernel_cache / ('stickslip_ros-core-' + _sources_hash(package)[:16])
    made = _cache_files(first)
    assert any(p.suffix == '.nbi' for p in made) and any(p.suffix == '.nbc' for p in made)
    # Unchanged sources: the same directory, its files loaded, none written again.
    assert _run(package) == first
    assert _cache_files(first) == made


def test_a_changed_core_source_compiles_into_a_fresh_cache(package):
    first = _run(package)
    # A module the compiled function's file does not import: numba alone would keep the cache.
    model = package / 'stickslip_ros' / 'core' / 'model.py'
    model.write_text(model.read_text() + '\n# a changed source\n')
    second = _run(package)
    assert second != first and second.parent == first.parent
    assert second.name == 'stickslip_ros-core-' + _sources_hash(package)[:16]
    assert _cache_files(second), 'nothing compiled into the fresh cache'
    assert not first.exists(), 'the stale cache of the old sources is left behind'
