"""Headless Chromium driven through the Chrome DevTools protocol over a pipe.

The browser is Debian's ``chromium`` (``apt-get install -y chromium``; ``.ci/run`` installs it
when missing).  It is started with ``--remote-debugging-pipe``: the protocol's JSON messages,
each ended by a NUL byte, go to its file descriptor 3 and come back on its descriptor 4, so no
port is opened and no client library is needed.  Every name of a host resolves to nothing
(``--host-resolver-rules``) and every connection goes to a proxy that does not exist, so a
request for anything outside the page fails; the page's session records every request it makes
(``Network.requestWillBeSent``), so a test can also count them.

Used by tests/test_explore_browser.py and by benchmarks/bench_explorer.py (the page's timings and
the screenshot the docs show).
"""
from __future__ import annotations

import base64
import fcntl
import itertools
import json
import os
import queue
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

#: what a missing browser says (the browser test fails with it, it does not skip)
INSTALL_HINT = ("the browser test needs Debian's chromium: install it with "
                "'apt-get install -y chromium' (.ci/run does when it is missing)")

#: hosts resolve to nothing, connections go to a proxy on a port where nothing listens
ISOLATION_FLAGS = ("--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost",
                   "--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>")


def _above_nine(fd):
    """A duplicate of ``fd`` numbered 10 or more (the original closed)."""
    high = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return high


def find_chromium():
    """Path of the Chromium executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class BrowserError(RuntimeError):
    """The browser could not be started, answered an error, or did not answer in time."""


class Browser:
    """One headless Chromium process; ``with Browser() as b: page = b.new_page(...)``."""

    def __init__(self, executable=None, timeout=60.0):
        self.executable = executable or find_chromium()
        if self.executable is None:
            raise BrowserError(INSTALL_HINT)
        self.timeout = timeout
        self._ids = itertools.count(1)
        self._replies = {}
        self._events = queue.Queue()
        self._lock = threading.Condition()
        self._profile = tempfile.mkdtemp(prefix="gaitsearch-chromium-")
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        # the child's ends above 9, so that moving them to 3 and 4 overwrites neither
        to_child_r, from_child_w = (_above_nine(fd) for fd in (to_child_r, from_child_w))
        args = [self.executable, "--headless", "--no-sandbox", "--disable-gpu",
                "--no-first-run", "--no-default-browser-check", "--disable-extensions",
                "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--mute-audio", "--hide-scrollbars",
                f"--user-data-dir={self._profile}", "--remote-debugging-pipe",
                *ISOLATION_FLAGS, "about:blank"]
        # the protocol's descriptors 3 (commands in) and 4 (replies out), through bash (dash takes single-digit descriptors only)
        script = f'exec "$0" "$@" 3<&{to_child_r} 4>&{from_child_w} {to_child_r}<&- {from_child_w}>&-'
        self._proc = subprocess.Popen(["bash", "-c", script, *args],
                                      pass_fds=(to_child_r, from_child_w),
                                      stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE)
        os.close(to_child_r)
        os.close(from_child_w)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.version = self.call("Browser.getVersion").get("product")

    # --- the protocol ---------------------------------------------------------------------
    def _read(self):
        buf = b""
        while True:
            try:
                chunk = os.read(self._from_child, 1 << 16)
            except OSError:
                chunk = b""
            if not chunk:
                with self._lock:
                    self._replies[None] = None          # the browser went away
                    self._lock.notify_all()
                return
            buf += chunk
            *messages, buf = buf.split(b"\0")
            for raw in messages:
                msg = json.loads(raw)
                if "id" in msg:
                    with self._lock:
                        self._replies[msg["id"]] = msg
                        self._lock.notify_all()
                else:
                    self._events.put(msg)

    def call(self, method, session=None, **params):
        """Send one command and return its result (BrowserError on an error reply)."""
        ident = next(self._ids)
        msg = {"id": ident, "method": method, "params": params}
        if session is not None:
            msg["sessionId"] = session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        with self._lock:
            while ident not in self._replies:
                if None in self._replies:
                    raise BrowserError(f"the browser exited while answering {method}: "
                                       f"{self._stderr_tail()}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise BrowserError(f"no answer to {method} in {self.timeout:g} s")
                self._lock.wait(left)
            reply = self._replies.pop(ident)
        if "error" in reply:
            raise BrowserError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def _stderr_tail(self):
        try:
            self._proc.wait(timeout=2)
            return self._proc.stderr.read().decode(errors="replace")[-2000:]
        except subprocess.TimeoutExpired:
            return "(still running)"

    def events(self):
        """Every event received so far (emptied on each call)."""
        out = []
        while True:
            try:
                out.append(self._events.get_nowait())
            except queue.Empty:
                return out

    def new_page(self, width=1400, height=1000):
        """A new tab of ``width`` x ``height`` CSS pixels, with request recording on."""
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        page = Page(self, session, target)
        for method in ("Page.enable", "Runtime.enable", "Network.enable"):
            self.call(method, session)
        self.call("Emulation.setDeviceMetricsOverride", session, width=width, height=height,
                  deviceScaleFactor=1, mobile=False)
        return page

    def close(self):
        if self._proc.poll() is None:
            try:
                self.call("Browser.close")
            except BrowserError:
                pass
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        os.close(self._to_child)
        shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Page:
    """One tab: navigate, evaluate JavaScript, take screenshots; ``requests`` lists the URL of
    every request the tab made (the page itself included)."""

    def __init__(self, browser, session, target):
        self.browser, self.session, self.target = browser, session, target
        self.requests = []
        self.failed = []
        self.console_errors = []

    def _collect(self):
        for ev in self.browser.events():
            self._record(ev)

    def _record(self, ev):
        if ev.get("sessionId") != self.session:
            return
        method, params = ev.get("method"), ev.get("params", {})
        if method == "Network.requestWillBeSent":
            self.requests.append(params["request"]["url"])
        elif method == "Network.loadingFailed":
            self.failed.append(params.get("errorText", ""))
        elif method == "Runtime.exceptionThrown":
            self.console_errors.append(params["exceptionDetails"].get("text", ""))
        elif method == "Runtime.consoleAPICalled" and params.get("type") == "error":
            self.console_errors.append(" ".join(str(a.get("value", a.get("description")))
                                                for a in params.get("args", [])))

    def goto(self, url, timeout=60.0):
        """Open ``url`` and wait for its load event (without evaluating anything meanwhile: a
        script evaluated while the page parses slows the parsing down many times)."""
        self._collect()
        self.browser.call("Page.navigate", self.session, url=url)
        self._wait_event("Page.loadEventFired", timeout)

    def _wait_event(self, method, timeout):
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f"no {method} in {timeout:g} s")
            try:
                ev = self.browser._events.get(timeout=left)
            except queue.Empty:
                continue
            self._record(ev)
            if ev.get("sessionId") == self.session and ev.get("method") == method:
                return

    def evaluate(self, expression):
        """The value of a JavaScript expression (promises awaited)."""
        result = self.browser.call("Runtime.evaluate", self.session, expression=expression,
                                   returnByValue=True, awaitPromise=True)
        self._collect()
        if "exceptionDetails" in result:
            raise BrowserError(f"{expression!r}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression, timeout=30.0, interval=0.05):
        """Wait until a JavaScript expression is truthy; return its value."""
        deadline = time.monotonic() + timeout
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise BrowserError(f"{expression!r} still false after {timeout:g} s")
            time.sleep(interval)

    def close(self):
        """Close the tab (an open later tab keeps the earlier ones in the background, where
        Chromium draws no frames)."""
        self.browser.call("Target.closeTarget", targetId=self.target)

    def screenshot(self, path):
        """Save a PNG of the whole page (its full height) to ``path``.  The tab is brought to
        the front first: a background tab draws no frame, so a capture there never returns."""
        self.browser.call("Page.bringToFront", self.session)
        height = self.evaluate("Math.ceil(document.documentElement.scrollHeight)")
        width = self.evaluate("Math.ceil(document.documentElement.scrollWidth)")
        data = self.browser.call("Page.captureScreenshot", self.session, format="png",
                                 captureBeyondViewport=True,
                                 clip={"x": 0, "y": 0, "width": width, "height": height,
                                       "scale": 1})["data"]
        path = Path(path)
        path.write_bytes(base64.b64decode(data))
        return path
