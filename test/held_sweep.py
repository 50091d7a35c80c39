"""
A sweep task whose points wait for the test: the first chunks run, the others wait for a file.

The first point of a chunk takes a ticket for its chunk (a file created with O_EXCL, so two
workers never share one) from a folder shared by every process of the sweep; the points of
the first ``free`` chunks to start run at once, every other point waits until the test
creates the release file.  Each point that runs leaves
a line in ``ran.log``, so the test counts the points that ran in whatever process ran them.
The task is pickled to local workers and Dask workers alike (they import this module from
the test folder, which is on their sys.path).
"""

from dataclasses import dataclass
from functools import cached_property
import os
import time

from stickslip_ros.studies.sweep import SweepTask

# A hang guard: a held point gives up when no test releases it.
HOLD_DEADLINE = 300.0


@dataclass(frozen=True)
class HeldTask(SweepTask):
    """
    A SweepTask whose points wait until ``folder``/release exists, but those of ``free`` chunks.

    ``chunks``: the sweep's chunks as execute splits them (``sweep_exec.chunk_points``).
    """

    folder: str = ''
    free: int = 0
    chunks: tuple = ()

    @cached_property
    def _chunk_of(self):
        return {tuple(values): n for n, chunk in enumerate(self.chunks) for _, values in chunk}

    def evaluate(self, values, cache=None):
        chunk = self._chunk_of[tuple(values)]
        if not os.path.exists(os.path.join(self.folder, f'free{chunk}')) and \
                not _ticket(self.folder, self.free, chunk):
            release = os.path.join(self.folder, 'release')
            deadline = time.monotonic() + HOLD_DEADLINE
            while not os.path.exists(release):
                if time.monotonic() > deadline:
                    raise TimeoutError('timed out waiting for the test to release the sweep')
                time.sleep(0.01)
        stats = super().evaluate(values, cache)
        with open(os.path.join(self.folder, 'ran.log'), 'a', encoding='utf-8') as log:
            log.write(f'{values}\n')
        return stats


def _ticket(folder, free, chunk):
    """Take one of the ``free`` tickets for this chunk; False once they are all taken."""
    for n in range(free):
        try:
            os.close(os.open(os.path.join(folder, f'ticket{n}'), os.O_CREAT | os.O_EXCL))
            open(os.path.join(folder, f'free{chunk}'), 'x').close()
            return True
        except FileExistsError:
            continue
    return False


def release(folder):
    """Let every held point run."""
    open(os.path.join(folder, 'release'), 'x').close()


def ran(folder):
    """Return how many points ran to the end."""
    try:
        with open(os.path.join(folder, 'ran.log'), encoding='utf-8') as log:
            return len(log.read().splitlines())
    except FileNotFoundError:
        return 0
