"""The on-disk cache of compiled Numba kernels: one per machine, keyed on the kernels' sources and
the CPU, made to survive damage and unwritable places.

Every compiled kernel of the package is declared with :func:`njit` (``numba.njit`` plus this
policy; a test walks the package to hold that):

- **Compiled once per machine.**  The cache lives outside the working tree, in
  :func:`cache_root` (``GAITSEARCH_CACHE_DIR``, else ``NUMBA_CACHE_DIR``, else
  ``$XDG_CACHE_HOME/gaitsearch`` or ``~/.cache/gaitsearch``), in a folder per machine kind
  (:func:`machine_folder`: the CPU name, Python and Numba versions and a digest of the CPU's
  features) and, inside it, a folder per module and version of its sources
  (``MODULE-DIGEST``).  The digest covers the kernel's module and every module of the package
  it imports, transitively (:func:`sources_digest`): Numba compiles the jitted functions and
  the global constants of those into the kernel.  A second clone, a second virtual
  environment or a reinstall of the same sources on the same machine loads the kernels
  instead of compiling them; an edited source compiles its own kernels again and leaves the
  other versions in place (the :data:`KEEP_VERSIONS` newest per module are kept).
- **A damaged cache repairs itself.**  Every index (``.nbi``) and data (``.nbc``) file carries
  the sha256 of its content, checked before it is unpickled: a truncated, garbage or
  bit-flipped file is reported once per process (a
  :class:`KernelCacheWarning` naming the machine folder), the affected kernel's files that
  fail their checksum are deleted, and the kernel is compiled again (and cached afresh), with
  results identical to those of an undamaged cache.  A failure to load files that pass their
  checksums is no damage of the cache but of Numba in this process (a signal during its very
  first compile, in a long-lived interpreter, can leave it half-initialised): the files are
  kept and :class:`NumbaStateError` says to restart Python.  A cache that cannot be written
  (disk full) only warns.
- **An unwritable cache location is not an import failure.**  When :func:`cache_root` cannot
  be written, the cache moves to a private temporary folder
  (``$TMPDIR/gaitsearch-numba-cache-UID``, shared by later runs; ``GAITSEARCH_CACHE_DIR`` is
  set to it, so worker processes share it too), with one warning; if even that fails, kernels
  are compiled without a cache.
- **A one-line note before a first compile.**  :func:`note_first_compile`, called at each
  entry point, logs one line (logger ``gaitsearch``, level WARNING so that it shows without any
  logging set-up) when a kernel it names is neither loaded in this process nor found in the
  cache (compiling takes several seconds); otherwise it is silent.

Nothing is done at import: a kernel's cache is set up at its first call.
"""
from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import logging
import os
import pickle
import sys
import tempfile
import warnings
from pathlib import Path

import numba
from numba.core import caching

from gaitsearch.diagnostics import GaitsearchWarning

CACHE_ENV = "GAITSEARCH_CACHE_DIR"
KEEP_VERSIONS = 8
"""Versions of a module's kernels kept in a machine folder (the newest by use)."""

_PACKAGE = Path(__file__).resolve().parent            # the gaitsearch folder
_TOP = __name__.split(".")[0]
_MAGIC = b"gaitsearch-sha256:"
_reported = set()   # events already reported in this process


class KernelCacheWarning(GaitsearchWarning, RuntimeWarning):
    """The Numba cache was damaged (and repaired), or could not be used."""


def _warn_once(key, message):
    if key not in _reported:
        _reported.add(key)
        warnings.warn_explicit(message, KernelCacheWarning, __file__, 0, module=__name__)


# ---------------------------------------------------------------------------------------------
# where: the root, the machine folder, the module folder
def cache_root() -> Path:
    """The folder of the compiled kernels of every checkout and environment of this user."""
    for name in (CACHE_ENV, "NUMBA_CACHE_DIR"):
        if os.environ.get(name, "").strip():
            return Path(os.environ[name].strip()).expanduser()
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or "~/.cache"
    return Path(base).expanduser() / "gaitsearch"


@functools.lru_cache(maxsize=None)
def _machine_key() -> str:
    from numba.core.registry import cpu_target
    triple, cpu, features = cpu_target.target_context.codegen().magic_tuple()
    digest = hashlib.sha256(f"{triple} {cpu} {features}".encode()).hexdigest()[:12]
    py = f"py{sys.version_info[0]}{sys.version_info[1]}{getattr(sys, 'abiflags', '')}"
    return f"{cpu}-{py}-numba{numba.__version__}-{digest}"


def machine_folder() -> Path:
    """:func:`cache_root` / ``kernels`` / the machine kind: CPU name, Python and Numba
    versions, digest of the target triple and CPU features (Numba's key of compiled code)."""
    return cache_root() / "kernels" / _machine_key()


def _module_file(name: str) -> Path | None:
    """The source file of the package module ``name`` (dotted), None if there is none."""
    parts = name.split(".")
    if parts[0] != _TOP:
        return None
    base = _PACKAGE.joinpath(*parts[1:])
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _package_of(path: Path) -> str | None:
    """The dotted package that holds ``path`` (a file of this package), for relative imports."""
    try:
        rel = path.resolve().relative_to(_PACKAGE)
    except ValueError:
        return None
    return ".".join((_TOP, *rel.parent.parts))


@functools.lru_cache(maxsize=None)
def _imports(path: Path) -> tuple:
    """The files of the package modules that ``path`` imports (anywhere in it)."""
    try:
        tree = ast.parse(path.read_bytes())
    except (OSError, SyntaxError, ValueError):
        return ()
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [_module_file(a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = _package_of(path)
                if package is None:
                    continue
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(p for p in (*parent, base) if p)
            subs = [_module_file(f"{base}.{a.name}") for a in node.names]
            found += subs
            if not all(subs):            # a name that is not a submodule: the module itself
                found.append(_module_file(base))
    own = Path(__file__).resolve()
    return tuple(sorted({p.resolve() for p in found if p is not None} - {own}))


def sources_digest(path) -> str:
    """sha256 of the file ``path`` and of every package module it imports, transitively
    (this module excepted: the cache policy is not compiled into any kernel)."""
    seen, todo = set(), [Path(path).resolve()]
    while todo:
        p = todo.pop()
        if p not in seen:
            seen.add(p)
            todo += _imports(p)
    h = hashlib.sha256()
    for p in sorted(seen):
        rel = p.relative_to(_PACKAGE) if p.is_relative_to(_PACKAGE) else Path(p.name)
        h.update(rel.as_posix().encode() + b"\0" + hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()


def _prune(folder: Path) -> None:
    """Delete the oldest versions of ``folder``'s module beyond :data:`KEEP_VERSIONS`."""
    module = folder.name.rsplit("-", 1)[0]
    with contextlib.suppress(OSError):
        versions = sorted((p for p in folder.parent.glob(f"{module}-*")
                           if p.is_dir() and p.name.rsplit("-", 1)[0] == module),
                          key=lambda p: p.stat().st_mtime, reverse=True)
        for old in versions[KEEP_VERSIONS:]:
            for f in old.iterdir():
                with contextlib.suppress(OSError):
                    f.unlink()
            with contextlib.suppress(OSError):
                old.rmdir()


# ---------------------------------------------------------------------------------------------
# Numba's cache machinery with this location and checksummed files
class _Locator(caching._CacheLocator):
    """The module folder of :func:`machine_folder`; the source stamp is the folder's digest."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._stamp = sources_digest(py_file)
        module = getattr(py_func, "__module__", None) or Path(py_file).stem
        self._cache_path = str(machine_folder() / f"{module}-{self._stamp[:16]}")

    def ensure_cache_path(self):
        new = not os.path.isdir(self._cache_path)
        super().ensure_cache_path()
        if new:
            _prune(Path(self._cache_path))

    def get_cache_path(self):
        return self._cache_path

    def get_source_stamp(self):
        return self._stamp

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        if not os.path.isfile(py_file):
            return None
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self


class NumbaStateError(RuntimeError):
    """Loading a kernel whose cache files are intact failed: Numba itself is broken in this
    process (a signal during its first compile can leave it so); only a new process helps."""


class DamagedCacheFile(Exception):
    """A cache file whose checksum does not match its content."""


class _CheckedFile(caching.IndexDataCacheFile):
    """Numba's index and data files, each with the sha256 of its pickled content."""

    def _dump(self, obj):
        payload = super()._dump(obj)
        return _MAGIC + hashlib.sha256(payload).digest() + payload

    def _verified(self, data, path):
        n = len(_MAGIC)
        if data[:n] != _MAGIC or hashlib.sha256(data[n + 32:]).digest() != data[n:n + 32]:
            raise DamagedCacheFile(f"{os.path.basename(path)} fails its checksum")
        return data[n + 32:]

    def _load_index(self):
        try:
            with open(self._index_path, "rb") as f:
                version = pickle.load(f)
                data = f.read()
        except FileNotFoundError:
            return {}
        if version != self._version:
            return {}
        stamp, overloads = pickle.loads(self._verified(data, self._index_path))
        return overloads if stamp == self._source_stamp else {}

    def _load_data(self, name):
        path = self._data_path(name)
        with open(path, "rb") as f:
            data = f.read()
        return pickle.loads(self._verified(data, path))

    def damaged(self, paths):
        """Those of ``paths`` (this kernel's index and data files) that fail their checksum:
        unreadable, truncated, garbled, or an index whose version header does not unpickle."""
        bad = []
        for path in paths:
            try:
                with open(path, "rb") as f:
                    if str(path).endswith(".nbi"):
                        pickle.load(f)               # Numba's version, outside the checksum
                    self._verified(f.read(), path)
            except FileNotFoundError:
                continue
            except Exception:  # noqa: BLE001 - whatever a damaged header does to unpickling
                bad.append(path)
        return bad


class _Impl(caching.CompileResultCacheImpl):
    _locator_classes = [_Locator]


class _MachineCache(caching.FunctionCache):
    """Numba's function cache in :func:`machine_folder`, with checksummed files."""

    _impl_class = _Impl

    def __init__(self, py_func):
        super().__init__(py_func)
        old = self._cache_file
        self._cache_file = _CheckedFile(old._cache_path, self._impl.filename_base,
                                        old._source_stamp)


def _make_cache(py_func):
    """The machine cache of ``py_func``; the temporary folder if the root is not writable
    (one warning); Numba's null cache if neither is."""
    try:
        return _MachineCache(py_func)
    except RuntimeError as e:           # "cannot cache function ...: no locator available"
        if "locator" not in str(e):
            raise
        if _fallback_cache_dir(e) is not None:
            with contextlib.suppress(RuntimeError):
                return _MachineCache(py_func)
        return caching.NullCache()


class GuardedCache:
    """A Numba function cache whose load and save failures repair or skip; it raises only
    :class:`NumbaStateError` (intact files that Numba fails to load).

    Made at the kernel's first compile (nothing is read at import); every other attribute is
    the wrapped cache's."""

    def __init__(self, py_func):
        self._py_func = py_func
        self._cache = None

    @property
    def _wrapped(self):
        if self._cache is None:
            self._cache = _make_cache(self._py_func)
        return self._cache

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self._wrapped, name)

    def files(self):
        """This kernel's index and data files in its cache folder."""
        folder = Path(self._wrapped._cache_path)
        base = self._wrapped._cache_file._index_name[: -len(".nbi")]
        return [p for p in folder.glob(f"{base}.*") if p.suffix in (".nbi", ".nbc")]

    def load_overload(self, sig, target_context):
        try:
            return self._wrapped.load_overload(sig, target_context)
        except Exception as e:  # noqa: BLE001 - whatever a damaged file does to unpickling
            name = f"{self._py_func.__module__}.{self._py_func.__qualname__}"
            checked = getattr(self._wrapped, "_cache_file", None)
            files = self.files()
            damaged = checked.damaged(files) if isinstance(checked, _CheckedFile) else files
            if files and not damaged:
                raise NumbaStateError(
                    f"loading the compiled kernel {name} failed ({type(e).__name__}: {e}) "
                    f"although its cache files in {str(machine_folder())!r} pass their "
                    "checksums: Numba is broken in this process (a signal during its first "
                    "compile leaves it so); restart Python (the cache is intact)") from e
            _warn_once(("damaged",),
                       f"the Numba cache in {str(machine_folder())!r} is damaged "
                       f"({type(e).__name__} while loading {name}): clearing the damaged "
                       "kernels' files there and compiling them again")
            for path in damaged:
                with contextlib.suppress(OSError):
                    path.unlink()
            return None   # Numba compiles, then saves a fresh entry

    def save_overload(self, sig, data):
        try:
            self._wrapped.save_overload(sig, data)
        except Exception as e:  # noqa: BLE001 - a cache that cannot be written is only slower
            folder = getattr(self._wrapped, "_cache_path", "")
            _warn_once(("unsaved",),
                       f"cannot write the Numba cache in {folder!r} ({type(e).__name__}: {e}): "
                       "kernels are compiled but not cached")


def _fallback_cache_dir(error):
    """Move the cache to a temporary folder (once per process); None if that fails too."""
    if ("fallback",) in _reported:
        return os.environ.get(CACHE_ENV) or None
    root = cache_root()
    folder = _temporary_cache_dir()
    _warn_once(("fallback",),
               f"the Numba cache folder {str(root)!r} is not writable ({error}); "
               + (f"caching compiled kernels in the temporary folder {folder!r}" if folder
                  else "compiling kernels without a cache"))
    if folder:
        os.environ[CACHE_ENV] = folder   # this process and the workers it starts
    return folder


def _temporary_cache_dir():
    """``$TMPDIR/gaitsearch-numba-cache-UID`` (shared by this user's later runs) if it is this
    user's own folder and private, else a fresh temporary folder; None if neither can be made."""
    shared = Path(tempfile.gettempdir()) / f"gaitsearch-numba-cache-{os.getuid()}"
    with contextlib.suppress(OSError):
        shared.mkdir(mode=0o700, exist_ok=True)
        info = shared.lstat()
        if shared.is_dir() and info.st_uid == os.getuid() and not info.st_mode & 0o022:
            tempfile.TemporaryFile(dir=shared).close()    # writable
            return str(shared)
    try:
        return tempfile.mkdtemp(prefix="gaitsearch-numba-cache-")
    except OSError:
        return None


def njit(**options):
    """``numba.njit(**options)`` with this module's cache policy (module docstring).

    Examples
    --------
    >>> from gaitsearch.kernel_cache import njit
    >>> @njit(nogil=True)
    ... def twice(x):
    ...     return 2.0 * x
    """
    def decorate(fn):
        dispatcher = numba.njit(**options)(fn)
        dispatcher._cache = GuardedCache(fn)
        return dispatcher
    return decorate


# ---------------------------------------------------------------------------------------------
# the first-compile note
log = logging.getLogger("gaitsearch")
_checked: set = set()


def _uncached(dispatcher) -> bool:
    """True if ``dispatcher`` (a kernel of :func:`njit`) will compile."""
    if getattr(dispatcher, "signatures", None):
        return False
    try:
        return not os.path.exists(dispatcher._cache._cache_file._index_path)
    except AttributeError:                       # another Numba layout, or no cache
        return False


def note_first_compile(what: str, *kernels) -> None:
    """Log ``compiling the WHAT kernels ...`` once per process if one of ``kernels`` (Numba
    dispatchers; name the top-level ones an entry point calls) is not compiled yet."""
    if what in _checked:
        return
    _checked.add(what)
    if any(_uncached(k) for k in kernels):
        log.warning("note: compiling the %s kernels (first use, several seconds; cached for "
                    "later runs)", what)


class Entry:
    """A kernel called through the compiled entry point of one signature.

    Numba's dispatcher resolves the types of every argument on each call (about 0.1-0.2 us an
    argument); the entry point of a compiled signature skips that.  It does not check the
    types it is given (an int64 array is read as float64), so it is for callers whose argument
    types never vary: the first call goes through the dispatcher, which compiles or loads the
    kernel (with the note of :func:`note_first_compile` under ``what``), and fixes the
    signature (``typeof`` of those arguments) for the later calls.
    """

    def __init__(self, kernel, what):
        self.kernel, self.what = kernel, what
        self.call = self._first

    def _first(self, *args):
        note_first_compile(self.what, self.kernel)
        out = self.kernel(*args)
        try:
            self.call = self.kernel.overloads[tuple(numba.typeof(a) for a in args)].entry_point
        except (AttributeError, KeyError):     # another Numba layout: keep the dispatcher
            self.call = self.kernel
        return out
