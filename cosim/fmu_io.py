"""Batched, typed value transfer between an FMU and a float64 buffer (the master's signals).

A :class:`TypedIO` covers the variables of one direction (inputs set, or outputs read) of one
FMU instance, in buffer order (:meth:`cosim.fmu_info.FMUInfo.signals`: the float64 type
first, then one contiguous run per other type). The float64 run is transferred straight from
or into the buffer (zero copy); every other type goes through its own preallocated C buffer
with its own FMI call (one call per type per step), converted to and from float64 by numpy.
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
    start: int
    stop: int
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
    """The transfers of ``names`` (in buffer order) of one FMU, in direction ``"get"`` or
    ``"set"``."""

    def __init__(self, comp: Any, names: list[str], direction: str):
        self.comp = comp
        self.names = list(names)
        self.direction = direction
        table = comp.calls
        self.runs: list[_Run] = []
        variables = comp.info.variables
        i = 0
        while i < len(names):
            type_ = variables[names[i]].type
            j = i
            while j < len(names) and variables[names[j]].type == type_:
                j += 1
            vrs = [variables[n].vr for n in names[i:j] if variables[n].index == 0]
            call = table.TYPES[type_]
            fname = call.get if direction == "get" else call.set
            self.runs.append(_Run(type_, i, j, (ctypes.c_uint32 * len(vrs))(*vrs), len(vrs),
                                  raw_function(comp.fmu.dll, fname), fname))
            i = j
        self.float_run = (self.runs[0] if self.runs and self.runs[0].type == table.FLOAT64
                          else None)
        self.typed = [r for r in self.runs if r is not self.float_run]

    def bind(self, buf: np.ndarray) -> None:
        """Transfer from or into ``buf`` (float64, C-contiguous, one slot per name)."""
        if buf.shape != (len(self.names),) or buf.dtype != np.float64 \
                or not buf.flags.c_contiguous:
            raise ValueError(f"{self.comp.name}: buffer must be contiguous float64 of shape "
                             f"({len(self.names)},)")
        self.buf = buf
        io_args, c = self.comp.calls.io_args, self.comp.c
        for run in self.runs:
            n = run.stop - run.start
            ctype = self.comp.calls.TYPES[run.type].ctype
            if run is self.float_run:
                ptr = buf[run.start:run.stop].ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            else:
                cbuf = (ctype * n)()
                run.view = np.ctypeslib.as_array(cbuf)
                run.view[:] = buf[run.start:run.stop]
                ptr = cbuf
            run.args = io_args(c, run.vr, run.nvr, ptr, n)

    @property
    def float_args(self) -> tuple | None:
        return None if self.float_run is None else self.float_run.args

    def typed_pull(self) -> Callable[[float], None] | None:
        """A function reading every non-float64 run into the buffer (None if there is none)."""
        if not self.typed:
            return None
        runs = [(r.fn, r.args, r.view, r.start, r.stop, r.fname,
                 r.type in ("Int64", "UInt64")) for r in self.typed]
        buf, check = self.buf, self.comp.check
        name, names = self.comp.name, self.names

        def pull(t: float) -> None:
            for fn, args, view, a, b, fname, wide in runs:
                s = fn(*args)
                if s > 1:
                    check(s, fname, t)
                if wide and (view.max() > EXACT_INT or view.min() < -EXACT_INT):
                    i = int(np.argmax(np.abs(view.astype(float))))
                    raise FMUError(name, fname, 3, t, f"'{names[a + i]}' = {view[i]} is beyond "
                                   "2**53 in magnitude, which the float64 signal vector cannot "
                                   "carry exactly")
                buf[a:b] = view
        return pull

    def typed_push(self) -> Callable[[float], None] | None:
        """A function setting every non-float64 run from the buffer (None if there is none)."""
        if not self.typed:
            return None
        runs = [(r.fn, r.args, r.view, r.start, r.stop, r.fname) for r in self.typed]
        buf, check = self.buf, self.comp.check

        def push(t: float) -> None:
            for fn, args, view, a, b, fname in runs:
                view[:] = buf[a:b]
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
