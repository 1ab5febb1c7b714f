"""Where a sweep's tasks run: in the driver's process, local worker processes, any
:class:`concurrent.futures.Executor`, or a Dask cluster (imported only when asked for).

Local workers run with ``NUMBA_NUM_THREADS=1`` and one BLAS thread each (:func:`init_worker`):
parallel over tasks, serial inside each.  On Linux they are forked from the driver, which has
imported the package already, so a worker costs milliseconds to start instead of the ~1-3 s
of imports and cache loading of a spawned one (which would make short 2-worker sweeps slower
than serial ones); they are started when the :class:`Engine` is made, before the driver opens the
sweep's folder, so no worker inherits the folder's lock.  Where forking is unsafe (Numba's
thread pool already launched in the driver) or unavailable, or when
``GAITSEARCH_WORKER_START=spawn`` (or ``forkserver``) says so, they are spawned and import the
task code in their initializer.  A Dask scheduler is probed
with a handshake bounded by a timeout before a client is made, so an address that accepts but
never answers (or answers something else) is a clear :class:`SchedulerError`, not a hang.
:meth:`Engine.close` is bounded in time: workers still running after an interruption are
terminated, never waited for.
"""
from __future__ import annotations

import asyncio
import concurrent.futures as cf
import contextlib
import gc
import importlib
import multiprocessing
import numbers
import os
import signal
import sys
import threading
import time
from multiprocessing import resource_tracker

import threadpoolctl

from gaitsearch import checks
from gaitsearch.linalg.threads import cap_numba_threads

#: environment of worker processes: one thread per process (parallel over tasks only)
SINGLE_THREAD_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                     "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: seconds a Dask scheduler has to answer the handshake (default of ``scheduler_timeout``)
SCHEDULER_TIMEOUT = 20.0
#: seconds :meth:`Engine.close` waits for local workers before terminating them
CLOSE_TIMEOUT = 5.0
#: environment variable that chooses how local workers start: fork, spawn or forkserver
START_ENV = "GAITSEARCH_WORKER_START"


class SchedulerError(ConnectionError):
    """The Dask scheduler address cannot be reached, does not answer, or is not a scheduler."""


def init_worker(parent_pid=None, preload=True):
    """Initializer of local worker processes.

    Sets ``NUMBA_NUM_THREADS=1`` (and one OpenMP/BLAS thread) for anything imported later,
    caps an already imported Numba and BLAS (a forked worker inherits the driver's) at one
    thread, lets the driver alone handle signals (workers ignore SIGINT, take the default
    action on SIGTERM and SIGHUP, and are ended by the driver), imports the task code
    (``preload``: once per worker, before its first task), and, given ``parent_pid``, exits
    the worker within a second of its driver's death (``kill -9`` leaves no orphans).  Pass it
    as ``initializer=`` to your own ``ProcessPoolExecutor`` to get the same behaviour.
    """
    os.environ.update(single_thread_env())
    cap_numba_threads()
    with contextlib.suppress(Exception):
        threadpoolctl.threadpool_limits(1)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for name in ("SIGTERM", "SIGHUP"):
            if hasattr(signal, name):
                signal.signal(getattr(signal, name), signal.SIG_DFL)
    if parent_pid is not None:
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if preload:
        importlib.import_module("gaitsearch.sweep.tasks")


def start_method():
    """How local workers start: :data:`START_ENV` if set (fork, spawn or forkserver), else
    ``fork`` on Linux unless Numba's thread pool runs in this process (a forked copy of it
    would deadlock), else ``spawn``."""
    methods = multiprocessing.get_all_start_methods()
    chosen = os.environ.get(START_ENV, "").strip().lower()
    if chosen:
        if chosen not in methods:
            raise ValueError(f"{START_ENV}={chosen!r}: the start methods here are "
                             f"{', '.join(methods)}")
        return chosen
    if sys.platform.startswith("linux") and "fork" in methods and not _numba_threads_launched():
        return "fork"
    return "spawn"


def _watch_parent(parent_pid):
    while True:
        if os.getppid() != parent_pid:
            os._exit(3)
        time.sleep(0.5)


def _numba_threads_launched():
    """True if this process has started Numba's thread pool (its size is then fixed)."""
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    return bool(getattr(parallel, "_is_initialized", False))


def single_thread_env():
    """:data:`SINGLE_THREAD_ENV`, less NUMBA_NUM_THREADS where changing it would make Numba
    refuse (its threads already launched in this process)."""
    env = dict(SINGLE_THREAD_ENV)
    if _numba_threads_launched():
        env.pop("NUMBA_NUM_THREADS")
    return env


def dask_worker_setup(driver_pid):  # runs on each Dask worker (client.run)
    """NUMBA_NUM_THREADS=1 for a worker process's later imports (not for a worker living in
    the driver's own process, whose environment is left alone)."""
    if os.getpid() != driver_pid:
        os.environ.update(single_thread_env())
    return True


@contextlib.contextmanager
def environment(values):
    """Set the environment variables ``values`` for the duration of a ``with`` block."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def check_engine_args(executor, workers, scheduler, scheduler_timeout=SCHEDULER_TIMEOUT):
    """ValueError for bad ``workers``, ``scheduler`` or ``scheduler_timeout``, or for more than
    one of ``executor``, ``workers`` and ``scheduler``."""
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None and not (isinstance(scheduler, str) and scheduler):
        raise ValueError(f"scheduler must be an address such as 'tcp://host:8786', "
                         f"got {scheduler!r}")
    checks.positive_number("scheduler_timeout", scheduler_timeout)
    given = [name for name, v in (("executor", executor), ("workers", workers),
                                  ("scheduler", scheduler))
             if v is not None and not (name == "workers" and v == 1)]
    if len(given) > 1:
        raise ValueError(f"give only one of executor, workers and scheduler, got {given}")


class Engine:
    """How tasks run: in-process (``executor is None``) or through an Executor.

    Parameters as :func:`gaitsearch.sweep.sweep`.  Attributes: ``executor`` (None for serial),
    ``description`` (for the run record), ``max_inflight`` (tasks submitted ahead).
    """

    def __init__(self, executor=None, workers=None, scheduler=None,
                 scheduler_timeout=SCHEDULER_TIMEOUT):
        self.executor = None
        self.owned = False
        self.client = None
        self.max_inflight = 1
        self.description = "serial"
        self._stack = contextlib.ExitStack()
        self._closed = False
        self._own_tracker = False
        check_engine_args(executor, workers, scheduler, scheduler_timeout)
        if scheduler is not None:
            self._connect(scheduler, float(scheduler_timeout))
        elif executor is not None:
            self._adopt(executor)
        elif workers is not None and workers > 1:
            # spawned children inherit the environment as it is when they start: set it for
            # the pool's lifetime (restored in close), so Numba and BLAS start single-threaded
            self._stack.enter_context(environment(single_thread_env()))
            method = start_method()
            # a spawned pool starts multiprocessing's resource tracker, a process that would
            # outlive the sweep: it is stopped in close() when this engine started it
            self._own_tracker = method != "fork" and not _tracker_running()
            self.executor = cf.ProcessPoolExecutor(
                max_workers=workers, mp_context=multiprocessing.get_context(method),
                initializer=init_worker, initargs=(os.getpid(),))
            self.owned = True
            self.description = f"{workers} local processes"
            self.max_inflight = 4 * workers
            # start every worker now (a fork launches them all at the first submit, a spawn one
            # per submit while none is idle): before the driver opens the sweep's folder, and
            # importing while the driver prepares the tasks
            if method == "fork":
                gc.freeze()       # the children's collector then leaves the inherited objects
                try:              # alone (no copy-on-write of their pages by the collector)
                    self.executor.submit(os.getpid)
                finally:
                    gc.unfreeze()
            for _ in range(workers):
                self.executor.submit(os.getpid)

    def _connect(self, scheduler, timeout):
        distributed = import_distributed()
        probe_scheduler(scheduler, timeout)
        try:
            self.client = distributed.Client(scheduler, timeout=f"{timeout}s")
        except (OSError, TimeoutError) as e:
            raise SchedulerError(f"cannot reach the Dask scheduler at {scheduler!r}: "
                                 f"{e}") from None
        self.client.run(dask_worker_setup, os.getpid())
        self.executor = self.client.get_executor()
        self.owned = True
        self.description = f"dask scheduler {scheduler}"
        self.max_inflight = max(4, 4 * sum(self.client.nthreads().values()))

    def _adopt(self, executor):
        if hasattr(executor, "get_executor") and not isinstance(executor, cf.Executor):
            self.executor = executor.get_executor()  # a distributed.Client
            self.description = f"dask client {getattr(executor, 'scheduler', '')}"
            try:
                self.max_inflight = max(4, 4 * sum(executor.nthreads().values()))
            except Exception:  # noqa: BLE001 - any failure: a generous default
                self.max_inflight = 1024
        elif isinstance(executor, cf.Executor):
            self.executor = executor
            self.description = type(executor).__name__
            n = getattr(executor, "_max_workers", None)
            self.max_inflight = 4 * n if isinstance(n, int) else 1024
        else:
            raise TypeError("executor must be a concurrent.futures.Executor or a Dask "
                            f"Client, got {type(executor).__name__}")

    def close(self, interrupted=False):
        """Shut down what this engine started, within about :data:`CLOSE_TIMEOUT` seconds.

        Never blocks in ``shutdown(wait=True)``: a local pool is asked to stop, its workers
        are joined with a deadline and terminated if still alive (at once when
        ``interrupted``), so neither a signal nor a stuck worker can hang the driver.
        """
        if self._closed:
            return
        self._closed = True
        try:
            if self.owned and isinstance(self.executor, cf.ProcessPoolExecutor):
                _close_pool(self.executor, 0.0 if interrupted else CLOSE_TIMEOUT)
                if self._own_tracker:
                    self.executor = None          # its queues' semaphores go first
                    gc.collect()
                    _stop_tracker()
            elif self.owned and self.executor is not None:  # a Dask ClientExecutor
                self.executor.shutdown(wait=False)
            if self.client is not None:
                with contextlib.suppress(Exception):
                    self.client.close(timeout=CLOSE_TIMEOUT)
        finally:
            self._stack.close()


def _tracker_running():
    """Whether multiprocessing's resource tracker process runs for this process."""
    return getattr(resource_tracker._resource_tracker, "_fd", None) is not None


def _stop_tracker():
    """Stop the resource tracker (private API, stable since Python 3.8; skipped without it)."""
    with contextlib.suppress(Exception):
        resource_tracker._resource_tracker._stop()


def _close_pool(pool, grace):
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + grace
    for proc in processes:
        proc.join(max(0.0, deadline - time.monotonic()))
    for proc in processes:
        if proc.is_alive():
            with contextlib.suppress(Exception):
                proc.terminate()
    for proc in processes:
        proc.join(CLOSE_TIMEOUT)
        if proc.is_alive():
            with contextlib.suppress(Exception):
                proc.kill()
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(CLOSE_TIMEOUT)


async def _identity(address, timeout):
    from distributed.comm import connect

    comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
    try:
        await asyncio.wait_for(comm.write({"op": "identity"}), timeout)
        return await asyncio.wait_for(comm.read(), timeout)
    finally:
        comm.abort()


def probe_scheduler(address, timeout=SCHEDULER_TIMEOUT):
    """The identity of the Dask scheduler at ``address``; :class:`SchedulerError` if it
    cannot be reached, does not answer the handshake within ``timeout`` seconds, or answers
    something that is not a Dask scheduler's identity."""
    import_distributed()
    try:
        reply = asyncio.run(_identity(address, timeout))
    except (TimeoutError, asyncio.TimeoutError):
        raise SchedulerError(f"the Dask scheduler at {address!r} did not answer a handshake "
                             f"within {timeout:g} s (is a Dask scheduler listening "
                             "there?)") from None
    except OSError as e:
        raise SchedulerError(f"cannot reach the Dask scheduler at {address!r}: {e}") from None
    except Exception as e:  # noqa: BLE001 - whatever a non-Dask server's reply does to the parser
        raise SchedulerError(f"{address!r} is not a Dask scheduler (its reply could not be read: "
                             f"{type(e).__name__})") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise SchedulerError(f"{address!r} is not a Dask scheduler (it answered {reply!r:.80})")
    return reply


def import_distributed():
    """The ``distributed`` module; ImportError saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise ImportError("Dask is not installed: pip install 'gaitsearch[dask]' "
                          "(or pip install dask distributed)") from None
    return distributed
