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


def serve(sock: socket.socket) -> None:
    from .errors import Terminated
    from .isolate import (
        _LEN,
        _TIME,
        CLOSE,
        CONNECT,
        ERR,
        INIT,
        OK,
        SELECT,
        SET,
        SETUP,
        STEP,
        recv_exact,
    )

    comp = None
    step = None
    u_view = None
    n_in = 0
    buf = bytearray(_TIME.size)  # a step request: t, dt, inputs

    def reply(kind: bytes, payload: bytes = b"") -> None:
        sock.sendall(kind + _LEN.pack(len(payload)) + payload)

    def fail(exc: BaseException) -> None:
        from .errors import ExocosimError

        msg = str(exc) if isinstance(exc, ExocosimError) else f"{type(exc).__name__}: {exc}"
        info = {"message": msg, "type": type(exc).__name__}
        if isinstance(exc, Terminated):
            info.update(terminated=(exc.component, exc.time, exc.target), y=comp.y.tolist())
        reply(ERR, pickle.dumps(info))

    while True:
        head = recv_exact(sock, 1 + _LEN.size)
        if head is None:
            break
        kind, (n,) = head[:1], _LEN.unpack(head[1:])
        if kind == STEP:
            recv_exact(sock, n, into=memoryview(buf)[:n])
            t, dt = _TIME.unpack_from(buf, 0)
            u_view[:] = np.frombuffer(buf, dtype="<f8", count=n_in, offset=_TIME.size)
            try:
                step(t, dt)
            except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
                fail(exc)
                continue
            sock.sendall(OK + comp.y.tobytes())
            continue
        payload = recv_exact(sock, n) if n else b""
        try:
            if kind == SETUP:
                setup = pickle.loads(payload)
                sys.path[:] = setup["path"]
                os.chdir(setup["cwd"])
                cp = _rebuild(setup["plan"])
                comp = _make(cp)
                out = {"output_names": list(comp.output_names),
                       "input_names": list(comp.input_names), "backend": comp.backend,
                       "y": comp.y.tolist(), "u": comp.u.tolist()}
            elif kind == CONNECT:
                order = comp.connect_inputs(pickle.loads(payload))
                n_in = len(comp.u)
                u_view = comp.u
                buf = bytearray(_TIME.size + 8 * n_in)
                out = {"order": list(order), "u": comp.u.tolist()}
            elif kind == SELECT:
                comp.select_outputs(pickle.loads(payload))
                out = None
            elif kind == INIT:
                comp.u[:] = np.frombuffer(payload, dtype="<f8")
                comp.initialize()
                step = comp.stepper()
                out = comp.y.tolist()
            elif kind == SET:
                comp.set_value(*pickle.loads(payload))
                out = None
            elif kind == CLOSE:
                comp.close()
                reply(OK, pickle.dumps(None))
                break
            else:
                raise RuntimeError(f"unknown request {kind!r}")
        except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
            fail(exc)
            continue
        reply(OK, pickle.dumps(out))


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
