"""
Where a sweep's points run: in this process, on local worker processes, or on a Dask cluster.

Points go out in chunks of neighbouring points (a chunk shares its integrators, see
``sweep.RigCache``).  Ctrl-C (KeyboardInterrupt in this process) stops the work within a
second and keeps every point that finished:

* local processes ignore SIGINT themselves; this process sets a shared stop flag that they
  check between points, cancels the chunks not yet started and collects the partial chunks
  the workers hand back;
* on Dask the chunks not yet started are cancelled on the scheduler and the client leaves;
  a chunk already running on a worker ends there on its own (it is a fraction of a second of
  work) and its result is dropped.

``execute`` returns whether it was interrupted; ``run_sweep`` runs a whole grid through it.
"""

import math
import os
import signal
import threading
import time
from typing import Callable, List, Optional, Sequence

import numpy as np

from stickslip_ros.studies.scenarios import Scenario
from stickslip_ros.studies.sweep import (check_grid, grid_points, RigCache, select_case,
                                         SweepError, SweepResult, SweepTask)

# A chunk should take well under a second, so that nothing waits long on a running one.
_MAX_CHUNK = 16
# How long an interrupted local sweep waits for the partial chunks of its workers.
_GRACE_SECONDS = 0.5

_worker = {'task': None, 'stop': None, 'cache': None}
_thread = threading.local()     # a Dask worker may run several chunks at once, in threads


def evaluate_chunk(task: SweepTask, chunk: Sequence[tuple], stop=None,
                   cache: Optional[RigCache] = None) -> List[tuple]:
    """Return [(index, PointStats)] of a chunk's points; stop early once ``stop`` is set."""
    cache = cache or RigCache()
    out = []
    for index, values in chunk:
        if stop is not None and stop.is_set():
            break
        out.append((index, task.evaluate(values, cache)))
    return out


def _init_worker(task, stop):
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # Ctrl-C is the parent's to handle
    _worker.update(task=task, stop=stop, cache=RigCache())
    # a worker whose parent is gone (killed) would wait for work forever: leave with it
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, name='parent-watch', daemon=True).start()


def _pool_chunk(chunk):
    return evaluate_chunk(_worker['task'], chunk, _worker['stop'], _worker['cache'])


def _dask_chunk(task, chunk):
    if getattr(_thread, 'task', None) is not task:
        _thread.task, _thread.cache = task, RigCache()
    return evaluate_chunk(task, chunk, cache=_thread.cache)


def chunk_points(points: Sequence[tuple], workers: int,
                 chunk_size: Optional[int] = None) -> List[list]:
    """Split the points into chunks: several per worker, none over ``_MAX_CHUNK`` points."""
    size = chunk_size or max(1, min(_MAX_CHUNK, math.ceil(len(points) / (8 * workers))))
    return [list(points[i:i + size]) for i in range(0, len(points), size)]


def execute(task: SweepTask, points: Sequence[tuple], finished: Callable[[list], None],
            workers: int = 1, scheduler: Optional[str] = None,
            chunk_size: Optional[int] = None) -> bool:
    """Evaluate the points, handing each chunk's results to ``finished``; True if interrupted."""
    chunks = chunk_points(points, workers, chunk_size)
    if scheduler:
        return _on_dask(task, chunks, finished, scheduler)
    if workers == 1 or len(chunks) == 1:
        cache = RigCache()
        try:
            for chunk in chunks:
                finished(evaluate_chunk(task, chunk, cache=cache))
        except KeyboardInterrupt:
            return True
        return False
    return _on_processes(task, chunks, finished, workers)


def _on_processes(task, chunks, finished, workers):
    import concurrent.futures as cf
    import multiprocessing
    context = multiprocessing.get_context()
    stop = context.Event()
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                  initializer=_init_worker, initargs=(task, stop))
    futures, handled = [], set()
    interrupted = False
    try:
        futures = [pool.submit(_pool_chunk, chunk) for chunk in chunks]
        for future in cf.as_completed(futures):
            handled.add(future)
            finished(future.result())
        return False
    except KeyboardInterrupt:
        interrupted = True
        stop.set()
        for future in futures:
            future.cancel()
        # the running chunks return what they did so far, at the next point
        cf.wait([f for f in futures if not f.done()], timeout=_GRACE_SECONDS)
        for future in futures:
            if future not in handled and future.done() and not future.cancelled() \
                    and future.exception() is None:
                finished(future.result())
        return True
    finally:
        # after an interrupt the workers have stopped at their next point: do not wait
        pool.shutdown(wait=not interrupted, cancel_futures=True)


def check_reachable(scheduler: str) -> None:
    """Raise SweepError at once when nothing listens at a tcp:// scheduler address."""
    import socket
    from urllib.parse import urlsplit
    try:
        address = urlsplit(scheduler if '://' in scheduler else f'tcp://{scheduler}')
        scheme, host, port = address.scheme, address.hostname, address.port
    except ValueError:
        raise SweepError(f'bad Dask scheduler address {scheduler!r}: expected '
                         'tcp://host:port') from None
    if scheme != 'tcp' or not host or not port:
        return          # another protocol (tls, inproc, ...): the client says what is wrong
    try:
        socket.create_connection((host, port), timeout=3.0).close()
    except OSError as exc:
        raise SweepError(f'cannot connect to the Dask scheduler {scheduler}: '
                         f'{exc.strerror or exc}') from None


def _on_dask(task, chunks, finished, scheduler):
    try:
        from distributed import as_completed, Client
    except ImportError:
        raise SweepError('--scheduler needs dask.distributed (pip install '
                         "'dask[distributed]'; pinned in requirements.txt)") from None
    check_reachable(scheduler)
    try:
        client = Client(scheduler, timeout='10s')
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f'cannot connect to the Dask scheduler {scheduler}: '
                         f'{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}'
                         ) from None
    futures, handled = [], set()
    try:
        shared = client.scatter(task, broadcast=True)
        futures = [client.submit(_dask_chunk, shared, chunk, pure=False) for chunk in chunks]
        for future in as_completed(futures):
            handled.add(future.key)
            finished(future.result())
        return False
    except KeyboardInterrupt:
        client.cancel([f for f in futures if not f.done()], force=True)
        for future in futures:
            if future.key not in handled and future.status == 'finished':
                finished(future.result(timeout=_GRACE_SECONDS))
        return True
    finally:
        client.close(timeout=0.5)


def run_sweep(scenario: Scenario, law: str, names: Sequence[str], values: Sequence,
              case=None, workers: int = 1, scheduler: Optional[str] = None,
              progress: bool = False, chunk_size: Optional[int] = None) -> SweepResult:
    """
    Run a sweep; ``names``/``values``: one or two parameter names and their grids.

    ``workers`` local processes, or a Dask ``scheduler`` address.  A KeyboardInterrupt
    returns the result so far with ``interrupted`` set (the other points are not_run).
    """
    names = tuple(names)
    values = tuple(np.atleast_1d(np.asarray(v, dtype=float)) for v in values)
    check_grid(names, values)
    if law not in scenario.laws:
        raise SweepError(f'{scenario.name} has no law {law} (it has {", ".join(scenario.laws)})')
    if int(workers) < 1:
        raise SweepError(f'workers must be >= 1, got {workers}')
    case = select_case(scenario, case)
    result = SweepResult(scenario, case, law, names, values)
    task = SweepTask(case, law, scenario.terminal_fraction, names)
    points = grid_points(names, values)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(points), desc=f'sweep {" x ".join(names)}', unit='point',
                   leave=False)

    def finished(chunk_result):
        for index, stats in chunk_result:
            result.points[index] = stats
        if bar is not None:
            bar.update(len(chunk_result))
    try:
        result.interrupted = execute(task, points, finished, workers=int(workers),
                                     scheduler=scheduler, chunk_size=chunk_size)
    finally:
        if bar is not None:
            bar.close()
    return result


__all__ = ['check_reachable', 'chunk_points', 'evaluate_chunk', 'execute', 'run_sweep']
