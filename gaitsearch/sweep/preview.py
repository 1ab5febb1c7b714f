"""A sweep seen without running it: what a run would do (:func:`plan`) and the state of an
output folder (:func:`check`, the ``gaitsearch sweep --check`` command).  Neither writes to the
folder."""
from __future__ import annotations

import contextlib
import json

import pandas as pd

from gaitsearch.sweep import store
from gaitsearch.sweep.spec import load_spec


def plan(spec, out=None) -> dict:
    """What :func:`sweep` would do, without running anything or writing to ``out``.

    Returns
    -------
    dict
        ``tasks`` (DataFrame of task parameters and seeds), ``n_tasks``, and ``done`` (tasks
        already finished in ``out``; 0 for a new folder).  Raises :class:`SpecError` or
        :class:`SpecMismatchError` as :func:`sweep` would.
    """
    spec = load_spec(spec)
    entries = spec.entries()
    done = 0
    if out is not None:
        folder = store.Folder(out, len(entries))
        manifest, _ = store.open_manifest(folder, spec.identity(), {"tasks": entries})
        done = len(store.scan(folder, manifest["tasks"])["done"])
    table = pd.DataFrame([{"task": e["task"], **e["params"], "seed": e["seed"]} for e in entries])
    return {"tasks": table, "n_tasks": len(entries), "done": done}


def check(out, spec=None) -> dict:
    """Verify a sweep folder without changing it: what the next run would rerun, and why.

    Parameters
    ----------
    out : path
        The sweep folder.
    spec : path, dict or Spec, optional
        Needed only for a folder whose manifest is missing or unreadable (the next run
        rebuilds it from the spec and the task files).

    Returns
    -------
    dict
        ``n_tasks``, ``done`` (count), ``failed``, ``pending`` (task numbers),
        ``damaged`` ({task: "file: reason"}), ``rerun`` (failed and pending, sorted),
        ``results_stale`` (results.csv missing or not the table of the task files), ``note``.

    Raises
    ------
    SweepFolderError
        ``out`` is not a sweep folder, or its manifest is lost and no ``spec`` is given (the
        message gives the command that rebuilds it).
    """
    folder = store.Folder(out, 1)
    if not folder.root.is_dir():
        raise store.SweepFolderError(f"{str(folder.root)!r} is not a folder")
    note = None
    if spec is None:
        try:
            manifest = store.read_manifest(folder)
        except store.SweepFolderError as e:
            manifest, note = None, str(e)
        if manifest is None:
            raise store.SweepFolderError(
                f"{note or repr(str(folder.manifest)) + ' is missing'}; the next run rebuilds "
                "it from the spec and the task files: gaitsearch sweep "
                f"{_recorded_spec_file(folder)} --out {str(folder.root)!r}")
    else:
        spec = load_spec(spec)
        folder = store.Folder(out, len(spec))
        manifest, note = store.open_manifest(folder, spec.identity(), {"tasks": spec.entries()})
    entries = manifest["tasks"]
    folder = store.Folder(out, len(entries))
    text, _, state = store.table(folder, entries)
    try:
        stale = folder.results.read_text() != text
    except OSError:
        stale = True
    return {"n_tasks": len(entries), "done": len(state["done"]), "failed": state["failed"],
            "pending": state["pending"], "damaged": state["damaged"],
            "rerun": sorted(state["failed"] + state["pending"]), "results_stale": stale,
            "note": note}


def _recorded_spec_file(folder):
    """The spec file named in the folder's task files (``SPEC`` if none names one)."""
    for path in folder.task_files():
        with contextlib.suppress(OSError, ValueError, AttributeError):
            name = json.loads(path.read_text()).get("spec_file")
            if name:
                return repr(name)
    return "SPEC"
