"""The Numba cache policy (gaitsearch.kernel_cache): a damaged cache is reported once, cleared
and recompiled; an unwritable cache location falls back with one warning, never an import
failure.  Each case runs in a fresh interpreter with its own NUMBA_CACHE_DIR, on a one-line
kernel (the policy is the decorator's, the same for every kernel of the package)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import gaitsearch
from gaitsearch.full_model import kernels as fm_kernels
from gaitsearch import kernel_cache
from gaitsearch.weak.fd import kernels as fd_kernels

from gaitsearch.weak.fd import rows as fd_rows
ROOT = Path(gaitsearch.__file__).resolve().parents[1]
KERNEL = '''
from gaitsearch.kernel_cache import njit

@njit(nogil=True)
def twice(x):
    return 2.0 * x
'''
CALL = "import kern; print(kern.twice(1.5))"


def _run(code, env, cwd):
    path = os.pathsep.join([str(cwd), env.get("ROOT", str(ROOT))])
    full = {**os.environ, **env, "PYTHONPATH": path}
    full.pop("ROOT", None)
    return subprocess.run([sys.executable, "-c", code], env=full, cwd=cwd, capture_output=True,
                          text=True, stdin=subprocess.DEVNULL, timeout=120)


def _cache_files(cache):
    return sorted(p for p in cache.rglob("*") if p.suffix in (".nbi", ".nbc"))


def test_every_kernel_of_the_package_uses_the_guarded_cache():
    kernels = [v for m in (fd_kernels, fd_rows, fm_kernels) for v in vars(m).values()
               if hasattr(v, "py_func") and v.__module__ == m.__name__]
    assert len(kernels) >= 15
    assert all(isinstance(k._cache, kernel_cache.GuardedCache) for k in kernels)


#: one kernel per kind of damage (each kernel has its own index and data file)
DAMAGE = {"garbage_index": (".nbi", b"garbage"), "truncated_index": (".nbi", 9),
          "garbage_data": (".nbc", b"\x80\x04garbage"), "empty_data": (".nbc", b"")}
KERNELS = "from gaitsearch.kernel_cache import njit\n" + "".join(
    f"\n@njit()\ndef {name}(x):\n    return {i + 2}.0 * x\n" for i, name in enumerate(DAMAGE))
CALL_ALL = "import kerns; print(*(getattr(kerns, n)(1.5) for n in %r))" % list(DAMAGE)


def test_damaged_cache_is_reported_once_cleared_and_recompiled(tmp_path):
    (tmp_path / "kerns.py").write_text(KERNELS)
    cache = tmp_path / "cache"
    env = {"NUMBA_CACHE_DIR": str(cache)}
    expected = [str((i + 2) * 1.5) for i in range(len(DAMAGE))]
    first = _run(CALL_ALL, env, tmp_path)
    assert first.returncode == 0 and first.stdout.split() == expected, first.stderr
    for name, (suffix, damage) in DAMAGE.items():
        (path,) = [p for p in _cache_files(cache) if p.name.startswith(f"kerns.{name}-")
                   and p.suffix == suffix]
        path.write_bytes(path.read_bytes()[:damage] if isinstance(damage, int) else damage)
    folder = _cache_files(cache)[0].parent
    second = _run(CALL_ALL, env, tmp_path)
    assert second.returncode == 0 and second.stdout.split() == expected, second.stderr
    assert second.stderr.count("KernelCacheWarning") == 1            # once, naming the folder
    assert f"the Numba cache in {str(folder)!r} is damaged" in second.stderr
    third = _run(CALL_ALL, env, tmp_path)             # repaired: silent, loaded from the cache
    assert third.returncode == 0 and third.stdout.split() == expected and not third.stderr
    assert len(_cache_files(cache)) == 2 * len(DAMAGE)


def test_unwritable_cache_locations_fall_back_with_one_warning(tmp_path):
    """Read-only package folder, unwritable NUMBA_CACHE_DIR and HOME: as root no folder is
    read-only, so each location is made impossible instead (a file where a folder must be)."""
    package = tmp_path / "ro"
    shutil.copytree(ROOT / "gaitsearch", package / "gaitsearch",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (package / "kern.py").write_text(KERNEL)
    for folder in [package, *(p for p in package.rglob("*") if p.is_dir())]:
        (folder / "__pycache__").write_text("")        # no in-tree cache
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {"NUMBA_CACHE_DIR": str(blocker / "cache"), "HOME": str(blocker / "home"),
           "XDG_CACHE_HOME": str(blocker / "xdg"), "TMPDIR": str(tmp), "ROOT": str(package)}
    code = ("import gaitsearch, numba, os; " + CALL
            + "; print(numba.config.CACHE_DIR == os.environ['NUMBA_CACHE_DIR'])")
    res = _run(code, env, package)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["3.0", "True"]
    assert res.stderr.count("KernelCacheWarning") == 1 and "no writable Numba cache" in res.stderr
    fallback = tmp / f"gaitsearch-numba-cache-{os.getuid()}"
    assert str(fallback) in res.stderr and _cache_files(fallback)    # cached there
