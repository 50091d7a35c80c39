"""
The one place numba is imported: the ``compiled`` decorator, where its cache lives, and stamps.

Every compiled function of the kernel is decorated with ``compiled``: numba's ``njit`` with
``cache=True``, so that the machine code is compiled once and then loaded from disk.  numba
caches next to the source (``__pycache__``) where that is writable (a colcon or pip install
owned by the user), else in the user's cache directory (``~/.cache/numba``); where neither is
writable (a read-only install run by a user without a home) ``CACHE_DIR`` here, a directory
of the system's temporary folder, is used.  ``NUMBA_CACHE_DIR`` set by the user wins.

numba stamps a cached function with its own source file only; the kernel's functions call
each other across files and compile in constants of the core's modules, so each is stamped
with the hash of all the core's sources (``SOURCE_STAMP``): any change to any of them
recompiles the whole kernel.  ``jitable`` marks a plain function of the core that compiled
code calls too (one source for both paths).

Without numba (not installed, or ``STICKSLIP_NO_KERNEL=1``) ``AVAILABLE`` is False and
``compiled`` returns the plain Python function: the integrator then runs its numpy path.
"""

import glob
import hashlib
import os
import tempfile

_HERE = os.path.dirname(os.path.abspath(__file__))
_KERNEL = os.path.join(_HERE, 'kernel')
REASON = ''
try:
    if os.environ.get('STICKSLIP_NO_KERNEL', '') not in ('', '0'):
        raise ImportError('STICKSLIP_NO_KERNEL is set')
    import numba
    from numba.core import config as _config
    AVAILABLE = True
except ImportError as exc:      # the numpy path serves
    numba = None
    AVAILABLE = False
    REASON = str(exc)


def _stamp() -> str:
    """Return the hash of every source file of the core (the cache's freshness)."""
    digest = hashlib.sha256()
    for path in sorted(glob.glob(os.path.join(_HERE, '*.py'))
                       + glob.glob(os.path.join(_KERNEL, '*.py'))):
        with open(path, 'rb') as f:
            digest.update(f.read())
    return digest.hexdigest()


SOURCE_STAMP = _stamp()


def _writable(path: str) -> bool:
    """Whether a file can be created in ``path`` (made if missing)."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def _user_cache_dir() -> str:
    """Return numba's user-wide cache directory (its own rule, XDG_CACHE_HOME or ~/.cache)."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return os.path.join(base, 'numba')


def cache_dir_fallback(package_dir: str = _KERNEL, user_dir: str = None,
                       environ=os.environ) -> str:
    """
    Return the directory to force as numba's cache, or '' where numba's own choice works.

    numba's choice works when NUMBA_CACHE_DIR is set, the package's ``__pycache__`` is
    writable, or the user's cache directory is; otherwise a folder of the temporary directory,
    one per user.
    """
    if environ.get('NUMBA_CACHE_DIR'):
        return ''
    if _writable(os.path.join(package_dir, '__pycache__')):
        return ''
    if _writable(user_dir or _user_cache_dir()):
        return ''
    uid = os.getuid() if hasattr(os, 'getuid') else 0
    return os.path.join(tempfile.gettempdir(), f'stickslip_ros-numba-{uid}')


CACHE_DIR = ''
if AVAILABLE:
    CACHE_DIR = cache_dir_fallback()
    if CACHE_DIR:
        _config.CACHE_DIR = CACHE_DIR

DISPATCHERS = []


def compiled(function):
    """Compile ``function`` with numba (cached on disk, stamped with the kernel's sources)."""
    if not AVAILABLE:
        return function
    dispatcher = numba.njit(cache=True, error_model='numpy', nogil=False)(function)
    cache = getattr(dispatcher, '_cache', None)
    cache_file = getattr(cache, '_cache_file', None)
    if hasattr(cache_file, '_source_stamp'):
        cache_file._source_stamp = SOURCE_STAMP
    DISPATCHERS.append(dispatcher)
    return dispatcher


def jitable(function):
    """Return ``function``, callable from compiled code as well (numba's register_jitable)."""
    if not AVAILABLE:
        return function
    from numba.extending import register_jitable
    return register_jitable(function)


def cache_location() -> str:
    """Return where the kernel's compiled code is cached ('' without numba)."""
    if not DISPATCHERS:
        return ''
    cache = getattr(DISPATCHERS[0], '_cache', None)
    return getattr(cache, '_cache_path', '') or ''
