"""Provenance of written tables: code version, parameters and seeds beside every CSV."""
from __future__ import annotations

import json
import platform
import subprocess
import sys
import time
from pathlib import Path


def code_version() -> str:
    """``git describe`` of the source tree (with '-dirty' if modified), or the package version."""
    from gaitsearch import __version__

    root = Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=root,
                             capture_output=True, text=True, timeout=10)
        if out.returncode == 0 and out.stdout.strip():
            return f"{__version__}+g{out.stdout.strip()}"
    except (OSError, subprocess.SubprocessError):
        pass
    return __version__


def stamp(table, path, script, params=None, seeds=None):
    """Write ``table`` (a DataFrame) to ``path`` and a ``path.meta.json`` beside it recording
    the code version, the script, parameters, seeds and when it ran."""
    path = Path(path)
    table.to_csv(path, index=False)
    meta = {"table": path.name, "script": Path(script).name, "code_version": code_version(),
            "params": params or {}, "seeds": seeds, "python": sys.version.split()[0],
            "platform": platform.platform(), "written": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    path.with_suffix(".meta.json").write_text(json.dumps(meta, indent=1, default=str))
    return path
