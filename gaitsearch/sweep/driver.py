"""The sweep driver: run the tasks of a spec not yet done in an output folder, resumable after
any interruption.

Signals
-------
SIGINT, SIGTERM and SIGHUP are handled while a sweep runs (a signal ignored when the sweep
starts, as under ``nohup`` or in a background job, stays ignored).  A handler never raises
while the driver does its bookkeeping: it records the signal, and the driver stops at its next
check (between tasks, or at once while a serial task computes).  Then the workers are
terminated, ``results.csv`` and the manifest are written from the task files, and
:class:`SweepInterrupted` is raised (exit status 128 + the signal number from the CLI).  A
signal during that final write is recorded (the manifest is written again) and honoured after
it; one after the last write, when every result is saved, ends nothing (the sweep returns).  So
a signal at any moment either completes the run's bookkeeping, with the manifest saying whether
the run was interrupted exactly when the sweep raises, or (``kill -9``) leaves a folder that
the next run repairs: its run records are recounted from the task files.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import signal
import sys
import threading
import time
import traceback
from pathlib import Path

import pandas as pd
from tqdm.auto import tqdm

from gaitsearch import diagnostics
from gaitsearch.interrupts import Interrupted
from gaitsearch.provenance import code_version
from gaitsearch.sweep import store
from gaitsearch.sweep.executors import SCHEDULER_TIMEOUT, Engine, check_engine_args
from gaitsearch.sweep.spec import NAMED_CONTROLS, SpecError, brief, load_control, load_spec
from gaitsearch.sweep.tasks import run_guarded

#: the signals a sweep handles (where the platform has them)
HANDLED_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


class SweepInterrupted(Interrupted):
    """Raised by :func:`sweep` on SIGINT, SIGTERM or SIGHUP after the finished results are
    saved; ``signum`` is the signal, ``reported`` whether the sweep said so on stderr."""

    def __init__(self, signum, reported=False):
        super().__init__(signum)
        self.reported = reported


class Signals:
    """The sweep's signal handlers, for the duration of a ``with`` block (main thread only).

    A handler records the first signal in ``received``; it raises :class:`SweepInterrupted`
    only inside :meth:`interruptible` (around a serial task or the start of an executor), so
    the driver's own file writes are never cut short.  Dispositions that are ``SIG_IGN`` when
    the block starts are left alone.
    """

    def __init__(self):
        self.received = None
        self.armed = False
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for name in HANDLED_SIGNALS:
                sig = getattr(signal, name, None)
                if sig is not None and signal.getsignal(sig) != signal.SIG_IGN:
                    self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, old in self._previous.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)

    def _handle(self, signum, frame):
        if self.received is None:
            self.received = signum
        if self.armed:
            self.armed = False
            raise SweepInterrupted(signum)

    @contextlib.contextmanager
    def interruptible(self):
        """A block that a signal interrupts at once (raising :class:`SweepInterrupted`)."""
        self.check()
        self.armed = True
        try:
            yield
        finally:
            self.armed = False

    def check(self):
        """Raise :class:`SweepInterrupted` if a signal has arrived."""
        if self.received is not None:
            raise SweepInterrupted(self.received)


@dataclasses.dataclass
class SweepResult:
    """What :func:`sweep` did.

    Attributes
    ----------
    out : Path
    table : pandas.DataFrame
        ``results.csv`` as written (one row per task, ``status`` column).
    n_tasks, completed, failed_now : int
        Tasks in the sweep; tasks this run finished; tasks that failed in this run.
    done, failed, pending : list of int
        Task numbers by status after this run.
    elapsed_s : float
    """

    out: Path
    table: pd.DataFrame
    n_tasks: int
    completed: int
    failed_now: int
    done: list
    failed: list
    pending: list
    elapsed_s: float

    @property
    def complete(self) -> bool:
        """True when every task is done."""
        return len(self.done) == self.n_tasks




def sweep(spec, out, executor=None, workers=None, quiet=False, scheduler=None,
          scheduler_timeout=SCHEDULER_TIMEOUT) -> SweepResult:
    """Run the tasks of ``spec`` not yet done in ``out``; resumable after any interruption.

    Parameters
    ----------
    spec : str, os.PathLike, dict or Spec
        A TOML spec file or the equivalent dict (see :mod:`gaitsearch.sweep`).
    out : str or os.PathLike
        Output folder: created (once the executor is up) if absent; an existing one must hold
        a sweep of the same spec.  A folder whose manifest was lost is rebuilt from the spec
        and its task files; damaged task files are reported and their tasks rerun.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where tasks run (the caller keeps ownership: it is not shut down).
    workers : int, optional
        Start this many local worker processes (``NUMBA_NUM_THREADS=1`` in each).  ``None`` or
        1 runs the tasks in this process.
    quiet : bool
        No progress bar and no messages on stderr.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); needs ``gaitsearch[dask]``.
    scheduler_timeout : float
        Seconds the scheduler has to answer the handshake (default 20).

    Returns
    -------
    SweepResult

    Raises
    ------
    SpecError
        A bad value in the spec.
    SpecMismatchError
        ``out`` holds a sweep of another spec.
    SchedulerError
        The scheduler cannot be reached or does not answer in time (nothing written).
    StorageError
        A file could not be written (disk full, read-only, permission): names the path.
    SweepInterrupted
        On SIGINT, SIGTERM or SIGHUP, after the finished results are saved.

    Examples
    --------
    >>> spec = {"params": {"kind": "evaluate", "control": "travelling_wave"},
    ...         "grid": {"lam": [0.0, 1.0]}}
    >>> res = sweep(spec, "out/tw", quiet=True)             # doctest: +SKIP
    >>> res.table[["lam", "P2"]]                            # doctest: +SKIP
    """
    start = time.perf_counter()
    check_engine_args(executor, workers, scheduler, scheduler_timeout)
    spec = load_spec(spec)
    say = (lambda msg: None) if quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    with Signals() as signals:
        with signals.interruptible():
            engine = Engine(executor, workers, scheduler, scheduler_timeout)
        try:
            folder = store.Folder(out, len(spec))
            with store.storage(folder.root):
                folder.root.mkdir(parents=True, exist_ok=True)
            with store.lock(folder.root):
                res = _run(spec, folder, engine, signals, say, quiet)
        finally:
            engine.close(interrupted=signals.received is not None)
    res.elapsed_s = time.perf_counter() - start
    say(f"sweep {str(folder.root)!r}: {len(res.done)}/{res.n_tasks} done, {res.completed} this "
        f"run, {len(res.failed)} failed, in {res.elapsed_s:.1f} s; table "
        f"{str(folder.results)!r}")
    if res.failed:
        say(f"failed tasks {res.failed[:20]}{' ...' if len(res.failed) > 20 else ''}: see "
            f"{str(folder.failures)!r}; rerun the same command to retry them")
    return res


def _fresh_manifest(spec, version):
    return {**spec.identity(), "name": spec.name, "description": spec.description,
            "spec": spec.source, "spec_base": str(spec.base), "spec_file": spec.path,
            "n_tasks": len(spec), "code_version": version,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "runs": [], "status": {}}


def _open(spec, folder, version, say):
    """The manifest of this run (written before any task runs), its run record and the
    folder's state (as :func:`store.scan`); repairs and damage are reported once each."""
    manifest, note = store.open_manifest(folder, spec.identity(), _fresh_manifest(spec, version))
    if note:
        say(f"note: {note}")
    if manifest.get("code_version") != version:
        say(f"note: code version {version} differs from the first run's "
            f"{manifest.get('code_version')}; each task file records its own")
    for d in (folder.tasks, folder.gaits):
        with store.storage(d):
            d.mkdir(exist_ok=True)
    folder.clean_temporaries()
    state = store.scan(folder, manifest["tasks"])
    for problem in state["damaged"].values():
        say(f"damaged task file {problem}: its task reruns")
    store.reconcile_runs(folder, manifest, state)
    run = {"run": len(manifest["runs"]), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
           "code_version": version, "executor": None, "completed": 0, "failed": 0,
           "interrupted": None, "python": sys.version.split()[0]}
    manifest["runs"].append(run)
    return manifest, run, state


def _run(spec, folder, engine, signals, say, quiet):
    version = code_version()
    manifest, run, state = _open(spec, folder, version, say)
    run["executor"] = engine.description
    store.atomic_write_text(folder.manifest, store.dumps_manifest(manifest))   # before any task
    entries = manifest["tasks"]
    n = len(entries)
    pending = [e for e in entries if e["task"] not in state["done"]]
    cache = {}
    payloads = {e["task"]: payload(e, spec, cache) for e in pending}
    meta = {"code_version": version, "run": run["run"], "spec_file": spec.path}
    say(f"sweep {str(folder.root)!r}: {n} tasks, {n - len(pending)} done, {len(pending)} to "
        f"run ({engine.description})")
    bar = _progress(n, n - len(pending), quiet)
    counts = {"failed": 0}

    def on_outcome(entry, outcome):
        store.record(folder, entry, outcome, meta)
        if outcome["status"] != "done":
            counts["failed"] += 1
            _log(bar, say, f"task {entry['task']} failed ({brief(entry['params'])}): "
                           f"{outcome['error']}")
        elif outcome["result"].get("doubtful"):      # its row's doubtful column says it too
            diagnostics.doubt(f"task {entry['task']} ({brief(entry['params'])}): "
                              f"{outcome['result']['doubtful']}")
        if bar is not None:
            bar.update(1)
            if counts["failed"]:
                bar.set_postfix(failed=counts["failed"], refresh=False)

    interrupted = None
    try:
        _execute(engine, pending, payloads, on_outcome, signals)
    except KeyboardInterrupt as e:
        interrupted = getattr(e, "signum", signal.SIGINT)
    finally:   # bookkeeping: signals arriving now are recorded, not raised
        if bar is not None:
            bar.close()
        engine.close(interrupted=interrupted is not None or signals.received is not None)
        text, table, state = store.table(folder, entries)
        store.atomic_write_text(folder.results, text)
        store.reconcile_runs(folder, manifest, state, current=run["run"])
        run["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        manifest["status"] = store.status_summary(state, n)
        recorded = _write_final_manifest(folder, manifest, run, interrupted, signals)
    interrupted = recorded
    if interrupted:
        say(f"interrupted ({signal.Signals(interrupted).name}): {len(state['done'])} of {n} "
            "tasks done and saved; rerun the same command to resume")
        raise SweepInterrupted(interrupted, reported=not quiet)
    return SweepResult(out=folder.root, table=table, n_tasks=n, completed=run["completed"],
                       failed_now=run["failed"], done=sorted(state["done"]),
                       failed=state["failed"],
                       pending=state["pending"],
                       elapsed_s=0.0)


def _write_final_manifest(folder, manifest, run, interrupted, signals):
    """Write the manifest with the run's interruption (``interrupted``, else the signal
    received so far); a signal arriving during the write is recorded by writing it again.
    Returns the interruption recorded, which the sweep then honours: a signal after the last
    write, when every result is saved and the run complete, ends nothing."""
    while True:
        seen = interrupted or signals.received
        run["interrupted"] = signal.Signals(seen).name if seen else None
        store.atomic_write_text(folder.manifest, store.dumps_manifest(manifest))
        if (interrupted or signals.received) == seen:
            return seen


def _execute(engine, pending, payloads, on_outcome, signals):
    """Run the pending tasks, calling ``on_outcome(entry, outcome)`` as each finishes."""
    if engine.executor is None:
        for e in pending:
            with signals.interruptible():
                outcome = run_guarded(payloads[e["task"]])
            on_outcome(e, outcome)
        return
    for p in payloads.values():
        p["single_thread"] = True   # parallel over tasks, serial inside each
    _run_parallel(engine, by_size(pending), payloads, on_outcome, signals)


def estimated_cost(params) -> float:
    """A rough relative cost of a task from its parameters, for ordering only: basis size n
    (8 L K), times n^2 for an optimisation (dense eigen-solves), the number of samples for a
    search, and 10 for an FD evaluation; 1 when the parameters say nothing usable."""
    try:
        n = 8.0 * float(params.get("L", 1)) * float(params.get("K", 1))
        kind = params.get("kind")
        if kind == "optimize":
            return n**3
        if kind == "search":
            return n * float(params.get("n_samples", 1))
        return n * (10.0 if params.get("method") == "fd" else 1.0)
    except (TypeError, ValueError):
        return 1.0


def by_size(entries):
    """The entries largest estimated cost first (stable): workers that pull the next task when
    free then end together, instead of one finishing a large last task alone."""
    return sorted(entries, key=lambda e: -estimated_cost(e["params"]))


def payload(entry, spec, cache):
    """What a worker needs to run a task: parameters, seed, and the mode table of a control
    file (read here, once per file through ``cache``, so that workers need no access to the
    spec's folder)."""
    name = entry["params"].get("control")
    if isinstance(name, str) and name not in NAMED_CONTROLS and name not in cache:
        path = Path(name) if Path(name).is_absolute() else spec.base / name
        ctrl = load_control(path, _spec_error)
        cache[name] = {"basis": ctrl.basis.to_dict(), "coeffs": [float(c) for c in ctrl.coeffs]}
    return {"params": entry["params"], "seed": entry["seed"], "control": cache.get(name)}


def _spec_error(msg):
    raise SpecError(msg)


def _run_parallel(engine, pending, payloads, on_outcome, signals):
    todo = iter(pending)
    inflight = {}
    broken = 0

    def submit_next():
        nonlocal broken
        e = next(todo, None)
        if e is None:
            return False
        try:
            fut = engine.executor.submit(run_guarded, payloads[e["task"]])
        except cf.BrokenExecutor:   # workers gone (a process group's signal): e stays pending
            broken += 1
            return False
        inflight[fut] = e
        return True

    for _ in range(engine.max_inflight):
        if not submit_next():
            break
    try:
        while inflight:
            signals.check()
            finished, _ = cf.wait(list(inflight), timeout=0.2, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                e = inflight.pop(fut)
                try:
                    outcome = fut.result()
                except Exception as exc:  # noqa: BLE001 - worker lost, pool broken, ...
                    if isinstance(exc, cf.BrokenExecutor) and signals.received is not None:
                        continue   # workers ended by the same (process group's) signal
                    outcome = {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                               "traceback": "".join(traceback.format_exception(exc)),
                               "elapsed_s": None, "pid": None}
                    if isinstance(exc, cf.BrokenExecutor):
                        broken += 1
                on_outcome(e, outcome)
                if not broken:   # no new work for a broken executor: the rest stay pending
                    submit_next()
    finally:
        for fut in inflight:
            fut.cancel()


def _progress(total, initial, quiet):
    if quiet:
        return None
    return tqdm(total=total, initial=initial, unit="task", desc="sweep", mininterval=0.5,
                dynamic_ncols=True, file=sys.stderr)


def _log(bar, say, msg):
    if bar is not None:
        bar.write(msg, file=sys.stderr)
    else:
        say(msg)
