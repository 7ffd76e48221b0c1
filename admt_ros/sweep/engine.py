"""Where the cells of a study run: local processes (default) or a Dask distributed cluster.

Both engines do the same three things:

* ``start()`` starts the workers (local: a process pool, nothing to install or start by
  hand; Dask: connects a ``distributed.Client`` to a running scheduler, or to a
  ``LocalCluster`` a test or a benchmark made) and runs the warm-up on every worker
  (imports, numba kernels loaded from their cache, per-worker caches), so the start-up cost
  is measured apart from the cells;
* ``run(fn, items)`` yields ``(index, result)`` as cells finish (any order);
* ``close()``.

There is no queue of our own: the local engine is ``concurrent.futures.ProcessPoolExecutor``
(``workers <= 1``: the calling process, one cell after the other), the cluster engine is
``distributed``'s own ``Client.submit`` / ``as_completed`` (its scheduler places, retries on
a lost worker and balances the cells).

Worker processes run with one BLAS/OpenMP thread each (``OMP_NUM_THREADS`` etc. = 1, as
Dask's nanny sets for its workers): the cells are the parallelism, and two BLAS thread pools
per core only fight. This module imports no numpy at load time, so the setting is in place
before a worker imports it.
"""
from __future__ import annotations

import os
import sys
import time
from typing import Callable, Iterable, Iterator

from .base import StudyError, worker_id
from .base import load_callable as _load

THREAD_ENV = {k: '1' for k in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS',
                               'NUMBA_NUM_THREADS')}


class EngineError(RuntimeError):
    """The engine itself failed (a worker process died, the scheduler went away).

    ``lost`` holds the indices of the items that did not finish."""

    def __init__(self, message: str, lost=()):
        super().__init__(message)
        self.lost = list(lost)


def _exit_with(pid: int):
    """A daemon thread that ends this worker when process ``pid`` (the sweep) ends, however it
    ends (SIGKILL included). A pool worker blocks on its task queue, whose write end it holds
    itself, and holds the forkserver's alive pipe: after a SIGKILL of the sweep, both workers,
    the forkserver and the resource tracker stayed (330 MB). With the workers gone, the
    forkserver sees its pipe close and the tracker its last client: the pool's own shutdown."""
    import select
    import threading
    try:
        fd = os.pidfd_open(pid)
    except (OSError, AttributeError):      # no pidfd (old kernel): poll the parent pid instead
        fd = None
    if fd is None and not _alive(pid):
        os._exit(0)

    def watch():
        if fd is not None:
            select.select([fd], [], [])
        else:
            while _alive(pid):
                time.sleep(1.0)
        os._exit(0)
    threading.Thread(target=watch, name='admt-sweep-watchdog', daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def worker_init(warm_up=None, env: dict | None = None, parent: int | None = None) -> dict:
    """Run once in every worker before its first cell: thread settings, then the warm-up
    (``'module:function'``, or ``('module:function', argument)``; e.g. a tiny run that loads
    the numba kernels). Returns what the worker runs with (checked by the Dask engine
    against the client). ``parent``: the sweep's pid; the worker ends when it does."""
    if parent is not None:
        _exit_with(parent)
    for k, v in (THREAD_ENV if env is None else env).items():
        os.environ.setdefault(k, v)
    t0 = time.perf_counter()
    if isinstance(warm_up, tuple):
        _load(warm_up[0])(warm_up[1])
    elif warm_up:
        _load(warm_up)()
    return {'worker': worker_id(), 'warm_up_s': time.perf_counter() - t0, 'versions': versions()}


def versions() -> dict:
    """Versions of the packages a result depends on (recorded in study.json, compared
    between a Dask client and its workers)."""
    out = {'python': sys.version.split()[0]}
    for name in ('admt_ros', 'numpy', 'scipy', 'numba', 'dask', 'distributed'):
        try:
            from importlib.metadata import version
            out[name] = version(name)
        except Exception:  # noqa: BLE001 - not installed (e.g. dask on a local-only machine)
            out[name] = None
    return out


def _call(fn, item):
    return fn(item)


class LocalEngine:
    """Cells in local processes; ``workers <= 1``: in this process (no pool at all)."""

    kind = 'local'

    def __init__(self, workers: int | None = None, warm_up: str | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.warm_up = warm_up
        self._pool = None
        self.start_s = None
        self.worker_info: list[dict] = []

    @property
    def description(self) -> str:
        return f'local, {self.workers} process{"es" if self.workers > 1 else ""}' + \
            (' (in this process)' if self.workers == 1 else '')

    def start(self) -> float:
        """Start the workers and warm them; returns the start-up wall time [s]."""
        if self.start_s is not None:
            return self.start_s
        t0 = time.perf_counter()
        if self.workers == 1:
            self.worker_info = [worker_init(self.warm_up, env={})]
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor
            # forkserver: safe when the caller has threads (rclpy executors in a test session)
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context('forkserver'),
                                             initializer=worker_init, initargs=(self.warm_up, None, os.getpid()))
            # one task per worker submitted at once starts every process (and its warm-up)
            futs = [self._pool.submit(_warm_probe, 0.2) for _ in range(self.workers)]
            self.worker_info = [f.result() for f in futs]
        self.start_s = time.perf_counter() - t0
        return self.start_s

    def run(self, fn: Callable, items: Iterable) -> Iterator[tuple[int, object]]:
        items = list(items)
        self.start()
        if self._pool is None:
            for i, it in enumerate(items):
                yield i, fn(it)
            return
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool
        futs = {self._pool.submit(_call, fn, it): i for i, it in enumerate(items)}
        done = set()
        try:
            for f in as_completed(futs):
                try:
                    res = f.result()
                except BrokenProcessPool as exc:
                    raise EngineError(f'a local worker process died ({exc})',
                                      [i for i in futs.values() if i not in done]) from None
                done.add(futs[f])
                yield futs[f], res
        finally:
            for f in futs:
                f.cancel()

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _warm_probe(hold_s: float) -> dict:
    """Start-up probe: holds its worker briefly so that each of the N probes lands on its own
    worker; returns the worker's id (its warm-up already ran in the initializer)."""
    time.sleep(hold_s)
    return {'worker': worker_id()}


class DaskEngine:
    """Cells on a Dask distributed cluster through ``distributed.Client``.

    ``address``: ``tcp://host:port`` of a running ``dask scheduler``; or ``cluster``: an
    object a Client accepts (``distributed.LocalCluster``). Every worker needs admt_ros
    installed (the cells are functions of this package, sent by reference).
    """

    kind = 'dask'

    def __init__(self, address: str | None = None, cluster=None, warm_up: str | None = None,
                 connect_timeout: float = 30.0, wait_for_workers: float = 60.0):
        if address is None and cluster is None:
            raise ValueError('DaskEngine needs an address or a cluster')
        self.address = address
        self.cluster = cluster
        self.warm_up = warm_up
        self.connect_timeout = connect_timeout
        self.wait_for_workers_s = wait_for_workers
        self.client = None
        self.start_s = None
        self.worker_info: list[dict] = []
        self.version_mismatch: list[str] = []
        self.workers = 0
        self._lost = False

    @property
    def description(self) -> str:
        where = self.address or getattr(self.cluster, 'scheduler_address', 'LocalCluster')
        return f'dask, {self.workers} worker{"s" if self.workers != 1 else ""} at {where}'

    def start(self) -> float:
        if self.start_s is not None:
            return self.start_s
        t0 = time.perf_counter()
        try:
            from distributed import Client
        except ImportError:
            raise StudyError('--scheduler', 'needs the dask distributed package (pip install -r requirements.txt)') from None
        try:
            self.client = Client(self.cluster if self.cluster is not None else self.address,
                                 timeout=self.connect_timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise StudyError('--scheduler', f'cannot connect to {self.address} within {self.connect_timeout:g} s '
                             f'({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else "no answer"}); '
                             f'start one with `dask scheduler` and `dask worker {self.address}`, or allow longer '
                             f'with --connect-timeout S') from None
        try:
            self.client.wait_for_workers(1, timeout=self.wait_for_workers_s)
        except TimeoutError:
            raise StudyError('--scheduler', f'{self.address}: no worker joined within {self.wait_for_workers_s:g} s '
                             f'(start `dask worker {self.address}` on each machine)') from None
        try:
            info = self.client.run(worker_init, self.warm_up)
        except (ImportError, ModuleNotFoundError) as exc:
            raise StudyError('--scheduler', f'a worker cannot import {exc.name or "admt_ros"}: install admt_ros '
                             f'(pip install -e .) on every worker machine') from None
        self.worker_info = list(info.values())
        self.workers = len(self.worker_info)
        mine = versions()
        for w in self.worker_info:
            diff = [k for k, v in w['versions'].items() if v != mine.get(k) and k in ('admt_ros', 'numpy', 'scipy', 'numba')]
            if diff:
                self.version_mismatch.append(f"{w['worker']}: " + ', '.join(
                    f'{k} {w["versions"][k]} (client {mine[k]})' for k in diff))
        self.start_s = time.perf_counter() - t0
        return self.start_s

    def run(self, fn: Callable, items: Iterable) -> Iterator[tuple[int, object]]:
        from distributed import as_completed
        items = list(items)
        self.start()
        token = os.urandom(4).hex()
        futs = [self.client.submit(fn, it, key=f'admt-cell-{token}-{i}', pure=False) for i, it in enumerate(items)]
        index = {f.key: i for i, f in enumerate(futs)}
        done = set()
        try:
            for f in as_completed(futs, loop=self.client.loop):
                i = index[f.key]
                try:
                    res = f.result()
                except Exception as exc:  # noqa: BLE001 - the cluster's failures (KilledWorker, lost scheduler)
                    if type(exc).__name__ in ('KilledWorker', 'CommClosedError', 'CancelledError', 'FutureCancelledError'):
                        self._lost = True
                        raise EngineError(f'dask: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ""}',
                                          [j for j in range(len(items)) if j not in done]) from None
                    raise
                done.add(i)
                f.release()       # the row is ours now: a worker lost later need not recompute it
                yield i, res
        finally:
            for f in futs:
                if not f.done():
                    f.cancel()

    def close(self):
        if self.client is not None:
            if self._lost:
                # the scheduler is gone: the client's reconnect attempts would log tracebacks
                # for what the run already reported in one line
                import logging
                logging.getLogger('distributed.client').setLevel(logging.CRITICAL)
                logging.getLogger('distributed.core').setLevel(logging.CRITICAL)
            try:
                self.client.close(timeout=10)
            except Exception:  # noqa: BLE001 - closing a client whose scheduler died
                pass
            self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


CONNECT_TIMEOUT_S = 5.0     # an unreachable --scheduler fails after this (a reachable one answers in ms)


def connect_timeout_default() -> float:
    """``$ADMT_DASK_CONNECT_TIMEOUT`` [s] if set to a number > 0, else CONNECT_TIMEOUT_S."""
    import os
    try:
        v = float(os.environ.get('ADMT_DASK_CONNECT_TIMEOUT', ''))
    except ValueError:
        return CONNECT_TIMEOUT_S
    return v if v > 0 else CONNECT_TIMEOUT_S


def make_engine(workers: int | None = None, scheduler: str | None = None, warm_up: str | None = None,
                connect_timeout: float | None = None):
    """The engine the command line asks for: Dask when a scheduler address is given
    (``connect_timeout`` [s]: give up on an unreachable scheduler; default
    :func:`connect_timeout_default`)."""
    if scheduler:
        if not scheduler.startswith(('tcp://', 'tls://', 'inproc://', 'ws://', 'wss://', 'ucx://')):
            raise StudyError('--scheduler', f'must be an address like tcp://host:8786 (got {scheduler!r})')
        return DaskEngine(address=scheduler, warm_up=warm_up,
                          connect_timeout=connect_timeout or connect_timeout_default())
    return LocalEngine(workers, warm_up=warm_up)


def map_cells(fn: Callable, items: Iterable, *, workers: int | None = None, scheduler: str | None = None,
              engine=None, progress: bool = True, desc: str = 'cells', warm_up: str | None = None) -> list:
    """``[fn(item) for item in items]`` on an engine (results in item order), with progress.

    The reproductions' sweeps use this; an exception in a cell propagates (as with a plain
    map). ``engine``: an engine already started (it is not closed here)."""
    from ..core.progress import progress_reporter
    items = list(items)
    own = engine is None
    eng = make_engine(workers, scheduler, warm_up) if own else engine
    out = [None] * len(items)
    bar = progress_reporter(len(items), desc, enabled=progress)
    try:
        for i, res in eng.run(fn, items):
            out[i] = res
            bar.update(1)
    finally:
        bar.close()
        if own:
            eng.close()
    return out
