"""
The one place numba is imported: the ``compiled`` decorator, where its cache lives, and stamps.

Every compiled function of the kernel is decorated with ``compiled``: numba's ``njit`` with
``cache=True``, so that the machine code is compiled once and then loaded from disk.

numba keeps a cached function as long as its own source file is unchanged; the kernel's
functions call each other across files and compile in constants of the core's modules, so the
cache must go whenever any of the core's sources changes.  It lies in a directory named after
the hash of all of them (``CACHE_DIR``, ``stickslip_ros-core-<stamp>``), given to numba through its
documented cache directory (``numba.config.CACHE_DIR``, the ``NUMBA_CACHE_DIR`` setting) while
the kernel's functions are decorated: a changed source names a new, empty directory, and the
whole kernel is compiled afresh.  That directory is made in the package's ``__pycache__`` where
it is writable (a colcon or pip install owned by the user, a source tree; stale stamps there
are removed), else in the user's cache directory (``~/.cache/numba``), else in a directory of
the system's temporary folder; ``NUMBA_CACHE_DIR`` set by the user wins.  ``jitable`` marks a
plain function of the core that compiled code calls too (one source for both paths).

Without numba (not installed, or ``STICKSLIP_NO_KERNEL=1``) ``AVAILABLE`` is False and
``compiled`` returns the plain Python function: the integrator then runs its numpy engine.
"""

import glob
import hashlib
import os
import shutil
import tempfile

_HERE = os.path.dirname(os.path.abspath(__file__))
_KERNEL = os.path.join(_HERE, 'kernel')
REASON = ''
try:
    if os.environ.get('STICKSLIP_NO_KERNEL', '') not in ('', '0'):
        raise ImportError('STICKSLIP_NO_KERNEL is set')
    import numba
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


STAMP_PREFIX = 'stickslip_ros-core-'


def cache_root(package_dir: str = _KERNEL, user_dir: str = None, environ=os.environ) -> str:
    """
    Return the directory the stamped cache directory is made in.

    ``NUMBA_CACHE_DIR`` where set, else the package's ``__pycache__`` where it is writable,
    else the user's cache directory, else ``cache_dir_fallback``'s folder.
    """
    fallback = cache_dir_fallback(package_dir, user_dir, environ)
    if fallback:
        return fallback
    if environ.get('NUMBA_CACHE_DIR'):
        return environ['NUMBA_CACHE_DIR']
    in_tree = os.path.join(package_dir, '__pycache__')
    return in_tree if _writable(in_tree) else (user_dir or _user_cache_dir())


def stamped_cache_dir(root: str, stamp: str = SOURCE_STAMP) -> str:
    """Return the cache directory of the sources whose hash is ``stamp``, under ``root``."""
    return os.path.join(root, STAMP_PREFIX + stamp[:16])


def remove_stale(root: str, keep: str) -> None:
    """Remove the stamped cache directories in ``root`` other than ``keep`` (old sources)."""
    for path in glob.glob(os.path.join(root, STAMP_PREFIX + '*')):
        if path != keep:
            shutil.rmtree(path, ignore_errors=True)


CACHE_DIR = ''
if AVAILABLE:
    _ROOT = cache_root()
    CACHE_DIR = stamped_cache_dir(_ROOT)
    if _ROOT == os.path.join(_KERNEL, '__pycache__'):
        # this source tree's own cache: another stamp there is of sources it no longer has
        remove_stale(_ROOT, CACHE_DIR)

DISPATCHERS = []


def compiled(function):
    """Compile ``function`` with numba (cached on disk in ``CACHE_DIR``, the sources' stamp)."""
    if not AVAILABLE:
        return function
    # numba picks a function's cache directory when it is decorated: the stamped one for the
    # kernel's functions only, numba's own choice for any other code in the process
    chosen = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = CACHE_DIR
    try:
        dispatcher = numba.njit(cache=True, error_model='numpy', nogil=False)(function)
    finally:
        numba.config.CACHE_DIR = chosen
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
    return CACHE_DIR
