"""The child process of an isolated component (see :mod:`cosim.isolate`).

``python -m cosim.isolate_child FD``: read the component plan from the socket ``FD``, build
the component through :data:`cosim.master.KINDS`, then answer the parent's calls until it
says close (or goes away). Errors the component raises on purpose (ExocosimError) go back to
the parent as messages; anything else too, with its type. A crash ends this process, which
the parent sees as the end of the socket, with the fault handler's stack on stderr.
"""

from __future__ import annotations

import faulthandler
import os
import pickle
import signal
import socket
import sys
from typing import Any

import numpy as np


def _die_with_parent() -> None:
    """Linux: the kernel kills this process when the parent dies."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _rebuild(cp: Any) -> Any:
    """A plan from :func:`cosim.isolate._portable`, with its block description rebuilt."""
    import dataclasses

    if not (isinstance(cp.block, tuple) and cp.block[:1] == ("portable",)):
        return cp
    from .blocks import describe_block, resolve_block_class

    _, (how, where, qualname), params, cwd = cp.block
    spec = f"{where}:{qualname}"
    cls = resolve_block_class(spec, cwd)
    return dataclasses.replace(cp, block=describe_block(cls, cls.Params(**params), cp.period_s))


def _make(cp: Any) -> Any:
    """The component of ``cp``, as the master would make it (FMUs and blocks without
    importing the master, which pulls in pandas)."""
    if cp.kind == "fmu":
        from .fmu import FMUComponent

        return FMUComponent.from_plan(cp)
    if cp.kind == "block":
        from .blocks import BlockComponent

        return BlockComponent.from_plan(cp)
    from .master import KINDS

    return KINDS[cp.kind](cp)


class _Server:
    """The child's side of the protocol of :mod:`cosim.isolate`: one request in flight."""

    def __init__(self, sock: socket.socket):
        from .isolate import _LEN, _TIME

        self.sock = sock
        self.comp: Any = None
        self.step: Any = None
        self.head = 1 + _LEN.size
        self.buf = bytearray(self.head + _TIME.size)

    def reply(self, kind: bytes, payload: bytes = b"") -> None:
        from .isolate import _LEN

        self.sock.sendall(kind + _LEN.pack(len(payload)) + payload)

    def fail(self, exc: BaseException) -> None:
        from .errors import ExocosimError, Terminated
        from .isolate import ERR

        msg = str(exc) if isinstance(exc, ExocosimError) else f"{type(exc).__name__}: {exc}"
        info = {"message": msg, "type": type(exc).__name__}
        if isinstance(exc, Terminated):
            info.update(terminated=(exc.component, exc.time, exc.target),
                        y=self.comp.y.tolist())
        self.reply(ERR, pickle.dumps(info))

    def receive(self) -> tuple[bytes, int, int] | None:
        """The next request into ``buf``: (kind, payload length, bytes read so far)."""
        from .isolate import _LEN

        view = memoryview(self.buf)
        got = self.sock.recv_into(view)
        while 0 < got < self.head:
            k = self.sock.recv_into(view[got:])
            got = got + k if k else 0
        if got == 0:
            return None
        return bytes(self.buf[:1]), _LEN.unpack_from(self.buf, 1)[0], got

    def run(self) -> None:
        from .isolate import _TIME, OK, STEP, recv_exact

        while True:
            request = self.receive()
            if request is None:
                return
            kind, n, got = request
            if kind == STEP:  # the hot path: the inputs land in the component's u
                view = memoryview(self.buf)
                while got < self.head + n:
                    k = self.sock.recv_into(view[got:])
                    if k == 0:
                        return
                    got += k
                t, dt = _TIME.unpack_from(self.buf, self.head)
                self.u[:] = self.u_in
                try:
                    self.step(t, dt)
                except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
                    self.fail(exc)
                    continue
                self.y_out[:] = self.y_bytes
                self.sock.sendall(self.out)
                continue
            have = bytes(self.buf[self.head:got])
            payload = have + (recv_exact(self.sock, n - len(have)) or b"" if n > len(have)
                              else b"")
            try:
                out = self.handle(kind, payload)
            except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
                self.fail(exc)
                continue
            self.reply(OK, pickle.dumps(out))
            if out is _CLOSED:
                return

    def handle(self, kind: bytes, payload: bytes) -> Any:
        from .isolate import _LEN, _TIME, CLOSE, CONNECT, INIT, OK, SELECT, SET, SETUP

        comp = self.comp
        if kind == SETUP:
            setup = pickle.loads(payload)
            sys.path[:] = setup["path"]
            os.chdir(setup["cwd"])
            comp = self.comp = _make(_rebuild(setup["plan"]))
            return {"output_names": list(comp.output_names),
                    "input_names": list(comp.input_names), "backend": comp.backend,
                    "y": comp.y.tolist(), "u": comp.u.tolist()}
        if kind == CONNECT:
            order = comp.connect_inputs(pickle.loads(payload))
            self.u = comp.u
            self.buf = bytearray(1 + _LEN.size + _TIME.size + 8 * len(comp.u))
            self.u_in = np.frombuffer(self.buf, dtype="<f8", count=len(comp.u),
                                      offset=1 + _LEN.size + _TIME.size)
            return {"order": list(order), "u": comp.u.tolist()}
        if kind == SELECT:
            comp.select_outputs(pickle.loads(payload))
            return None
        if kind == INIT:
            comp.u[:] = np.frombuffer(payload, dtype="<f8")
            comp.initialize()
            self.step = comp.stepper()
            self.out = bytearray(1 + 8 * len(comp.y))
            self.out[0] = OK[0]
            self.y_out = memoryview(self.out)[1:]
            self.y_bytes = memoryview(comp.y).cast("B")
            return comp.y.tolist()
        if kind == SET:
            comp.set_value(*pickle.loads(payload))
            return None
        if kind == CLOSE:
            if comp is not None:
                comp.close()
            return _CLOSED
        raise RuntimeError(f"unknown request {kind!r}")


#: the answer to a close request (the child then exits)
_CLOSED = "closed"


def serve(sock: socket.socket) -> None:
    _Server(sock).run()


def main() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the run, then closes us
    faulthandler.enable(sys.stderr, all_threads=False)
    _die_with_parent()
    sock = socket.socket(fileno=int(sys.argv[1]))
    try:
        serve(sock)
    finally:
        sock.close()
    sys.stderr.flush()
    os._exit(0)  # no interpreter teardown: the component's libraries may not survive it


if __name__ == "__main__":
    main()
