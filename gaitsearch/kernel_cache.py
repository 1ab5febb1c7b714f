"""The on-disk cache of compiled Numba kernels, made to survive damage and unwritable places.

Every compiled kernel of the package is declared with :func:`njit` (``numba.njit(cache=True)``
plus this policy):

- **A damaged cache repairs itself.**  A truncated or garbage index (``.nbi``) or data file
  (``.nbc``) makes Numba raise from inside its unpickling (UnpicklingError, EOFError,
  UnicodeDecodeError...) at the kernel's first call, naming no file, in every later run.
  Here such a failure is reported once per cache folder (a :class:`KernelCacheWarning` naming
  the folder), the affected kernel's cache files are deleted, and the kernel is compiled
  again (and cached afresh).  A cache that cannot be written (disk full) only warns.
- **An unwritable cache location is not an import failure.**  When neither
  ``NUMBA_CACHE_DIR``, nor the package's ``__pycache__`` folders, nor the user's cache folder
  can be written, Numba refuses to decorate the function ("no locator available").  Then the
  cache moves to a private temporary folder (``$TMPDIR/gaitsearch-numba-cache-UID``, shared
  by later runs; ``NUMBA_CACHE_DIR`` is set to it, so worker processes share it too), with
  one warning; if even that fails, kernels are compiled without a cache.
- **A one-line note before a first compile.**  :func:`note_first_compile`, called at each
  entry point, logs one line (logger ``gaitsearch``, level WARNING so that it shows without any
  logging set-up) when a kernel it names is neither loaded in this process nor found in the
  cache (compiling takes several seconds); otherwise it is silent.
"""
from __future__ import annotations

import contextlib
import logging
import os
import tempfile
import warnings
from pathlib import Path

import numba

_reported = set()   # cache folders (or events) already reported in this process


class KernelCacheWarning(RuntimeWarning):
    """The Numba cache was damaged (and repaired), or could not be used."""


def _warn_once(key, message):
    if key not in _reported:
        _reported.add(key)
        warnings.warn_explicit(message, KernelCacheWarning, __file__, 0, module=__name__)


class GuardedCache:
    """A Numba function cache whose load and save failures repair or skip, never raise.

    Wraps the ``_cache`` of a dispatcher; every other attribute is the wrapped cache's.
    """

    def __init__(self, cache):
        self._wrapped = cache

    def __getattr__(self, name):
        return getattr(self._wrapped, name)

    def files(self):
        """This kernel's index and data files in the cache folder."""
        folder = Path(self._wrapped._cache_path)
        base = self._wrapped._cache_file._index_name[: -len(".nbi")]
        return [p for p in folder.glob(f"{base}.*") if p.suffix in (".nbi", ".nbc")]

    def load_overload(self, sig, target_context):
        try:
            return self._wrapped.load_overload(sig, target_context)
        except Exception as e:  # noqa: BLE001 - whatever a damaged file does to unpickling
            folder = self._wrapped._cache_path
            name = self._wrapped._py_func.__qualname__
            _warn_once(("damaged", folder),
                       f"the Numba cache in {folder!r} is damaged ({type(e).__name__} while "
                       f"loading {name}): clearing the damaged kernels' files there and "
                       "compiling them again")
            for path in self.files():
                with contextlib.suppress(OSError):
                    path.unlink()
            return None   # Numba compiles, then saves a fresh entry

    def save_overload(self, sig, data):
        try:
            self._wrapped.save_overload(sig, data)
        except Exception as e:  # noqa: BLE001 - a cache that cannot be written is only slower
            folder = self._wrapped._cache_path
            _warn_once(("unsaved", folder),
                       f"cannot write the Numba cache in {folder!r} ({type(e).__name__}: {e}): "
                       "kernels are compiled but not cached")


def _fallback_cache_dir(error):
    """Move the cache to a temporary folder (once per process); None if that fails too."""
    if ("fallback",) in _reported:
        return numba.config.CACHE_DIR or None
    folder = _temporary_cache_dir()
    _warn_once(("fallback",),
               f"no writable Numba cache location (NUMBA_CACHE_DIR="
               f"{os.environ.get('NUMBA_CACHE_DIR')!r}, the package folder and the user cache "
               f"folder are not writable: {error}); "
               + (f"caching compiled kernels in the temporary folder {folder!r}" if folder
                  else "compiling kernels without a cache"))
    if folder:
        numba.config.CACHE_DIR = folder
        os.environ["NUMBA_CACHE_DIR"] = folder   # spawned workers use it too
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
    """``numba.njit(cache=True, **options)`` with this module's cache policy.

    Examples
    --------
    >>> from gaitsearch.kernel_cache import njit
    >>> @njit(nogil=True)
    ... def twice(x):
    ...     return 2.0 * x
    """
    def decorate(fn):
        try:
            dispatcher = numba.njit(cache=True, **options)(fn)
        except RuntimeError as e:   # "cannot cache function ...: no locator available"
            if "locator" not in str(e):
                raise
            if _fallback_cache_dir(e) is None:
                return numba.njit(**options)(fn)
            try:
                dispatcher = numba.njit(cache=True, **options)(fn)
            except RuntimeError:
                return numba.njit(**options)(fn)
        dispatcher._cache = GuardedCache(dispatcher._cache)
        return dispatcher
    return decorate


# ---------------------------------------------------------------------------------------------
# the first-compile note
log = logging.getLogger("gaitsearch")
_checked: set = set()


def _uncached(dispatcher) -> bool:
    """True if ``dispatcher`` (a Numba ``@njit(cache=True)`` function) will compile."""
    if getattr(dispatcher, "signatures", None):
        return False
    try:
        return not os.path.exists(dispatcher._cache._cache_file._index_path)
    except AttributeError:                       # another Numba layout: say nothing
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


# ---------------------------------------------------------------------------------------------
# kernels that inline code of other files
def drop_stale_cache(kernels, sources) -> None:
    """Flush the on-disk cache of ``kernels`` when one of the files ``sources`` (of jitted code
    they inline: Numba checks only the kernel's own file) is newer than their cache index."""
    stamp = max(os.path.getmtime(s) for s in sources)
    for kernel in kernels:
        cache = getattr(kernel, "_cache", None)
        # Numba internals (stable since 0.49); without them nothing is flushed
        index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
        if index and os.path.isfile(index) and os.path.getmtime(index) < stamp:
            cache.flush()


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
