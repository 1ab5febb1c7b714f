"""The Numba cache policy (gaitsearch.kernel_cache): every kernel of the package goes through it;
the cache is shared by every checkout of the same sources on a machine and keyed on the sources a
kernel imports; a damaged cache is reported once, cleared and recompiled with identical results;
an unwritable cache location falls back with one warning, never an import failure.  Each case
runs in a fresh interpreter with its own cache folder."""
from __future__ import annotations

import importlib
import os
import pkgutil
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import pytest

import gaitsearch
from gaitsearch import kernel_cache

ROOT = Path(gaitsearch.__file__).resolve().parents[1]
PACKAGE = ROOT / "gaitsearch"


def _run(code, env, cwd, root=ROOT):
    full = {k: v for k, v in os.environ.items()
            if k not in ("NUMBA_CACHE_DIR", kernel_cache.CACHE_ENV)}
    full.update(env, PYTHONPATH=os.pathsep.join([str(cwd), str(root)]))
    return subprocess.run([sys.executable, "-c", code], env=full, cwd=cwd, capture_output=True,
                          text=True, stdin=subprocess.DEVNULL, timeout=300)


def _cache_files(cache):
    return sorted(p for p in Path(cache).rglob("*") if p.suffix in (".nbi", ".nbc"))


# ---------------------------------------------------------------------------------------------
# every kernel of the package
def _package_modules():
    names = [m.name for m in pkgutil.walk_packages([str(PACKAGE)], "gaitsearch.")
             if not m.name.endswith("__main__")]
    return [importlib.import_module(n) for n in names]


def test_every_kernel_of_the_package_uses_the_guarded_cache():
    """Import every module of the package (the generated _quad8 included) and check each Numba
    dispatcher found in them."""
    modules = _package_modules()
    kernels = {id(v): (m.__name__, name, v) for m in modules for name, v in vars(m).items()
               if isinstance(v, numba.core.dispatcher.Dispatcher)}
    assert len(kernels) >= 75
    unguarded = [f"{m}.{n}" for m, n, k in kernels.values()
                 if not isinstance(k._cache, kernel_cache.GuardedCache)]
    assert unguarded == []
    defined = {k.py_func.__module__ for _, _, k in kernels.values()}
    assert {"gaitsearch.linalg._quad8", "gaitsearch.linalg.quad_kernels",
            "gaitsearch.weak.spectral.perf_kernel", "gaitsearch.full_model.galerkin"} <= defined


#: any way of compiling with Numba other than gaitsearch.kernel_cache.njit
DIRECT = re.compile(r"\b(nb|numba)\.(njit|jit|vectorize|guvectorize|cfunc|jitclass|stencil)\b"
                    r"|from numba import|cache=True|^\s*@(njit|jit)\b", re.M)


def test_no_module_compiles_around_the_guarded_cache():
    """Kernels made inside functions, or a decorator imported from numba, escape the walk above:
    no source of the package (the generator's template included) names numba's decorators."""
    offenders = [str(p.relative_to(ROOT)) for p in sorted(PACKAGE.rglob("*.py"))
                 if p.name != "kernel_cache.py"
                 and DIRECT.search(re.sub(r"@njit\(", "@K(", p.read_text()))]
    assert offenders == []
    from gaitsearch.linalg import quad_unrolled_source
    assert "@njit(" in quad_unrolled_source.source()
    assert not DIRECT.search(quad_unrolled_source.source().replace("@njit(", "@K("))


# ---------------------------------------------------------------------------------------------
# one cache per machine, keyed on the sources
PROBE = '''
from gaitsearch.kernel_cache import njit
from gaitsearch.linalg.quad_kernels import TILE


@njit()
def probe(x):
    return x * TILE
'''
PROBE_CALL = ("from gaitsearch import _probe; print(_probe.probe(2.0), "
              "sum(_probe.probe.stats.cache_hits.values()), "
              "sum(_probe.probe.stats.cache_misses.values()))")
REAL_CALL = ("import gaitsearch as gs; from gaitsearch.limits import travelling_wave; "
             "from gaitsearch.weak.fd import modal_kernels as M; "
             "print(repr(gs.evaluate(travelling_wave(), 10.0).P2), "
             "sum(M.spectral_single.stats.cache_hits.values()), "
             "sum(M.spectral_single.stats.cache_misses.values()))")


def _clone(where):
    shutil.copytree(PACKAGE, where / "gaitsearch", ignore=shutil.ignore_patterns("__pycache__"))
    (where / "gaitsearch" / "_probe.py").write_text(PROBE)
    return where


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """A cache filled by a spectral evaluation of this checkout (it compiles), and its output."""
    where = tmp_path_factory.mktemp("warm")
    env = {kernel_cache.CACHE_ENV: str(where / "cache")}
    res = _run(REAL_CALL, env, where)
    assert res.returncode == 0, res.stderr
    p2, hits, misses = res.stdout.split()
    assert (hits, misses) == ("0", "1") and "note: compiling" in res.stderr
    return where / "cache", p2


def test_a_second_checkout_loads_the_kernels_of_the_first(tmp_path, warm):
    """Copies of the package in other folders share the cache folder of this checkout: they
    compile nothing.  An edit of a file a kernel imports compiles that kernel again (and keeps
    the other version); an edit of a file it does not import compiles nothing."""
    cache, p2 = warm
    shutil.copytree(cache, tmp_path / "cache")
    env = {kernel_cache.CACHE_ENV: str(tmp_path / "cache")}
    a, b = _clone(tmp_path / "a"), _clone(tmp_path / "b")
    first = _run(f"{REAL_CALL}; {PROBE_CALL}", env, tmp_path, root=a)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split()[:3] == [p2, "1", "0"]                 # loaded, not compiled
    value = first.stdout.split()[3]
    assert first.stdout.split()[4:] == ["0", "1"]                     # the probe is new
    second = _run(f"{REAL_CALL}; {PROBE_CALL}", env, tmp_path, root=b)
    assert second.returncode == 0, second.stderr
    assert second.stdout.split() == [p2, "1", "0", value, "1", "0"]
    assert "note: compiling" not in second.stderr
    with open(b / "gaitsearch" / "plots.py", "a") as f:          # not imported by the probe
        f.write("\n# an edit\n")
    assert _run(PROBE_CALL, env, tmp_path, root=b).stdout.split() == [value, "1", "0"]
    with open(b / "gaitsearch" / "linalg" / "quad_kernels.py", "a") as f:   # imported
        f.write("\n# an edit\n")
    assert _run(PROBE_CALL, env, tmp_path, root=b).stdout.split() == [value, "0", "1"]
    assert _run(PROBE_CALL, env, tmp_path, root=a).stdout.split() == [value, "1", "0"]
    folders = sorted(p.name.rsplit("-", 1)[0] for p in (tmp_path / "cache").glob("kernels/*/*"))
    assert folders.count("gaitsearch._probe") == 2


def test_the_cache_location(tmp_path, monkeypatch):
    for name in (kernel_cache.CACHE_ENV, "NUMBA_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert kernel_cache.cache_root() == tmp_path / "home" / ".cache" / "gaitsearch"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert kernel_cache.cache_root() == tmp_path / "xdg" / "gaitsearch"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    assert kernel_cache.cache_root() == tmp_path / "numba"
    monkeypatch.setenv(kernel_cache.CACHE_ENV, str(tmp_path / "own"))
    assert kernel_cache.cache_root() == tmp_path / "own"
    machine = kernel_cache.machine_folder()
    assert machine.parent == tmp_path / "own" / "kernels"
    assert f"numba{numba.__version__}" in machine.name and ROOT not in machine.parents


def test_old_versions_are_pruned(tmp_path):
    machine = tmp_path / "m"
    for i in range(kernel_cache.KEEP_VERSIONS + 3):
        folder = machine / f"gaitsearch.x-{i:016x}"
        folder.mkdir(parents=True)
        (folder / "k.nbi").write_text("")
        os.utime(folder, (1000 + i, 1000 + i))
    (machine / "gaitsearch.x.y-0000000000000000").mkdir()     # another module: kept
    kernel_cache._prune(machine / f"gaitsearch.x-{3:016x}")
    kept = sorted(p.name for p in machine.iterdir())
    assert kept == sorted([f"gaitsearch.x-{i:016x}" for i in range(3, kernel_cache.KEEP_VERSIONS + 3)]
                          + ["gaitsearch.x.y-0000000000000000"])


def test_sources_digest_follows_imports(tmp_path):
    """The digest of a kernel module covers the modules it imports, transitively: fd.rows
    imports fd.kernels, which imports functionals."""
    files = set()
    todo = [PACKAGE / "weak" / "fd" / "rows.py"]
    while todo:
        p = todo.pop()
        if p not in files:
            files.add(p)
            todo += kernel_cache._imports(p)
    rel = {p.relative_to(PACKAGE).as_posix() for p in files}
    assert {"weak/fd/rows.py", "weak/fd/kernels.py", "weak/functionals.py"} <= rel
    assert "kernel_cache.py" not in rel


# ---------------------------------------------------------------------------------------------
# damage
#: one kernel per kind of damage (each kernel has its own index and data file)
DAMAGE = {"garbage_index": (".nbi", b"garbage"), "truncated_index": (".nbi", 9),
          "garbage_data": (".nbc", b"\x80\x04garbage"), "empty_data": (".nbc", b""),
          "truncated_data": (".nbc", -7), "flipped_data": (".nbc", "flip")}
KERNELS = "from gaitsearch.kernel_cache import njit\n" + "".join(
    f"\n@njit()\ndef {name}(x):\n    return {i + 2}.0 * x\n" for i, name in enumerate(DAMAGE))
CALL_ALL = "import kerns; print(*(getattr(kerns, n)(1.5) for n in %r))" % list(DAMAGE)


def _damage(path, damage):
    data = path.read_bytes()
    if damage == "flip":                     # one bit in the middle of the compiled code
        i = len(data) // 2
        data = data[:i] + bytes([data[i] ^ 0x10]) + data[i + 1:]
    elif isinstance(damage, int):
        data = data[:damage]
    else:
        data = damage
    path.write_bytes(data)


def test_damaged_cache_is_reported_once_cleared_and_recompiled(tmp_path):
    (tmp_path / "kerns.py").write_text(KERNELS)
    cache = tmp_path / "cache"
    env = {kernel_cache.CACHE_ENV: str(cache)}
    expected = [str((i + 2) * 1.5) for i in range(len(DAMAGE))]
    first = _run(CALL_ALL, env, tmp_path)
    assert first.returncode == 0 and first.stdout.split() == expected, first.stderr
    for name, (suffix, damage) in DAMAGE.items():
        (path,) = [p for p in _cache_files(cache) if p.name.startswith(f"kerns.{name}-")
                   and p.suffix == suffix]
        _damage(path, damage)
    machine = _cache_files(cache)[0].parent.parent
    second = _run(CALL_ALL, env, tmp_path)
    assert second.returncode == 0 and second.stdout.split() == expected, second.stderr
    assert second.stderr.count("KernelCacheWarning") == 1            # once, naming the folder
    assert f"the Numba cache in {str(machine)!r} is damaged" in second.stderr
    third = _run(CALL_ALL, env, tmp_path)             # repaired: silent, loaded from the cache
    assert third.returncode == 0 and third.stdout.split() == expected and not third.stderr
    assert len(_cache_files(cache)) == 2 * len(DAMAGE)


def test_damage_to_every_file_of_a_real_computation_repairs_bit_identically(tmp_path, warm):
    """Every cache file of a spectral evaluation damaged at once (garbage, truncated, one bit
    flipped, in turn): one warning, the same digits as the undamaged cache, then silence."""
    cache, p2 = warm
    shutil.copytree(cache, tmp_path / "cache")
    env = {kernel_cache.CACHE_ENV: str(tmp_path / "cache")}
    files = _cache_files(tmp_path / "cache")
    assert len(files) >= 10
    kinds = [b"\x80\x04garbage", 20, "flip", b""]
    for i, path in enumerate(files):
        _damage(path, kinds[i % len(kinds)])
    second = _run(REAL_CALL, env, tmp_path)
    assert second.returncode == 0, second.stderr
    assert second.stdout.split() == [p2, "0", "1"]                   # compiled again
    assert second.stderr.count("KernelCacheWarning") == 1 and "is damaged" in second.stderr
    third = _run(REAL_CALL, env, tmp_path)
    assert third.stdout.split() == [p2, "1", "0"] and "KernelCacheWarning" not in third.stderr


BROKEN_NUMBA = """
import numba, pathlib, sys
from numba.core import caching
import kerns
from gaitsearch import kernel_cache

def broken(self, sig, target_context):          # what a half-initialised Numba raises
    raise AttributeError("module 'numba' has no attribute 'core'")

caching.Cache.load_overload = broken
try:
    kerns.{name}(1.5)
except kernel_cache.NumbaStateError as e:
    print("NumbaStateError:", e)
"""


def test_intact_files_that_numba_fails_to_load_are_kept(tmp_path):
    """Numba broken in a process (a signal during its first compile) fails to load a kernel
    whose cache files pass their checksums: that is no damage of the cache, so its files stay
    (byte for byte) and the error says to restart Python; only files that fail their checksum
    are deleted."""
    (tmp_path / "kerns.py").write_text(KERNELS)
    cache = tmp_path / "cache"
    env = {kernel_cache.CACHE_ENV: str(cache)}
    assert _run(CALL_ALL, env, tmp_path).returncode == 0
    name, other = list(DAMAGE)[:2]
    files = {p: p.read_bytes() for p in _cache_files(cache)}
    res = _run(BROKEN_NUMBA.format(name=name), env, tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("NumbaStateError: loading the compiled kernel kerns." + name)
    assert "restart Python" in res.stdout and "pass their checksums" in res.stdout
    assert "KernelCacheWarning" not in res.stderr
    assert {p: p.read_bytes() for p in _cache_files(cache)} == files
    # one damaged data file: the same failure now deletes that file only
    (data,) = [p for p in files if p.name.startswith(f"kerns.{other}-") and p.suffix == ".nbc"]
    _damage(data, b"\x80\x04garbage")
    res = _run(BROKEN_NUMBA.format(name=other), env, tmp_path)
    assert res.returncode == 0 and "NumbaStateError" not in res.stdout, res.stdout
    assert res.stderr.count("KernelCacheWarning") == 1 and "is damaged" in res.stderr
    left = {p: p.read_bytes() for p in _cache_files(cache)}     # compiled and saved again
    assert left.keys() == files.keys() and left[data] != b"\x80\x04garbage"
    assert all(left[p] == files[p] for p in files if not p.name.startswith(f"kerns.{other}-"))
    again = _run(CALL_ALL, env, tmp_path)
    assert again.returncode == 0 and not again.stderr, again.stderr


# ---------------------------------------------------------------------------------------------
# unwritable locations
KERNEL = '''
from gaitsearch.kernel_cache import njit

@njit(nogil=True)
def twice(x):
    return 2.0 * x
'''


def test_unwritable_cache_locations_fall_back_with_one_warning(tmp_path):
    """An impossible cache root (a file where a folder must be: as root no folder is
    read-only): one warning, kernels cached in the private temporary folder, which the
    environment names for worker processes."""
    (tmp_path / "kern.py").write_text(KERNEL)
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {kernel_cache.CACHE_ENV: str(blocker / "cache"), "TMPDIR": str(tmp)}
    code = ("import os, kern; print(kern.twice(1.5)); "
            f"print(os.environ[{kernel_cache.CACHE_ENV!r}])")
    res = _run(code, env, tmp_path)
    assert res.returncode == 0, res.stderr
    fallback = tmp / f"gaitsearch-numba-cache-{os.getuid()}"
    assert res.stdout.split() == ["3.0", str(fallback)]
    assert res.stderr.count("KernelCacheWarning") == 1 and "is not writable" in res.stderr
    assert str(fallback) in res.stderr and _cache_files(fallback)    # cached there
