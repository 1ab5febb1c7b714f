"""Signals in compiled work (gaitsearch.interrupts): a signal that lands inside Numba's result
callback is handled after the compiled call, never inside it (no SystemError); deferred blocks
complete; chunked kernels give the same bits in any pieces; the uncuttable LAPACK factorisation
runs in a helper thread so the main thread handles a signal at once; the command line stops
with one line and exit status 128 + signal.

The deterministic tests deliver the signal at a chosen point (from inside the code, or with the
callback's file named by the test); the randomised ones send it from another thread at random
moments and assert what must hold at any moment (those that bound a time carry the marker
``timing``)."""
from __future__ import annotations

import ctypes
import json
import os
import signal
import sys
import threading
import time

import numba
import numpy as np
import pytest
import scipy.linalg.lapack as lapack

from gaitsearch import cli, interrupts
from gaitsearch.interrupts import Interrupted


@pytest.fixture
def sigint_default():
    """Python's own SIGINT handler for the test (pytest may run with SIGINT ignored, as a
    background job of a non-interactive shell does)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


FAKE_CALLBACK_FILE = "/fake/numba/core/serialize.py"
FAKE_CALLBACK = """
import os, signal


def fake_callback(log):
    os.kill(os.getpid(), signal.SIGINT)        # the handler runs inside this frame
    for _ in range(3):
        log.append("callback ran on")          # more bytecodes inside the callback
    return "boxed result"
"""
_namespace = {}
exec(compile(FAKE_CALLBACK, FAKE_CALLBACK_FILE, "exec"), _namespace)
_fake_callback = _namespace["fake_callback"]
"""Stands for numba.core.serialize._numba_unpickle: a signal arrives while it runs."""


def _callback_here(monkeypatch):
    """Make the fake callback's file play the part of Numba's (deterministic tests)."""
    monkeypatch.setattr(interrupts, "_NUMBA_CALLBACK", FAKE_CALLBACK_FILE)


def test_a_signal_inside_the_callback_is_handled_after_it(sigint_default, monkeypatch):
    _callback_here(monkeypatch)
    log = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.guarded():
            result = _fake_callback(log)       # no exception inside the "callback"
            log.append(result)                 # the first call after it: handled here
    assert log == ["callback ran on"] * 3 and result == "boxed result"
    assert sys.getprofile() is None            # the profile hook removed itself


FAKE_LLVM_FILE = "/fake/llvmlite/binding/executionengine.py"
FAKE_LLVM = """
import os, signal


def notify(a, b):
    os.kill(os.getpid(), signal.SIGINT)        # the handler runs inside this ctypes callback
    return 0
"""
_namespace_llvm = {}
exec(compile(FAKE_LLVM, FAKE_LLVM_FILE, "exec"), _namespace_llvm)


def test_a_signal_inside_a_ctypes_callback_of_llvmlite_is_not_lost(sigint_default, monkeypatch):
    """LLVM calls llvmlite's bindings back through ctypes while Numba compiles; an exception
    raised there would be printed and dropped, and the work would go on.  Here C (qsort) calls
    a callback whose file plays the part of llvmlite's bindings."""
    monkeypatch.setattr(interrupts, "_LLVM_CALLBACKS", "/fake/llvmlite/binding/")
    compare = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)(
        _namespace_llvm["notify"])
    items = (ctypes.c_int * 2)(2, 1)
    qsort = ctypes.CDLL(None).qsort
    qsort.restype = None
    log = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.guarded():
            qsort(items, 2, ctypes.sizeof(ctypes.c_int), compare)
            log.append("after the C call")       # the first call after it: handled here
    assert log == []                             # handled at the append's call, not lost
    assert sys.getprofile() is None


def test_the_profile_function_set_before_is_restored(sigint_default, monkeypatch):
    _callback_here(monkeypatch)
    events = []

    def profiler(frame, event, arg):
        events.append(event)

    sys.setprofile(profiler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with interrupts.guarded():
                _fake_callback([])
                len(events)
        assert sys.getprofile() is profiler
    finally:
        sys.setprofile(None)


def test_outside_the_callback_the_handler_runs_at_once(sigint_default):
    log = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.guarded():
            os.kill(os.getpid(), signal.SIGINT)
            log.append("not reached")
    assert log == []


def test_the_wrapper_calls_the_handler_installed_and_is_installed_once(sigint_default):
    seen = []
    previous = signal.signal(signal.SIGTERM, lambda s, f: seen.append(s))
    try:
        with interrupts.guarded():
            wrapper = signal.getsignal(signal.SIGTERM)
            assert wrapper.wrapped is not None and not seen
            with interrupts.guarded():
                assert signal.getsignal(signal.SIGTERM) is wrapper       # not wrapped twice
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
        assert seen == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_ignored_and_default_dispositions_are_left_alone():
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        with interrupts.guarded():
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, previous)


def test_a_deferred_block_completes_then_the_signal_is_handled(sigint_default):
    log = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            for i in range(3):
                log.append(i)                  # not cut short
    assert log == [0, 1, 2]
    log.clear()
    with pytest.raises(KeyboardInterrupt):
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            log.append("before check")
            interrupts.check()                 # a safe point inside the block
            log.append("not reached")
    assert log == ["before check"]


def test_a_signal_while_stopping_is_not_raised_again(sigint_default):
    with pytest.raises(KeyboardInterrupt) as caught:
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            raise KeyboardInterrupt("the first one")
    assert str(caught.value) == "the first one" and caught.value.__context__ is None


@numba.njit(nogil=True, cache=False)
def _boxing_kernel(x, n):
    s = 0.0
    for i in range(n):
        s += x[i % x.size] * 1.0000001
    return 0, x[:3].copy(), np.empty((2, 2)), s


def test_sigint_storm_on_compiled_calls_never_gives_a_system_error(sigint_default):
    """A kernel returning arrays (Numba's callback at every return), called through its entry
    point in a loop, SIGINT at a random moment from another thread: without the wrapper almost
    every trial ended in SystemError (measured: 192 of 200); with it, every one is a
    KeyboardInterrupt, whatever the moment."""
    x = np.ones(10)
    _boxing_kernel(x, 10)
    call = _boxing_kernel.overloads[(numba.typeof(x), numba.typeof(10))].entry_point
    rng = np.random.default_rng(0)
    outcomes = []
    for trial in range(40):
        go = threading.Event()
        delay = 0.001 + 0.004 * rng.random()

        def fire():
            go.wait()
            time.sleep(delay)
            os.kill(os.getpid(), signal.SIGINT)

        sender = threading.Thread(target=fire)
        sender.start()
        try:
            with interrupts.guarded():
                go.set()
                while True:
                    call(x, 2000)
        except KeyboardInterrupt:
            outcomes.append("KeyboardInterrupt")
        except SystemError:
            outcomes.append("SystemError")
        sender.join()
    assert outcomes == ["KeyboardInterrupt"] * 40
    assert sys.getprofile() is None


# ---------------------------------------------------------------------------------------------
# bounded pieces of compiled work
def test_chunks_cover_the_range_in_bounded_pieces(monkeypatch):
    monkeypatch.setattr(interrupts, "WORK_PER_CALL", 1000)
    pieces = list(interrupts.chunks(1234, work_per_item=7))
    assert pieces[0] == (0, 142) and pieces[-1][1] == 1234
    assert all(a == b for (_, a), (b, _) in zip(pieces, pieces[1:]))
    assert max(b - a for a, b in pieces) * 7 <= 1000
    assert list(interrupts.chunks(5, work_per_item=1e9)) == [(i, i + 1) for i in range(5)]
    assert list(interrupts.chunks(10, work_per_item=1, cap=4)) == [(0, 4), (4, 8), (8, 10)]


def test_zeros_are_zeros_written_in_pieces(monkeypatch):
    """interrupts.zeros: np.zeros, its pages first written from Python in pieces of at most
    WORK_PER_CALL bytes (a kernel writing across a fresh array would fault them all in one
    call); counted by a flat view that records each slice written."""
    monkeypatch.setattr(interrupts, "WORK_PER_CALL", 800)          # 100 doubles a piece
    for shape, dtype in (((3, 57, 11), float), ((0, 4), float), ((1001,), np.int32)):
        z = interrupts.zeros(shape, dtype)
        assert z.shape == shape and z.dtype == dtype and not z.any()
        assert z.flags.c_contiguous
    writes = []

    class Recorded(np.ndarray):
        def __setitem__(self, key, value):
            writes.append(key)
            super().__setitem__(key, value)

    monkeypatch.setattr(np, "empty", lambda shape, dtype: np.ndarray.__new__(
        Recorded, shape, dtype))
    interrupts.zeros((7, 50), float)
    assert [(k.start, k.stop) for k in writes] == [(0, 100), (100, 200), (200, 300), (300, 400)]


def test_the_chunked_assembly_of_p_is_bit_identical(monkeypatch):
    from gaitsearch import Basis
    from gaitsearch.weak.spectral import blocks
    basis = Basis(L=40, K=2)
    whole = blocks.assemble(basis, 10.0)[0]
    monkeypatch.setattr(interrupts, "WORK_PER_CALL", 1)          # one band of tiles a call
    pieces = blocks.assemble(basis, 10.0)[0]
    assert all(np.array_equal(a, b) for a, b in zip(whole.data, pieces.data))


def test_the_finite_difference_rows_in_pieces_are_bit_identical(monkeypatch):
    from gaitsearch import Basis
    from gaitsearch.weak.fd.batch import evaluate_batch
    basis = Basis(L=3, K=2)
    X = np.random.default_rng(5).standard_normal((37, basis.size))
    whole = evaluate_batch(basis, X, 10.0, grid=(33, 65))
    monkeypatch.setattr(interrupts, "WORK_PER_CALL", 1)          # one row a call
    pieces = evaluate_batch(basis, X, 10.0, grid=(33, 65))
    for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
        assert np.array_equal(whole[name], pieces[name]), name


def test_the_packed_cholesky_matches_scipy_bit_for_bit():
    from gaitsearch.linalg import packed_cholesky
    rng = np.random.default_rng(1)
    for m in (2, 64, 301):
        B = rng.standard_normal((m, m))
        for M, info in ((B @ B.T + m * np.eye(m), 0), (-(B @ B.T) - np.eye(m), 1)):
            rfp = lapack.dtrttf(M, transr="N", uplo="U")[0]
            ours, theirs = np.ascontiguousarray(rfp.copy()), rfp.copy()
            assert lapack.dpftrf(m, theirs, transr="N", uplo="U", overwrite_a=1)[1] == info
            assert packed_cholesky.dpftrf(m, ours) == info
            assert np.array_equal(ours, theirs)


def test_offload_returns_and_raises():
    assert interrupts.offload(lambda a, b: a + b, 2, 3) == 5
    with pytest.raises(ZeroDivisionError):
        interrupts.offload(lambda: 1 / 0)


@pytest.mark.timing
def test_offload_is_interrupted_at_once(sigint_default):
    sleep = ctypes.CDLL(None).sleep            # releases the interpreter, like the LAPACK call
    threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)).start()
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with interrupts.guarded():
            interrupts.offload(sleep, 20)
    assert time.monotonic() - start < 10      # handled while the helper sleeps on
    interrupts._abandoned.clear()             # a sleeping helper need not be waited for at exit


# A helper thread still inside its call when the process exits: the exit must not run the
# libraries' exit handlers beside it (OpenBLAS's waits for its threads, for ever at times).
# The helper here sleeps in libc for HELPER_S; the signal comes 0.3 s after the call starts.
HELPER_S = 60
ABANDONING = '''
import atexit, ctypes, os, signal, sys, threading
# registered before the package's exit handler, so run after it (last in, first out)
atexit.register(lambda: print("helper finished:", all(d.is_set() for d in interrupts._abandoned)))
from gaitsearch import interrupts
mode, seconds = sys.argv[1], int(sys.argv[2])
def stop(signum, frame):
    if mode == "status known":
        interrupts.exit_status(128 + signum)
    raise SystemExit(128 + signum)
if mode != "keyboard interrupt":
    signal.signal(signal.SIGTERM, stop)
timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT if mode == "keyboard interrupt"
                                       else signal.SIGTERM))
timer.daemon = True
timer.start()
interrupts.offload(ctypes.CDLL(None).sleep, seconds)
'''


def _abandon(mode, seconds):
    import subprocess
    env = {**os.environ, "PYTHONPATH": os.path.dirname(os.path.dirname(interrupts.__file__))}
    return subprocess.run([sys.executable, "-c", ABANDONING, mode, str(seconds)], env=env,
                          capture_output=True, text=True, timeout=HELPER_S / 2,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def test_a_known_exit_status_ends_the_process_beside_an_abandoned_call():
    done = _abandon("status known", HELPER_S)      # a timeout here: the exit waited for it
    assert done.returncode == 143, done.stderr
    assert "Traceback" not in done.stderr


def test_an_uncaught_keyboard_interrupt_ends_the_process_by_sigint():
    done = _abandon("keyboard interrupt", HELPER_S)
    assert done.returncode == -signal.SIGINT, done.stderr


def test_an_unknown_exit_status_waits_for_the_abandoned_call():
    done = _abandon("status unknown", 1)
    assert done.returncode == 143, done.stderr
    assert "helper finished: True" in done.stdout, done.stdout + done.stderr


# ---------------------------------------------------------------------------------------------
# the command line, signal delivered from inside the work (deterministic)
def _interrupt_at(monkeypatch, module, name, signum, after=1):
    """Send ``signum`` to this process at the ``after``-th call of ``module.name``."""
    original = getattr(module, name)
    calls = []

    def patched(*args, **kwargs):
        calls.append(1)
        if len(calls) == after:
            os.kill(os.getpid(), signum)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, patched)


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_search_is_one_line_its_status_and_no_files(monkeypatch, capsys, tmp_path,
                                                                   sigint_default, signum,
                                                                   status):
    from gaitsearch.search import strategies
    _interrupt_at(monkeypatch, strategies, "_compiled_starts", signum)
    out = tmp_path / "s"
    code = cli.main(["search", "--lam", "10", "--L", "2", "--n-samples", "20000", "--out",
                     str(out)])
    err = capsys.readouterr().err
    assert code == status
    assert err.strip().splitlines()[-1] == "gaitsearch search: interrupted"
    assert "Traceback" not in err and "Error" not in err
    assert not out.exists()
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL       # the caller's handlers back


def test_an_interrupted_optimize_writes_nothing(monkeypatch, capsys, tmp_path, sigint_default):
    from gaitsearch.optimization import certified
    _interrupt_at(monkeypatch, certified, "quadratic_forms", signal.SIGINT)
    out = tmp_path / "g.json"
    code = cli.main(["optimize", "--lam", "1", "--L", "3", "--out", str(out)])
    assert code == 130 and capsys.readouterr().err.strip() == "gaitsearch optimize: interrupted"
    assert list(tmp_path.iterdir()) == []


def test_a_signal_after_the_result_is_saved_changes_nothing(monkeypatch, capsys, tmp_path,
                                                            sigint_default):
    from gaitsearch.cli import compute
    _interrupt_at(monkeypatch, compute, "_print_json", signal.SIGTERM)
    out = tmp_path / "g.json"
    code = cli.main(["optimize", "--lam", "1", "--out", str(out)])
    assert code == 143                  # the signal came while the command was still running
    saved = json.loads(out.read_text())  # but the result written before it is whole
    assert saved["metadata"]["result"]["P2"] > 0


# ---------------------------------------------------------------------------------------------
# warnings on the command line
@pytest.mark.parametrize("quiet", [False, True])
def test_a_warning_is_one_clean_line_once_and_quiet_silences_it(monkeypatch, capsys, quiet):
    import warnings

    from gaitsearch.cli import compute
    from gaitsearch.diagnostics import GaitsearchWarning, SearchStoppedEarly
    original = compute.evaluate

    def warning_evaluate(*args, **kwargs):
        for _ in range(3):
            warnings.warn("the search stopped early:\n  10 of 20", SearchStoppedEarly)
        warnings.warn("another thing", GaitsearchWarning)
        return original(*args, **kwargs)

    monkeypatch.setattr(compute, "evaluate", warning_evaluate)
    code = cli.main(["evaluate", "travelling_wave", *(["--quiet"] if quiet else [])])
    captured = capsys.readouterr()
    assert code == 0 and json.loads(captured.out)["P2"] > 0
    lines = [l for l in captured.err.splitlines() if "warning" in l]
    if quiet:
        assert lines == []
    else:
        assert lines == ["gaitsearch evaluate: warning: the search stopped early: 10 of 20",
                         "gaitsearch evaluate: warning: another thing"]
    assert ".py:" not in captured.err and "warnings.warn" not in captured.err


EXIT_PROBE = """
import atexit, signal, sys
def probe():    # runs at exit, after the command returned (registered first, so run last)
    sys.stderr.write("at exit: " + " ".join(
        str(signal.getsignal(s) == signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM,
                                                             signal.SIGHUP)) + "\\n")
atexit.register(probe)
sys.argv = ["gaitsearch", "evaluate", "travelling_wave", "--lam", "1"]
from gaitsearch.__main__ import run
run()
"""


def test_a_signal_during_the_interpreter_exit_is_ignored(tmp_path):
    """Once the command has returned, the interpreter's finalisation would put SIGINT, SIGTERM
    and SIGHUP back to their default action (death by the signal, exit status -signum instead
    of the command's): the console script sets them to ignored before it exits."""
    import subprocess
    env = {**os.environ, "PYTHONPATH": str(os.path.dirname(os.path.dirname(__file__)))}
    done = subprocess.run([sys.executable, "-c", EXIT_PROBE], capture_output=True, text=True,
                          env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "at exit: True True True" in done.stderr, done.stderr
