"""Stopping a run on purpose: Ctrl-C and SIGTERM at the tick boundary, a wall-clock timeout,
and a watchdog for component calls that do not return.

Ctrl-C that lands inside a component (a pythonfmu FMU runs its Python in this interpreter)
would surface as an FMU failure (``fmi2DoStep returned Discard``). So while a run is guarded
(:func:`guard`), SIGINT and SIGTERM only *request* a stop (:class:`Stop`); the master looks at
the request once per tick and stops there, keeping every complete tick. A second Ctrl-C
raises ``KeyboardInterrupt`` at once.

A signal handler written in Python runs only when the main thread executes Python, so a C FMU
that never returns would hold off Ctrl-C for ever. The watchdog thread therefore learns of
signals from the C level (``signal.set_wakeup_fd``) and watches the master's progress (the
component index and tick it publishes in :attr:`Stop.where`). It declares a *hang* when

* a stop was requested (signal or timeout) and the master did not reach a tick boundary within
  ``grace_s``; or
* one component call did not return within ``step_timeout_s``.

A hang is reported with the component, the C function it is blocked in (read from the main
thread's innermost Python frame) and the simulated time, and handed to ``on_hang``, which
writes the results kept so far (the command line then ends the process: the call cannot be
cancelled from Python). A component run in a child process (``isolate: true``) handles its own
hangs by ending the child, so the watchdog leaves it to it for longer.
"""

from __future__ import annotations

import contextlib
import ctypes
import linecache
import logging
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

log = logging.getLogger(__name__)

#: exit status of the command line for each kind of stop
EXIT_CODES = {"interrupted": 130, "terminated": 143}

_CURRENT: list[Stop] = []


@dataclass
class Stop:
    """A request to stop at the next tick boundary, and where the master is."""

    #: hot path: the master stops when ``flag[0]`` is non-zero
    flag: list[int] = field(default_factory=lambda: [0])
    kind: str | None = None  # "interrupted", "terminated", "timeout"
    reason: str | None = None
    requested_at: float | None = None
    #: written by the master: [index of the component being called, tick]
    where: list[int] = field(default_factory=lambda: [-1, -1])
    #: names of the components in the master's order, and the step h (for messages)
    names: list[str] = field(default_factory=list)
    h: float = 0.0
    #: "build" (instantiating), "run" (tick loop), "finish" (writing results)
    phase: str = "build"
    #: the master reached a tick boundary after the request
    acknowledged: bool = False
    #: indices of components that guard their own calls (isolated ones)
    self_guarded: set[int] = field(default_factory=set)
    grace_s: float = 5.0
    step_timeout_s: float | None = None
    #: Ctrl-C seen by the Python handler (the watchdog requests a stop for it too)
    sigints: int = 0

    def request(self, kind: str, reason: str) -> None:
        """Ask the master to stop (the first request wins)."""
        if self.flag[0]:
            return
        self.kind, self.reason = kind, reason
        self.requested_at = time.monotonic()
        self.flag[0] = 1

    def component(self) -> str | None:
        i = self.where[0]
        return self.names[i] if 0 <= i < len(self.names) else None

    def time_s(self) -> float | None:
        return self.where[1] * self.h if self.where[1] >= 0 else None

    def message(self, t: float | None = None) -> str:
        """``interrupted by the user (SIGINT) at t = 0.05 s``."""
        t = self.time_s() if t is None else t
        at = "" if t is None else f" at t = {t:.6g} s"
        return f"{self.reason}{at}"


def current() -> Stop | None:
    """The stop request of the run being guarded in this process, if any."""
    return _CURRENT[-1] if _CURRENT else None


_SIGNALS = {signal.SIGINT: ("interrupted", "interrupted by the user (SIGINT)"),
            signal.SIGTERM: ("terminated", "terminated by SIGTERM")}


@contextlib.contextmanager
def guard(stop: Stop | None = None, *, timeout_s: float | None = None,
          step_timeout_s: float | None = None, grace_s: float = 5.0,
          on_hang: Callable[[str, Stop], None] | None = None) -> Iterator[Stop]:
    """Defer SIGINT and SIGTERM to the tick boundary and watch for hangs while the block runs.

    Signal handling needs the main thread; elsewhere (a Dask worker thread) only the timeout
    and the watchdog are active."""
    stop = stop or Stop()
    stop.grace_s, stop.step_timeout_s = grace_s, step_timeout_s
    main = threading.current_thread() is threading.main_thread()
    old: dict[int, object] = {}
    old_fd = None
    rfd = wfd = None
    if main:
        def handler(signum: int, frame: object) -> None:
            if signum == signal.SIGINT:
                stop.sigints += 1
                if stop.sigints > 1:
                    raise KeyboardInterrupt  # a second Ctrl-C: now
            stop.request(*_SIGNALS[signum])

        for sig in _SIGNALS:
            old[sig] = signal.signal(sig, handler)
        rfd, wfd = os.pipe()
        os.set_blocking(rfd, False)
        os.set_blocking(wfd, False)
        try:
            old_fd = signal.set_wakeup_fd(wfd, warn_on_full_buffer=False)
        except ValueError:
            old_fd = None
    dog = _Watchdog(stop, rfd, timeout_s, on_hang)
    dog.start()
    _CURRENT.append(stop)
    try:
        yield stop
    finally:
        _CURRENT.remove(stop)
        dog.stop()
        if main:
            with contextlib.suppress(ValueError):
                signal.set_wakeup_fd(-1 if old_fd is None else old_fd)
            for sig, h in old.items():
                signal.signal(sig, h)
            for fd in (rfd, wfd):
                os.close(fd)


class _Watchdog(threading.Thread):
    POLL_S = 0.05

    def __init__(self, stop: Stop, rfd: int | None, timeout_s: float | None,
                 on_hang: Callable[[str, Stop], None] | None):
        super().__init__(name="exocosim-watchdog", daemon=True)
        self.s = stop
        self.rfd = rfd
        self.deadline = time.monotonic() + timeout_s if timeout_s else None
        self.timeout_s = timeout_s
        self.on_hang = on_hang
        self.main = threading.main_thread().ident if rfd is not None else threading.get_ident()
        self._done = threading.Event()
        self.hung = False

    def stop(self) -> None:
        self._done.set()
        if self is not threading.current_thread():
            self.join(timeout=5)

    def run(self) -> None:
        import select

        s = self.s
        last, since = None, time.monotonic()
        while not self._done.is_set():
            if self.rfd is not None:
                ready, _, _ = select.select([self.rfd], [], [], self.POLL_S)
                if ready:
                    self._signals()
            else:
                self._done.wait(self.POLL_S)
            now = time.monotonic()
            if self.deadline is not None and now > self.deadline:
                s.request("timeout", f"stopped by the wall-clock timeout of "
                          f"{self.timeout_s:g} s")
            where = (s.where[0], s.where[1], s.phase)
            if where != last:
                last, since = where, now
            if s.phase == "finish" or s.acknowledged:
                continue
            patience = s.grace_s * (3 if s.where[0] in s.self_guarded else 1)
            stuck = now - since
            if s.flag[0] and now - s.requested_at > patience and stuck > patience:
                self._hang(f"{s.reason}, but", patience)
                return
            if (s.step_timeout_s is not None and s.phase == "run"
                    and stuck > s.step_timeout_s * (1.5 if s.where[0] in s.self_guarded else 1)):
                s.request("timeout", f"step timeout of {s.step_timeout_s:g} s")
                self._hang("step timeout:", s.step_timeout_s)
                return

    def _signals(self) -> None:
        try:
            data = os.read(self.rfd, 64)
        except BlockingIOError:
            return
        for b in data:
            if b in _SIGNALS:
                self.s.request(*_SIGNALS[b])  # also when Python handlers cannot run

    def _hang(self, lead: str, waited_s: float) -> None:
        self.hung = True
        s = self.s
        comp = s.component()
        what = f"component '{comp}'" if comp else "the run"
        call = blocked_call(self.main)
        t = s.time_s()
        phase = "while instantiating" if s.phase == "build" else (
            f"in its step from t = {t:.6g} s" if t is not None else "")
        msg = (f"{lead} {what} did not return from {call or 'its call'} {phase} within "
               f"{waited_s:g} s").replace("  ", " ")
        log.error("%s", msg)
        if self.on_hang is not None:
            self.on_hang(msg, s)


_CALLED = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\s*\(")


def blocked_call(thread_id: int | None) -> str | None:
    """The C function the thread is blocked in, read from its innermost Python frame (a
    ctypes function it calls on the current line), else ``function (file:line)``."""
    if thread_id is None:
        return None
    frame = sys._current_frames().get(thread_id)
    if frame is None:
        return None
    line = linecache.getline(frame.f_code.co_filename, frame.f_lineno)
    scope = {**frame.f_globals, **frame.f_locals}
    for name in _CALLED.findall(line):
        fn = scope.get(name)
        if isinstance(fn, ctypes._CFuncPtr):
            return getattr(fn, "__name__", name)
    return (f"{frame.f_code.co_name} ({os.path.basename(frame.f_code.co_filename)}:"
            f"{frame.f_lineno})")
