"""Signals in compiled work: SIGINT, SIGTERM and SIGHUP stop long work within a bounded time,
cleanly.

Python runs a signal handler between bytecodes of the main thread, so three things decide how
fast and how cleanly a signal stops the package's work:

- **Bounded compiled calls.**  A compiled kernel (Numba, LAPACK) holds the thread until it
  returns; the handler runs when it does.  Every kernel whose work grows with a size a user
  chooses is called in pieces of at most :data:`WORK_PER_CALL` elementary operations
  (:func:`chunks`: rows, tiles, time steps; a small fraction of a second each), so a signal is
  handled within one piece.  A large array such a kernel writes across is made by
  :func:`zeros` (its pages' first-touch faults taken in pieces too).  A LAPACK factorisation that cannot be cut runs in a helper thread
  that releases the interpreter (:func:`offload`), and the main thread handles the signal at
  once (the helper finishes its call in the background; its result is dropped).  Such a call
  must not be running when the process exits: the libraries' exit handlers would run beside
  it (OpenBLAS then waits for its own threads, for seconds or for ever).  At exit, a helper
  still inside its call is therefore waited for, unless the exit status is known
  (:func:`exit_status`: the command line) or the exit is an uncaught KeyboardInterrupt: then
  the process ends at once, with that status (or by SIGINT), output flushed.
- **No handler inside a kernel's result.**  Numba builds a kernel's result by calling back into
  Python (``numba.core.serialize._numba_unpickle``); a handler that raises there leaves an
  exception set inside the kernel call, which surfaces as ``SystemError: ... returned a result
  with an exception set``, a crash recorded as a failure.  While Numba compiles, LLVM calls
  back into llvmlite's bindings through ctypes, which prints an exception raised there and
  drops it (the command would run on); the same holds there.  The package's entry points
  (:func:`interruptible`, :class:`guarded`) therefore put a wrapper over each Python handler of
  these signals: it calls the handler, except inside that callback, where it records the signal
  and has it handled at the first function call or return after the compiled call has
  returned.  The wrapper stays once installed (taking the handlers over and back at every call
  would cost more than a short call does); ``signal.getsignal`` then returns it, and its
  ``wrapped`` attribute is the handler it calls.  A handler installed later is wrapped at the
  next entry point.
- **Critical sections.**  Inside :class:`deferred` a signal is only recorded; it is handled when
  the block ends (or at :func:`check`), so the block (writing a result file) completes.

The handler that finally runs is the one installed: the default SIGINT handler raises
KeyboardInterrupt, the command line's raises :class:`Interrupted`, a sweep's records the signal
and raises its own.  Signals ignored (``SIG_IGN``, as under ``nohup``) or at their default
action (SIGTERM, SIGHUP outside the command line: the process ends at once) are left alone;
outside the main thread nothing changes (Python handles signals there only).

Examples
--------
>>> from gaitsearch import interrupts
>>> @interrupts.interruptible
... def long_work(n):
...     total = 0
...     for start, stop in interrupts.chunks(n, work_per_item=100):
...         total += stop - start          # a compiled kernel on rows start:stop
...     return total
>>> long_work(10**6)
1000000
"""
from __future__ import annotations

import atexit
import functools
import importlib.util
import os
import signal
from _signal import getsignal as _getsignal   # signal.getsignal's enum conversion costs us
import sys
import threading
import time

#: the signals handled (where the platform has them)
SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))

WORK_PER_CALL = 2**24
"""Most elementary operations (multiply-adds of a kernel's inner loop, 1 to 10 ns each on one
core) of one compiled call in a chunked loop: 0.2 s or less;
``benchmarks/bench_interrupt_latency.py`` measures the latency it gives."""

_NUMBA_CALLBACK = os.path.join(os.path.dirname(importlib.util.find_spec("numba").origin), "core",
                               "serialize.py")     # found without importing Numba
# llvmlite's bindings: LLVM calls back into them through ctypes while Numba compiles (the object
# cache's notify), and ctypes prints and drops an exception raised in a callback
_LLVM_CALLBACKS = os.path.join(os.path.dirname(importlib.util.find_spec("llvmlite").origin),
                               "binding", "")
_MAIN = [threading.main_thread().ident]      # the main thread's id (a forked child's is its own)
os.register_at_fork(after_in_child=lambda: _MAIN.__setitem__(0, threading.get_ident()))


class Interrupted(KeyboardInterrupt):
    """Work stopped by a signal; ``signum`` is the signal (exit status 128 + signum)."""

    def __init__(self, signum):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


def _in_numba_callback(frame) -> bool:
    """Whether ``frame`` runs inside Numba's callback or llvmlite's bindings (or inside a
    handler called there): places where an exception raised by a handler is lost."""
    while frame is not None:
        name = frame.f_code.co_filename
        if name == _NUMBA_CALLBACK or name.startswith(_LLVM_CALLBACKS):
            return True
        frame = frame.f_back
    return False


_deferring = [0]           # open deferred blocks
_pending: list = []        # signals recorded, not handled yet


class _Wrapper:
    """The handler put over a Python signal handler by the first block: it calls that handler,
    except inside Numba's callback or a :class:`deferred` block, where it records the signal.
    It stays after the block (it costs nothing then, and taking it over again at every call
    would cost more than a short call); ``wrapped`` is the handler it calls."""

    __slots__ = ("wrapped",)

    def __init__(self, wrapped):
        self.wrapped = wrapped

    def __call__(self, signum, frame):
        if _deferring[0] or _in_numba_callback(frame):
            if signum not in _pending:
                _pending.append(signum)
            if not _deferring[0]:
                _arm()                   # handled once the compiled call has returned
        else:
            self.wrapped(signum, frame)


def _run(signum, frame):
    """What the handler of ``signum`` does, now."""
    handler = signal.getsignal(signum)
    handler = handler.wrapped if isinstance(handler, _Wrapper) else handler
    if callable(handler):
        handler(signum, frame)
    elif handler == signal.SIG_DFL:
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


# A signal that arrived inside Numba's callback is handled at the first function call or return
# outside it: a profile function (sys.setprofile) sees those events and runs the handler there.
# The interpreter removes a profile function that raises, so the one set before (if any) is put
# back by the entry point the exception passes through (_restore_profile).
_profile = {"armed": False, "previous": None, "lost": None}


def _arm():
    if not _profile["armed"]:
        _profile.update(armed=True, previous=sys.getprofile())
        sys.setprofile(_event)


def _disarm():
    if _profile["armed"]:
        sys.setprofile(_profile["previous"])
        _profile.update(armed=False, previous=None)


def _restore_profile():
    lost, _profile["lost"] = _profile["lost"], None
    if lost is not None and sys.getprofile() is None:
        sys.setprofile(lost)


def _event(frame, event, arg):
    if threading.get_ident() != _MAIN[0] or _in_numba_callback(frame):
        return
    if _deferring[0] or not _pending:
        _disarm()
        return
    previous = _profile["previous"]
    _profile.update(armed=False, previous=None, lost=previous)
    while _pending and not _deferring[0]:
        _run(_pending.pop(0), frame)      # raises, as a rule: the profile function goes
    _profile["lost"] = None
    sys.setprofile(previous)


def _wrap() -> bool:
    """Wrap every Python handler of :data:`SIGNALS` not wrapped yet (a sweep installs its own
    handlers inside the command line's block); False outside the main thread."""
    if threading.get_ident() != _MAIN[0]:
        return False
    for sig in SIGNALS:
        old = _getsignal(sig)
        if old.__class__ is not _Wrapper and callable(old):
            signal.signal(sig, _Wrapper(old))
    return True


def _leave_deferred(exc_type=None):
    _deferring[0] -= 1
    if not _deferring[0] and _pending:
        signals, _pending[:] = list(_pending), []
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            return                       # already stopping
        for signum in signals:
            _run(signum, None)


class guarded:
    """``with guarded():`` around the package's long operations (module docstring); the
    decorator :func:`interruptible` does the same for a function."""

    def __enter__(self):
        _wrap()
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is not None:
            _restore_profile()
        return False


class deferred:
    """``with deferred():`` a block that signals do not cut short (module docstring)."""

    def __enter__(self):
        self.active = _wrap()
        if self.active:
            _deferring[0] += 1
        return self

    def __exit__(self, exc_type, *exc):
        if self.active:
            _leave_deferred(exc_type)
        return False


def interruptible(fn):
    """Decorator: ``fn`` runs inside :class:`guarded` (the package's entry points)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        _wrap()
        try:
            return fn(*args, **kwargs)
        except BaseException:
            _restore_profile()
            raise
    return wrapper


def check() -> None:
    """Handle a signal recorded inside :class:`deferred` now (a point where the block's state
    is whole); costs one comparison when there is none."""
    if _pending and threading.get_ident() == _MAIN[0]:
        _run(_pending.pop(0), None)


def chunks(total: int, work_per_item: float, cap: int | None = None):
    """``(start, stop)`` ranges covering ``range(total)``, each of at most
    ``WORK_PER_CALL / work_per_item`` items (at least 1, at most ``cap``): the pieces of a
    chunked compiled loop (module docstring)."""
    size = max(1, int(WORK_PER_CALL // max(float(work_per_item), 1.0)))
    if cap is not None:
        size = min(size, max(1, int(cap)))
    for start in range(0, int(total), size):
        yield start, min(start + size, int(total))


def zeros(shape, dtype=float):
    """``np.zeros(shape, dtype)`` with its memory touched in pieces of at most
    :data:`WORK_PER_CALL` bytes, from Python: fresh pages cost a fault each at their first
    write (about 15 us a page on a virtual machine, seconds for a gigabyte), and a kernel that
    writes across a fresh array (a symmetric block's mirrored columns) would take them all in
    one uninterruptible call."""
    import numpy as np
    out = np.empty(shape, dtype)
    flat = out.reshape(-1)
    step = max(1, WORK_PER_CALL // max(out.itemsize, 1))
    for start in range(0, flat.size, step):
        flat[start:start + step] = 0
    return out


def offload(fn, *args):
    """``fn(*args)`` in a helper thread, the main thread waiting in steps of 50 ms so that a
    signal is handled at once (module docstring).  For calls that release the interpreter
    (ctypes, NumPy's LAPACK, ``nogil`` kernels) and cannot be cut into pieces; elsewhere (not
    the main thread) it simply calls ``fn``."""
    if threading.get_ident() != _MAIN[0]:
        return fn(*args)
    box, done = {}, threading.Event()

    def run():
        try:
            box["value"] = fn(*args)
        except BaseException as e:  # noqa: BLE001 - re-raised in the caller's thread
            box["error"] = e
        finally:
            done.set()

    threading.Thread(target=run, name="gaitsearch-offload", daemon=True).start()
    try:
        # an Event, not Thread.join: a join that a signal's exception interrupts marks the
        # thread stopped while it still runs (Python 3.11), hiding it from the exit below
        while not done.wait(0.05):
            pass
    except BaseException:
        _abandoned.append(done)              # a signal stopped the caller (module docstring)
        raise
    if "error" in box:
        raise box["error"]
    return box["value"]


_abandoned: list = []      # the done-Events of offload calls whose caller stopped during them
_status = [None]           # the exit status announced by exit_status


def exit_status(status: int) -> None:
    """Announce that the process is about to exit with ``status`` (the command line calls it
    before ``sys.exit``): a helper thread of :func:`offload` still inside its call then does
    not delay the exit (module docstring)."""
    _status[0] = int(status)


def wait_abandoned(timeout=None) -> bool:
    """Wait (at most ``timeout`` s) for the calls of :func:`offload` helpers whose caller a
    signal stopped (a benchmark's next trial, a caller that must not exit beside them);
    whether none is left running."""
    end = None if timeout is None else time.monotonic() + timeout
    for done in list(_abandoned):
        if not done.wait(None if end is None else max(end - time.monotonic(), 0.0)):
            return False
    _abandoned.clear()
    return True


@atexit.register
def _settle_abandoned():
    """At exit: no call of an :func:`offload` helper may still run when the libraries' exit
    handlers do (module docstring).  Ends the process at once where its status is known, else
    waits for the helpers (a second signal ends it at once)."""
    running = [done for done in _abandoned if not done.is_set()]
    if not running:
        return
    last = getattr(sys, "last_exc", None) or getattr(sys, "last_value", None)
    if _status[0] is None and not isinstance(last, KeyboardInterrupt):
        try:
            wait_abandoned()
            return
        except KeyboardInterrupt as e:
            _status[0] = 128 + getattr(e, "signum", signal.SIGINT)
        except SystemExit as e:
            _status[0] = e.code if isinstance(e.code, int) else 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    if _status[0] is None:            # as Python ends on an uncaught KeyboardInterrupt
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    os._exit(_status[0])
