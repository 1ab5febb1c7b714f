"""Provenance of written files, and where experiment scripts write them.

Every table is written with :func:`stamp`: the CSV and a ``.meta.json`` beside it recording the
exact commit (full hash), whether the source tree differed from it (``dirty``: tracked files
modified, the files being written excepted), the script, parameters, seeds and when it ran.

Experiment scripts write into :func:`output_dir`: the folder named by ``GAITSEARCH_OUTPUT``
(set by ``gaitsearch reproduce``), by default ``results/`` at the repository root, which git
ignores.  The committed ``data/`` is rewritten only on request
(``gaitsearch reproduce --full --write-data``).
"""
from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from gaitsearch._version import __version__

OUTPUT_ENV = "GAITSEARCH_OUTPUT"
#: the default output folder, relative to the repository root (listed in .gitignore)
DEFAULT_OUTPUT = "results"


def repository_root() -> Path:
    """The folder holding the ``gaitsearch`` package (the repository when run from source)."""
    return Path(__file__).resolve().parents[1]


def source_tree() -> Path | None:
    """The source checkout the package runs from (its ``pyproject.toml`` beside the package),
    or None for an installed package: only a checkout has a commit to record."""
    root = repository_root()
    return root if (root / "pyproject.toml").is_file() else None


def output_dir() -> Path:
    """The folder experiment scripts write their tables and figures to (not created here).

    ``$GAITSEARCH_OUTPUT`` if set, else ``results/`` at the repository root (or in the current
    folder when the package is installed outside a source tree).
    """
    value = os.environ.get(OUTPUT_ENV, "").strip()
    if value:
        return Path(value).expanduser().resolve()
    return (source_tree() or Path.cwd()) / DEFAULT_OUTPUT


def _git(*args, cwd):
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_state(ignore=()) -> dict | None:
    """``{"commit": full hash, "dirty": bool}`` of the source tree, or None for an installed
    package or a tree outside git.

    ``dirty`` is True when a tracked file differs from the commit, files under the paths of
    ``ignore`` excepted (the outputs being written; untracked files never count).
    """
    root = source_tree()
    if root is None:
        return None
    commit = _git("rev-parse", "HEAD", cwd=root)
    if not commit:
        return None
    excludes = []
    for p in ignore:
        try:
            rel = Path(p).resolve().relative_to(root)
        except ValueError:
            continue                                   # outside the tree: cannot be tracked
        excludes.append(f":(exclude){rel.as_posix()}")
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".", *excludes,
                  cwd=root)
    return {"commit": commit.strip(), "dirty": bool(status and status.strip())}


def code_version(ignore=None) -> str:
    """``VERSION+gHASH`` (12 hex digits of the commit, ``-dirty`` if the tree differs from it,
    the output folder excepted), or the bare package version outside a git checkout.

    ``ignore``: paths whose changes do not count (default: :func:`output_dir`).
    """
    return _version_text(git_state([output_dir()] if ignore is None else ignore))


def _version_text(state):
    if state is None:
        return __version__
    return f"{__version__}+g{state['commit'][:12]}" + ("-dirty" if state["dirty"] else "")


def provenance(ignore=None) -> dict:
    """The provenance fields shared by every written record: code version, commit, dirty,
    Python, platform and the time."""
    state = git_state([output_dir()] if ignore is None else ignore)
    return {"code_version": _version_text(state), "commit": (state or {}).get("commit"),
            "dirty": (state or {}).get("dirty"), "python": sys.version.split()[0],
            "platform": platform.platform(), "written": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def stamp(table, path, script, params=None, seeds=None):
    """Write ``table`` (a DataFrame) to ``path`` and a ``path.meta.json`` beside it recording
    the provenance (:func:`provenance`), the script, parameters and seeds."""
    path = Path(path)
    table.to_csv(path, index=False)
    meta = {"table": path.name, "script": Path(script).name, **provenance([path.parent]),
            "params": params or {}, "seeds": seeds}
    path.with_suffix(".meta.json").write_text(json.dumps(meta, indent=1, default=str))
    return path
