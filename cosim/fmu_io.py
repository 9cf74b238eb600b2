"""Batched, typed value transfer between an FMU and a float64 buffer (the master's signals).

A :class:`TypedIO` covers the variables of one direction (inputs set, or outputs read) of one
FMU instance, each at its position in the buffer (:meth:`cosim.fmu_info.FMUInfo.signals`
orders them: the float64 type first, then one run per other type). There is one FMI call per
type per step. A float64 run at consecutive positions is transferred straight from or into
the buffer (zero copy); every other run goes through its own preallocated C buffer, converted
to and from float64 by numpy. The outputs read can be a subset of the buffer (the master reads
only the outputs that are connected or recorded).
A system of Real signals only has no typed run, and the stepper then costs what it did before
typed signals existed.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import FMUError
from .signal_types import EXACT_INT


@dataclass
class _Run:
    type: str
    sel: Any  # slice or index array of the run's positions in the buffer
    n: int
    vr: Any
    nvr: int
    fn: Any  # raw ctypes function, restype int, no argtypes
    fname: str
    args: tuple | None = None
    view: np.ndarray | None = None  # numpy view of the C buffer (typed runs)


def raw_function(dll: Any, name: str) -> Any:
    """A fresh function pointer of ``name`` without argtypes (fmpy's argtype conversion costs
    about 1.4 us per call); arguments are converted once by the caller."""
    fn = dll[name]  # a new function object: fmpy's argtypes stay on its own
    fn.restype = ctypes.c_int
    fn.argtypes = None
    return fn


class TypedIO:
    """The transfers of ``names`` of one FMU, in direction ``"get"`` or ``"set"``; name ``i``
    is at ``positions[i]`` of the buffer (default: at ``i``)."""

    def __init__(self, comp: Any, names: list[str], direction: str,
                 positions: list[int] | None = None):
        self.comp = comp
        self.names = list(names)
        self.positions = list(range(len(names))) if positions is None else list(positions)
        self.direction = direction
        table = comp.calls
        self.runs: list[_Run] = []
        variables = comp.info.variables
        by_type: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            by_type.setdefault(variables[n].type, []).append(i)
        for type_, idx in by_type.items():
            pos = [self.positions[i] for i in idx]
            contiguous = pos == list(range(pos[0], pos[0] + len(pos)))
            sel = slice(pos[0], pos[0] + len(pos)) if contiguous else np.array(pos, np.intp)
            vrs = [variables[names[i]].vr for i in idx if variables[names[i]].index == 0]
            call = table.TYPES[type_]
            fname = call.get if direction == "get" else call.set
            self.runs.append(_Run(type_, sel, len(pos), (ctypes.c_uint32 * len(vrs))(*vrs),
                                  len(vrs), raw_function(comp.fmu.dll, fname), fname))
        self.float_run = next((r for r in self.runs if r.type == table.FLOAT64
                               and isinstance(r.sel, slice)), None)
        self.typed = [r for r in self.runs if r is not self.float_run]

    def bind(self, buf: np.ndarray) -> None:
        """Transfer from or into ``buf`` (float64, C-contiguous, one slot per name)."""
        if buf.ndim != 1 or buf.dtype != np.float64 or not buf.flags.c_contiguous \
                or (self.positions and buf.shape[0] <= max(self.positions)):
            raise ValueError(f"{self.comp.name}: buffer must be contiguous float64 holding "
                             f"{len(self.names)} values")
        self.buf = buf
        io_args, c = self.comp.calls.io_args, self.comp.c
        for run in self.runs:
            ctype = self.comp.calls.TYPES[run.type].ctype
            if run is self.float_run:
                ptr = buf[run.sel].ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            else:
                cbuf = (ctype * run.n)()
                run.view = np.ctypeslib.as_array(cbuf)
                run.view[:] = buf[run.sel]
                ptr = cbuf
            run.args = io_args(c, run.vr, run.nvr, ptr, run.n)

    @property
    def float_args(self) -> tuple | None:
        return None if self.float_run is None else self.float_run.args

    def typed_pull(self) -> Callable[[float], None] | None:
        """A function reading every non-float64 run into the buffer (None if there is none)."""
        if not self.typed:
            return None
        runs = [(r.fn, r.args, r.view, r.sel, r.fname, r.type in ("Int64", "UInt64"))
                for r in self.typed]
        buf, check = self.buf, self.comp.check
        name, names, positions = self.comp.name, self.names, self.positions

        def pull(t: float) -> None:
            for fn, args, view, sel, fname, wide in runs:
                s = fn(*args)
                if s > 1:
                    check(s, fname, t)
                if wide and (view.max() > EXACT_INT or view.min() < -EXACT_INT):
                    i = int(np.argmax(np.abs(view.astype(float))))
                    at = np.arange(len(buf))[sel][i]
                    raise FMUError(name, fname, 3, t, f"'{names[positions.index(at)]}' = "
                                   f"{view[i]} is beyond "
                                   "2**53 in magnitude, which the float64 signal vector cannot "
                                   "carry exactly")
                buf[sel] = view
        return pull

    def typed_push(self) -> Callable[[float], None] | None:
        """A function setting every non-float64 run from the buffer (None if there is none)."""
        if not self.typed:
            return None
        runs = [(r.fn, r.args, r.view, r.sel, r.fname) for r in self.typed]
        buf, check = self.buf, self.comp.check

        def push(t: float) -> None:
            for fn, args, view, sel, fname in runs:
                view[:] = buf[sel]
                s = fn(*args)
                if s > 1:
                    check(s, fname, t)
        return push

    def transfer(self, t: float) -> None:
        """Every run once (outside the hot path: initialization, tests)."""
        if self.float_run is not None:
            s = self.float_run.fn(*self.float_run.args)
            if s > 1:
                self.comp.check(s, self.float_run.fname, t)
        fn = self.typed_pull() if self.direction == "get" else self.typed_push()
        if fn is not None:
            fn(t)
