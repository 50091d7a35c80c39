"""
Where a session may be recorded: one writer per file, and no finished session overwritten.

A session file being written holds an advisory ``fcntl.flock`` (exclusive) for as long as its
writer has it open, taken before a byte is written; a second writer that finds the lock
taken is refused, whichever process it is in (flock locks belong to the open file, so two
recorders of one process exclude each other too).  A recording also creates its file with
``O_EXCL``: a path that exists, a finished session or anything else, is refused with the
reason, never truncated.  (SessionWriter without ``exclusive`` replaces an existing file, as
a batch run re-run into its output folder does, but still never one whose lock is held.)

The lock is advisory: tools that do not take it (cp, another rosbag2) are not kept out; on
local file systems and on NFS (where Linux emulates flock with POSIX locks) it holds between
this package's writers.  It goes away with the writer's file descriptor, also on SIGKILL, so
a killed recording leaves no stale lock behind.
"""

import errno
import fcntl
import os
import stat
from typing import BinaryIO, Optional

from stickslip_ros.sessions.format import RecordPathError


def _lock_holder(path: str) -> Optional[bool]:
    """Return True if another writer holds the file's lock, False if not, None if unknown."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NONBLOCK)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return None
    finally:
        os.close(fd)           # also releases the shared lock taken for the test
    return False


def _existing(path: str) -> str:
    if os.path.isdir(path):
        return f'{path} is a directory'
    if _lock_holder(path):
        return f'{path} is being recorded by another recorder (its lock is held)'
    return (f'{path} exists (a finished or interrupted session is never overwritten; '
            'choose another record_path)')


def check_record_path(path: os.PathLike, create_parents: bool = True) -> Optional[str]:
    """
    Return why ``path`` cannot be recorded to, on one line, or None if it can.

    The reasons: empty path; a directory, an existing file (never overwritten) or one being
    recorded (locked); a file name or path longer than the file system allows; the parent
    missing (with ``create_parents``: the nearest existing ancestor is a file, or not
    writable, so it cannot be created); the parent not writable.  A check, not a promise:
    the recorder opens the file exclusively and refuses with the same reasons if the path
    was taken in between.
    """
    path = os.fspath(path)
    if not path:
        return 'record path is empty'
    if os.path.lexists(path):
        return _existing(path)
    if path.endswith(os.sep):
        return f'{path} names a directory, not a file'
    parent = os.path.dirname(os.path.abspath(path))
    ancestor, missing = parent, []
    while not os.path.lexists(ancestor):
        missing.append(os.path.basename(ancestor))
        ancestor = os.path.dirname(ancestor)
    if not os.path.isdir(ancestor):
        return f'{ancestor} is a file, not a directory'
    if missing and not create_parents:
        return f'parent directory {parent} does not exist'
    try:
        name_max = os.pathconf(ancestor, 'PC_NAME_MAX')
        path_max = os.pathconf(ancestor, 'PC_PATH_MAX')
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    for name in missing + [os.path.basename(path)]:
        if len(os.fsencode(name)) > name_max:
            return (f'file name {name[:40]!r}... is {len(os.fsencode(name))} bytes, longer '
                    f'than the {name_max} the file system allows')
    if len(os.fsencode(os.path.abspath(path))) >= path_max:
        return f'path is longer than the {path_max} bytes the system allows'
    if not os.access(ancestor, os.W_OK | os.X_OK):
        what = 'create the parent directory in' if missing else 'write to'
        return f'cannot {what} {ancestor}: not writable'
    return None


def open_locked(path: str, exclusive: bool) -> BinaryIO:
    """
    Open ``path`` for writing, unbuffered, holding its exclusive lock; RecordPathError if not.

    ``exclusive``: create the file, refusing one that exists.  Otherwise an existing file is
    truncated, but only once its lock is ours.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_CLOEXEC | (os.O_EXCL if exclusive else 0)
    try:
        fd = os.open(path, flags, 0o666)
    except FileExistsError:
        raise RecordPathError(f'cannot record to {path}: {_existing(path)}') from None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise RecordPathError(f'cannot record to {path}: file name too long') from None
        raise
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise RecordPathError(f'cannot record to {path}: it is being recorded by another '
                              'recorder (its lock is held)') from None
    except OSError:
        pass                   # a file system without flock (ENOLCK): write without it
    try:
        if not exclusive and stat.S_ISREG(os.fstat(fd).st_mode):
            os.ftruncate(fd, 0)
        return os.fdopen(fd, 'wb', buffering=0)
    except BaseException:
        os.close(fd)
        raise


__all__ = ['check_record_path', 'open_locked']
