"""Resumable, checkpointed sweeps over a grid of tasks, on one core, local processes or Dask.

A *spec* (a TOML file or the equivalent dict) names a grid of tasks; :func:`sweep` runs the
tasks not yet done in an output folder and writes each result the moment it finishes.  Killed
at any moment (SIGINT, SIGTERM, SIGHUP, ``kill -9``) and rerun with the same spec and folder, it
runs only the missing tasks, and the final table is byte-for-byte the table of an uninterrupted
run.  A signal stops it within seconds, after its bookkeeping (see :mod:`.driver`); a signal
ignored at start (``nohup``) stays ignored.

Spec format
-----------
::

    [sweep]                       # optional metadata
    name = "example"
    description = "free text"
    seed = 20240601               # root of the per-task numpy SeedSequence (default 0)

    [params]                      # scalars shared by every task (optional)
    kind = "evaluate"

    [grid]                        # lists are axes of a Cartesian product, last key fastest;
    control = ["travelling_wave", "standing_wave", "random"]  # scalars are fixed values
    lam = [0.0, 1.0, 100.0]

``[[grid]]`` (an array of tables) concatenates several such products, each with its own axes.
A task is ``params`` updated by one point of one grid block; a ``[params]`` key that does not
apply to a task's kind is left out of that task (so one ``[params]`` can serve several kinds),
while such a key in a grid block is an error.  The keys:

========================  ===============================================================
any kind                  ``kind`` ("evaluate", "optimize", "search"; required), ``lam``
                          (>= 0; required), the basis ``L``, ``K``, ``omega`` (default
                          4 pi^2), ``u_mean``, ``fields``, and ``seed`` (an integer >= 0 that
                          replaces the derived per-task seed)
``kind = "evaluate"``     ``control`` (required): "travelling_wave", "standing_wave" (the
                          closed-form protocols of :mod:`gaitsearch.limits`), "random" (normal
                          coefficients drawn from the task seed, scaled to amplitude 1),
                          or the path of a JSON/CSV mode table written by
                          :meth:`Control.save` (relative to the spec file); ``method``
                          ("spectral" or "fd"), ``tol`` (fd only)
``kind = "optimize"``     ``cost`` (default 0.5), ``amplitude`` (default 1.0), ``options``
                          (a table of extra keyword arguments of :func:`gaitsearch.optimize`)
``kind = "search"``       ``n_samples`` (required), ``strategy`` ("default" means the search's
                          best strategy, i.e. ``None``), ``keep`` (how many of the best gaits
                          to write as mode tables, default 1), ``options``
optimize and search       ``segment_p`` (an integer >= 3): the edge-resolving
                          :class:`~gaitsearch.weak.segment.basis.SegmentBasis` of that degree
                          with ``K`` and ``omega`` (``L``, ``fields``, ``u_mean`` refused),
                          ``segment_mesh`` (optional half-mesh, a string "0, 0.01, ..., 0.5");
                          its gait files are segment controls; ``phi`` and ``tau`` (optional,
                          tau default 0): coupled actuation, one drive for both controls
                          (:class:`gaitsearch.Coupling`; the ``coupling=`` of optimize and
                          search)
========================  ===============================================================

Output folder
-------------
``manifest.json``
    The plan, written once before any task runs and refreshed at the end of every run: the
    spec, the code version, every task's parameters and seed (with its SeedSequence spawn key),
    a record per run (code version, executor, tasks completed and failed, recounted from the
    task files at every run) and a status summary.  A lost manifest is rebuilt from the spec
    and the task files; ``gaitsearch sweep --check DIR`` (:func:`check`) says what a run
    would rerun.
``tasks/NNNNNN.json``
    One per finished task (parameters, seed, results, time taken, code version, the sha256 of
    its own content and of its gait files), written to a temporary file and moved into place
    with :func:`os.replace`: it is either absent or complete.  It is the commit point: a task
    is done if and only if its file is there, intact and its gait files match; an edited,
    damaged or wrongly shaped task file is reported by name and its task reruns.
``tasks/NNNNNN.failed.json`` and ``failures.jsonl``
    A failed task's marker (removed when a later run succeeds) and the append-only log of every
    failure with the task's parameters, seed, error and traceback.  Failed tasks are retried on
    the next run; they never stop the sweep.
``gaits/NNNNNN_R.json``, ``gaits/NNNNNN.csv``
    Mode tables of the best gaits (optimize, search) and the table a search returned.
``results.csv``
    One row per task in task order: ``task``, ``status`` (done, failed, pending), the
    parameters, ``seed``, the results and ``doubtful``: the messages of the
    :class:`~gaitsearch.diagnostics.DoubtfulResult` warnings the task raised (an error estimate
    large against its value, a tolerance not met, a value at the round-off floor), joined by
    `` | ``, empty for a sound result; each is also issued once as a warning naming the task
    when it finishes.  Rebuilt from ``tasks/`` at the end of every run, so it depends only on
    which tasks are done, not on the order, the workers or the interruptions.

Executors
---------
Serial by default; ``workers=N`` starts ``N`` local processes (forked on Linux, with
``NUMBA_NUM_THREADS=1`` and one BLAS thread in each, see :func:`init_worker`); any
:class:`concurrent.futures.Executor` runs the tasks as given; a Dask
:class:`distributed.Client` (or ``client.get_executor()``), or ``scheduler="tcp://host:8786"``,
runs them on a cluster.  With any executor each task caps Numba at one thread in the thread
that runs it (parallel over tasks, serial inside each).  Dask is imported only when asked for.
Only the driver touches the output folder, so workers need no shared file system.  Compiled
Numba kernels are loaded from the cache (:mod:`gaitsearch.kernel_cache`) by each worker rather
than recompiled.

Modules: :mod:`~gaitsearch.sweep.spec` (parsing and validation), :mod:`~gaitsearch.sweep.tasks`
(the task function), :mod:`~gaitsearch.sweep.store` (the output folder),
:mod:`~gaitsearch.sweep.executors` (where tasks run), :mod:`~gaitsearch.sweep.driver`
(:func:`sweep`, signals), :mod:`~gaitsearch.sweep.preview` (:func:`plan`, :func:`check`).
"""
from gaitsearch.sweep.driver import HANDLED_SIGNALS, Signals, SweepInterrupted, SweepResult, sweep
from gaitsearch.sweep.preview import check, plan
from gaitsearch.sweep.executors import (SCHEDULER_TIMEOUT, SINGLE_THREAD_ENV, Engine,
                                        SchedulerError, init_worker, probe_scheduler)
from gaitsearch.sweep.spec import (FORMAT, FORMAT_VERSION, KINDS, NAMED_CONTROLS, Spec,
                                   SpecError, SpecMismatchError, load_spec)
from gaitsearch.sweep.store import (StorageError, SweepBusyError, SweepFolderError,
                                    atomic_write_text, read_results)
from gaitsearch.sweep.tasks import (optimum_summary, plain_values, run_task, scalar_columns,
                                    search_controls)

__all__ = ["sweep", "plan", "check", "read_results", "load_spec", "Spec", "SweepResult",
           "SpecError", "SpecMismatchError", "SweepInterrupted", "SweepFolderError",
           "SweepBusyError", "StorageError", "SchedulerError", "Signals", "Engine",
           "init_worker", "probe_scheduler", "run_task", "search_controls", "scalar_columns",
           "plain_values", "optimum_summary", "atomic_write_text", "SINGLE_THREAD_ENV",
           "SCHEDULER_TIMEOUT", "HANDLED_SIGNALS", "FORMAT", "FORMAT_VERSION", "KINDS",
           "NAMED_CONTROLS"]

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
