"""Compiled fast paths for blocks and models: loading numba kernel modules, choosing a
backend and keeping it across copies, in one place for controllers/, planners/ and plant/.

A block or model with a compiled step keeps its reference implementation (numpy or plain
Python) beside it and takes a ``backend`` parameter: ``"auto"`` (compiled when numba imports
and compiles, else the reference with one logged warning), the reference's name, or
``"numba"`` (an error when numba cannot be used). Importing a kernel module compiles its
kernels or loads them from numba's cache; that happens once per process, at construction
(``Master.build``, never ``validate``), never inside a step. The numba intrinsics shared by
the kernels are in :mod:`cosim.kernels_numba`.

:class:`CompiledBackend` is the one mechanism: a class names its kernel module and reference,
calls :meth:`CompiledBackend.use_backend` once, and finds the module in ``self._nb`` (None:
the reference runs) and the choice in ``self.backend``; copies and pickles drop the module
(and the closures named in ``KERNEL_STATE``) and load them again.

What the backends promise: the same inputs and backend give identical bytes; the compiled and
the reference step agree to rounding (1e-12 relative where the computation is
well-conditioned), not bit for bit, because the reference's sums run through BLAS and its
``exp`` through numpy's SIMD code, which round as the CPU and library choose. Where a step
amplifies rounding (the SVR's recursive inverse, cond(Pi) ~ 3e5), the tests bound the
difference by the effect of a one-ulp change of the inputs instead.
"""

from __future__ import annotations

import importlib
import logging
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any, ClassVar

log = logging.getLogger(__name__)

#: per kernel module: {"module": ...} once imported, {"error": ...} if it failed
_kernels: dict[str, dict[str, Any]] = {}


def load_kernels(module: str, prepare: Callable[[ModuleType], None] | None = None
                 ) -> ModuleType | None:
    """Import the kernel module ``module`` once per process, then run ``prepare(module)``
    (warm-up steps, rounding checks). Returns None when numba is missing or the import or
    ``prepare`` fails; the error is kept for :func:`kernel_error`."""
    state = _kernels.setdefault(module, {})
    if not state:
        t0 = time.perf_counter()
        try:
            state["module"] = importlib.import_module(module)
            if prepare is not None:  # may build objects that resolve this module again
                prepare(state["module"])
        except Exception as err:  # noqa: BLE001 - numba missing, broken, or failing to compile
            state.clear()
            state["error"] = err
        else:
            log.info("%s: numba kernels compiled or loaded from the cache in %.2f s", module,
                     time.perf_counter() - t0)
    return state.get("module")


def kernel_error(module: str) -> BaseException | None:
    """Why :func:`load_kernels` returned None for ``module`` (None if it did not)."""
    return _kernels.get(module, {}).get("error")


def resolve_backend(backend: str, module: str, where: str, *, reference: str = "numpy",
                    unsupported: str = "", error: type[Exception] = ValueError,
                    unavailable: type[Exception] = ImportError,
                    prepare: Callable[[ModuleType], None] | None = None) -> ModuleType | None:
    """The kernel module for ``backend`` ("auto", ``reference`` or "numba"), or None for the
    reference implementation.

    ``unsupported`` names what in the configuration the kernels do not cover (empty: they
    cover everything); "numba" then raises ``error``, "auto" takes the reference. "numba"
    raises ``unavailable`` when numba cannot be used; "auto" then logs one warning.
    """
    if backend not in ("auto", reference, "numba"):
        raise error(f"{where}: backend must be 'auto', '{reference}' or 'numba', "
                    f"found {backend!r}")
    if backend == reference:
        return None
    if unsupported:
        if backend == "numba":
            raise error(f"{where}: backend 'numba' does not cover {unsupported}; use "
                        f"backend '{reference}' or 'auto'")
        return None
    mod = load_kernels(module, prepare)
    if mod is None:
        err = kernel_error(module)
        if backend == "numba":
            raise unavailable(f"{where}: backend 'numba' needs numba, which does not import "
                              f"or compile here ({err!r}); install numba or use backend "
                              f"'{reference}'")
        state = _kernels[module]
        if not state.get("warned"):
            state["warned"] = True
            log.warning("%s: numba does not import or compile (%r); using the %s "
                        "implementation", where, err, reference)
    return mod


class CompiledBackend:
    """Mixin: one compiled backend chosen per instance, kept across copies and pickles.

    Subclasses set :attr:`KERNELS` (the kernel module), :attr:`REFERENCE` (the name of the
    reference implementation), optionally :attr:`BACKEND_ERRORS` (the exceptions for a bad
    choice and for numba missing), :attr:`KERNEL_PREPARE` (a warm-up run once per process after
    the import) and :attr:`KERNEL_STATE` (attributes holding compiled closures; dropped when
    pickled and rebuilt by :meth:`kernels_loaded`).
    """

    KERNELS: ClassVar[str] = ""
    REFERENCE: ClassVar[str] = "numpy"
    BACKEND_ERRORS: ClassVar[tuple[type[Exception], type[Exception]]] = (ValueError,
                                                                         ImportError)
    KERNEL_PREPARE: ClassVar[Callable[[ModuleType], None] | None] = None
    KERNEL_STATE: ClassVar[tuple[str, ...]] = ()

    backend: str
    _nb: ModuleType | None

    def use_backend(self, requested: str, where: str, unsupported: str = ""
                    ) -> ModuleType | None:
        """Choose: sets and returns ``self._nb`` (the kernel module, or None for the
        reference) and ``self.backend`` ("numba" or :attr:`REFERENCE`)."""
        error, unavailable = self.BACKEND_ERRORS
        prepare = type(self).KERNEL_PREPARE
        self._nb = resolve_backend(requested, self.KERNELS, where, reference=self.REFERENCE,
                                   unsupported=unsupported, error=error,
                                   unavailable=unavailable, prepare=prepare)
        self.backend = self.REFERENCE if self._nb is None else "numba"
        return self._nb

    def kernels_loaded(self) -> None:
        """Hook: rebuild what :attr:`KERNEL_STATE` names after unpickling (default: nothing)."""

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_nb"] = None                     # a module and closures do not pickle
        for name in self.KERNEL_STATE:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self.backend == "numba":
            self.use_backend("numba", type(self).__name__)
            self.kernels_loaded()
