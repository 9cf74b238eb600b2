"""A component in a child process (``isolate: true``): a crashing or hanging third-party FMU
ends its run with a message instead of taking the master down.

:class:`IsolatedComponent` implements :class:`cosim.component.Component` in the master's
process and forwards every call to the real component (any other kind of
:data:`cosim.master.KINDS`), which :mod:`cosim.isolate_child` builds and runs in a child
Python process. They talk over a socket pair: per step the parent sends ``t``, ``dt`` and the
inputs as raw float64 and reads the outputs back (measured by ``benchmarks/bench_isolate.py``).

What the parent does when the child misbehaves:

* the child dies (segfault, abort, ``os._exit``): the step raises
  :class:`IsolatedComponentError` with the signal or exit status and the last lines of the
  child's stderr (Python's fault handler prints the child's stack there);
* the child does not answer within the step timeout, or within the grace time after Ctrl-C,
  SIGTERM or the run's timeout: the child is killed and the step raises, naming the call and
  the time (``error_kind`` ``interrupted``/``terminated`` when a stop was asked for);
* the child raises an ExocosimError (an FMU status, a block error): it is raised again here
  with the same message; an FMU that asks to stop (:class:`~cosim.errors.Terminated`) stops
  the run as it would in the master's process.

The child ignores Ctrl-C (the terminal sends it to the whole process group; the master stops
at the tick boundary and then closes the child) and is killed by the kernel if the master
dies (``PR_SET_PDEATHSIG`` on Linux).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import interrupts
from .errors import ComponentError, Terminated

#: how long the child may take to start and build its component
START_TIMEOUT_S = 120.0
#: poll interval while waiting for the child (checks stop requests in between)
POLL_MS = 100

# message kinds (one byte) and the framing of the setup messages
SETUP, CONNECT, SELECT, INIT, STEP, SET, CLOSE = b"P", b"C", b"O", b"I", b"S", b"V", b"X"
OK, ERR = b"K", b"E"
_LEN = struct.Struct("<I")
_TIME = struct.Struct("<dd")


class IsolatedComponentError(ComponentError):
    """The child process of an isolated component crashed, hung or failed."""

    def __init__(self, message: str, kind: str | None = None):
        super().__init__(message)
        self.kind = kind


def send_msg(sock: socket.socket, kind: bytes, payload: bytes = b"") -> None:
    sock.sendall(kind + _LEN.pack(len(payload)) + payload)


def recv_exact(sock: socket.socket, n: int, into: memoryview | None = None) -> bytes | None:
    """``n`` bytes (into ``into`` if given); None at end of file."""
    buf = into if into is not None else memoryview(bytearray(n))
    got = 0
    while got < n:
        k = sock.recv_into(buf[got:], n - got)
        if k == 0:
            return None
        got += k
    return buf.tobytes() if into is None else b""


class IsolatedComponent:
    """A component run by a child process; the master sees an ordinary component."""

    def __init__(self, name: str, kind: str):
        self.name = name
        self.kind = kind
        self.output_names: list[str] = []
        self.input_names: list[str] = []
        self.u = np.zeros(0)
        self.y = np.zeros(0)
        self.backend: str | None = None
        self.proc: subprocess.Popen | None = None
        self.sock: socket.socket | None = None
        self._stderr: Any = None
        self._t = 0.0  # time of the call in progress, for messages

    @classmethod
    def from_plan(cls, cp: Any) -> IsolatedComponent:
        comp = cls(cp.name, cp.kind)
        try:
            comp._start(cp)
        except BaseException:
            comp.close()
            raise
        return comp

    # -- process -----------------------------------------------------------------------------
    def _start(self, cp: Any) -> None:
        parent, child = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        self._stderr = tempfile.TemporaryFile(prefix=f"exocosim-{self.name}-stderr-")
        env = dict(os.environ)
        paths = [p for p in sys.path if p] + [os.getcwd()]
        env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "cosim.isolate_child", str(child.fileno())],
                pass_fds=(child.fileno(),), stdin=subprocess.DEVNULL, stdout=self._stderr,
                stderr=self._stderr, env=env)
        finally:
            child.close()
        self.sock = parent
        payload = pickle.dumps({"plan": _portable(cp), "path": sys.path, "cwd": os.getcwd()})
        send_msg(parent, SETUP, payload)
        info = self._reply_obj("starting", START_TIMEOUT_S)
        self.output_names = info["output_names"]
        self.input_names = info["input_names"]
        self.backend = info["backend"]
        self.y = np.array(info["y"], dtype=float)
        self.u = np.array(info["u"], dtype=float)

    def _reply_obj(self, call: str, timeout_s: float | None = None) -> Any:
        kind = self._wait_kind(call, timeout_s)
        (n,) = _LEN.unpack(self._read(_LEN.size, call))
        payload = self._read(n, call)
        if kind == ERR:
            self._raise_child_error(payload)
        return pickle.loads(payload)

    def _read(self, n: int, call: str) -> bytes:
        data = recv_exact(self.sock, n)
        if data is None:
            self._died(call)
        return data

    def _wait_kind(self, call: str, timeout_s: float | None = None) -> bytes:
        """Wait for the first byte of the child's answer, watching for stops and timeouts.
        (``call`` "step" is named with the time of the step in messages.)"""
        start = None
        poller = self._poller
        while True:
            if poller.poll(POLL_MS):
                b = self.sock.recv(1)
                if not b:
                    self._died(call)
                return b
            start = self._waited(call, start, timeout_s)

    def _label(self, call: str) -> str:
        return f"its step from t = {self._t:.6g} s" if call == "step" else call

    @property
    def _poller(self) -> Any:
        p = getattr(self, "_poll", None)
        if p is None:
            p = self._poll = select.poll()
            p.register(self.sock, select.POLLIN | select.POLLHUP | select.POLLERR)
        return p

    def _died(self, call: str) -> None:
        code = self.proc.wait(timeout=10) if self.proc is not None else None
        how = (f"was killed by {signal.Signals(-code).name}" if code is not None and code < 0
               else f"exited with status {code}")
        tail = self._stderr_tail()
        raise IsolatedComponentError(
            f"component '{self.name}' (isolated): its process {how} during "
            f"{self._label(call)}"
            + (f"; its last output: {tail}" if tail else ""))

    def _stderr_tail(self, lines: int = 4) -> str:
        """What the child said last: the fault handler's error and innermost frame if it
        crashed, else its last lines."""
        if self._stderr is None:
            return ""
        self._stderr.seek(0)
        text = [x.strip() for x in self._stderr.read().decode("utf-8", "replace").splitlines()
                if x.strip()]
        fatal = [i for i, x in enumerate(text) if x.startswith("Fatal Python error")]
        if fatal:
            i = fatal[-1]
            frames = [x for x in text[i:] if x.startswith("File ")]
            return text[i] + (f"; innermost: {frames[0]}" if frames else "")
        return " | ".join(x for x in text[-lines:] if not x.startswith("Extension modules"))

    def _raise_child_error(self, payload: bytes) -> None:
        info = pickle.loads(payload)
        if "terminated" in info:  # the FMU asked to stop: its outputs are those there
            self.y[:] = info["y"]
            raise Terminated(*info["terminated"])
        raise IsolatedComponentError(info["message"], info.get("kind"))

    def _kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=10)

    # -- the Component protocol ---------------------------------------------------------------
    def connect_inputs(self, names: list[str]) -> list[str]:
        send_msg(self.sock, CONNECT, pickle.dumps(names))
        info = self._reply_obj("connect_inputs")
        self.input_names = info["order"]
        self.u = np.array(info["u"], dtype=float)
        self._step_in = bytearray(_TIME.size + 8 * len(self.u))
        return list(self.input_names)

    def select_outputs(self, names: list[str]) -> None:
        send_msg(self.sock, SELECT, pickle.dumps(names))
        self._reply_obj("select_outputs")

    def bind_outputs(self, view: np.ndarray) -> None:
        view[:] = self.y
        self.y = view

    def bind_inputs(self, view: np.ndarray) -> bool:
        return False  # the master gathers into u; u is sent with each step

    def initialize(self) -> None:
        send_msg(self.sock, INIT, self.u.astype("<f8").tobytes())
        self.y[:] = self._reply_obj("initialize")

    def stepper(self) -> Callable[[float, float], None]:
        """One request (kind, length, t, dt, inputs) and one reply (kind, outputs) per step,
        both in preallocated buffers, one ``sendall`` and usually one ``recv_into``; the
        socket's receive timeout (``SO_RCVTIMEO``) wakes the wait to look at stop requests."""
        sock, u = self.sock, self.u
        n_out = 8 * len(self.y)
        frame = bytearray(1 + _LEN.size + _TIME.size + 8 * len(u))
        frame[:1 + _LEN.size] = STEP + _LEN.pack(len(frame) - 1 - _LEN.size)
        fv = memoryview(frame)
        off = 1 + _LEN.size + _TIME.size
        reply = bytearray(1 + n_out)
        rv = memoryview(reply)
        y_bytes = memoryview(self.y).cast("B")
        u_bytes = memoryview(u).cast("B")
        pack_into = _TIME.pack_into
        recv_into, sendall = sock.recv_into, sock.sendall
        ok = OK[0]
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO,
                        struct.pack("ll", 0, POLL_MS * 1000))
        waited = self._waited

        def step(t: float, dt: float) -> None:
            self._t = t
            pack_into(frame, 1 + _LEN.size, t, dt)
            fv[off:] = u_bytes
            sendall(frame)
            got = 0
            start = None
            while got < 1 + n_out:
                try:
                    k = recv_into(rv[got:])
                except BlockingIOError:  # the receive timeout: a stop, or a hung child?
                    start = waited("step", start)
                    continue
                if k == 0:
                    self._died("step")
                got += k
                if reply[0] != ok:
                    self._step_failed(reply, got)
            y_bytes[:] = rv[1:]

        return step

    def _waited(self, call: str, start: float | None, timeout_s: float | None = None
                ) -> float:
        """Between two polls of the socket: end the child if a stop was asked for long enough
        ago, or the wait is longer than ``timeout_s`` (default: the step timeout). Returns
        when the wait began."""
        now = time.monotonic()
        start = now if start is None else start
        stop = interrupts.current()
        if stop is not None and stop.flag[0] and now - max(stop.requested_at, start) > (
                stop.grace_s * 0.5):
            self._kill()
            raise IsolatedComponentError(
                f"{stop.reason}: component '{self.name}' (isolated) did not return from "
                f"{self._label(call)} within {stop.grace_s * 0.5:g} s; its process was ended",
                stop.kind)
        limit = timeout_s if timeout_s is not None else (
            stop.step_timeout_s if stop is not None else None)
        if limit is not None and now - start > limit:
            self._kill()
            raise IsolatedComponentError(
                f"component '{self.name}' (isolated) did not return from {self._label(call)} "
                f"within {limit:g} s; its process was ended", "timeout")
        return start

    def _step_failed(self, reply: bytearray, got: int) -> None:
        """The reply to a step is an error (or a stop): read the rest of it and raise."""
        if reply[0] != ERR[0]:
            raise IsolatedComponentError(f"component '{self.name}': bad reply {reply[:1]!r}")
        head = bytes(reply[1:got])
        while len(head) < _LEN.size:
            head += self._read(_LEN.size - len(head), "step")
        (n,) = _LEN.unpack(head[:_LEN.size])
        payload = head[_LEN.size:]
        if len(payload) < n:
            payload += self._read(n - len(payload), "step")
        self._raise_child_error(payload)

    def set_value(self, name: str, value: Any) -> None:
        send_msg(self.sock, SET, pickle.dumps((name, value)))
        self._reply_obj(f"set_value({name})")

    def close(self) -> None:
        """Ask the child to close its component and exit; kill it if it does not."""
        try:
            if self.sock is not None and self.proc is not None and self.proc.poll() is None:
                with contextlib.suppress(OSError, IsolatedComponentError):
                    send_msg(self.sock, CLOSE)
                    self._reply_obj("close", timeout_s=10.0)
            if self.proc is not None:
                try:
                    self.proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    self._kill()
        finally:
            if self.sock is not None:
                self.sock.close()
                self.sock = None
            if self._stderr is not None:
                self._stderr.close()
                self._stderr = None


def _portable(cp: Any) -> Any:
    """The component plan, with a block class from a file replaced by how to load it again
    (such classes live in a module the child cannot import by name)."""
    import dataclasses

    desc = cp.block
    if desc is None:
        return cp
    cls = desc.block_class
    module = sys.modules.get(cls.__module__)
    if cls.__module__.startswith("exocosim_user_") and module is not None:
        ref = ("file", getattr(module, "__file__", ""), cls.__qualname__)
    else:
        ref = ("module", cls.__module__, cls.__qualname__)
    params = {k: getattr(desc.params, k) for k in desc.params.model_fields_set}
    return dataclasses.replace(cp, block=("portable", ref, params, Path.cwd()))
