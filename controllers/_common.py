"""Helpers shared by the controller blocks: loading a known model from a class path (the
syntax of :mod:`cosim.classpath`, as a scenario's ``block:``), the model's sizes, and checked
gain matrices. (Compiled backends: :class:`cosim.kernels.CompiledBackend`.)"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np

from cosim.block import matrix
from cosim.classpath import ClassPathError, resolve_class, split
from cosim.errors import ExocosimError
from plant.model import RigidBodyModel

log = logging.getLogger(__name__)


class ControllerConfigError(ExocosimError, ValueError):
    """A controller's parameters are inconsistent (model path, sizes, gains)."""


def check_model_path(value: str) -> str:
    """Validate the spelling of a model's class path (see :mod:`cosim.classpath`; no
    import yet)."""
    split(value)
    return value


def load_model(spec: str | type | RigidBodyModel, params: Mapping[str, Any] | None,
               where: str) -> RigidBodyModel:
    """Instantiate the known model.

    ``spec`` is a class path (``plant.wrist.reduced.WristModel`` or ``module:Class``, the syntax
    of a scenario's ``block:``, :mod:`cosim.classpath`), a class, or an already built model
    object (then ``params`` must be empty). The result must implement
    :class:`plant.model.RigidBodyModel`.
    """
    params = dict(params or {})
    if isinstance(spec, str):
        try:
            cls = resolve_class(spec)
        except ClassPathError as exc:
            raise ControllerConfigError(f"{where}: parameter 'model': {exc}") from None
    else:
        cls = spec
    if isinstance(cls, type):
        try:
            model = cls(**params)
        except TypeError as exc:
            raise ControllerConfigError(
                f"{where}: cannot build model {cls.__name__} with model_params "
                f"{params}: {exc}") from exc
    else:
        if params:
            raise ControllerConfigError(
                f"{where}: 'model_params' given ({sorted(params)}) but 'model' is an instance")
        model = cls
    if not isinstance(model, RigidBodyModel):
        missing = [n for n in ("n_q", "n_u", "n_p", "M", "C", "h", "J_ue", "parameters",
                               "regressor") if not hasattr(model, n)]
        raise ControllerConfigError(
            f"{where}: model {type(model).__name__} does not implement "
            f"plant.model.RigidBodyModel; missing: {', '.join(missing)}")
    return model


def model_sizes(spec: str | type | RigidBodyModel, params: Mapping[str, Any] | None,
                where: str) -> tuple[int, int, int]:
    """``(n_q, n_u, n_p)`` of the known model without building it when its class declares
    them as class attributes (as plant.wrist.reduced.WristModel does); otherwise the model is
    built once with ``params`` to read them."""
    owner = spec                                   # an instance, or its class
    if isinstance(spec, str):
        try:
            owner = resolve_class(spec)
        except ClassPathError as exc:
            raise ControllerConfigError(f"{where}: parameter 'model': {exc}") from None
    sizes = [getattr(owner, k, None) for k in ("n_q", "n_u", "n_p")]
    if all(isinstance(v, int) for v in sizes):
        return sizes[0], sizes[1], sizes[2]
    model = load_model(spec, params, where)
    return int(model.n_q), int(model.n_u), int(model.n_p)


def gain_matrix(value: Any, n: int, name: str, *, allow_zero: bool = False,
                where: str = "") -> np.ndarray:
    """An n-by-n symmetric positive definite (or semidefinite if ``allow_zero``) matrix from a
    scalar, a diagonal list or a full matrix (see :func:`cosim.block.matrix`)."""
    at = f"{where}: " if where else ""
    try:
        a = matrix(value, n, name)
    except ValueError as exc:
        raise ControllerConfigError(f"{at}{exc}") from None
    if not np.all(np.isfinite(a)):
        raise ControllerConfigError(f"{at}{name}: must be finite, found {value!r}")
    if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12):
        raise ControllerConfigError(f"{at}{name}: must be symmetric, found {a.tolist()}")
    lam = float(np.linalg.eigvalsh(a).min()) if n else 0.0
    if lam < 0.0 or (lam == 0.0 and not allow_zero):
        need = "positive semidefinite" if allow_zero else "positive definite"
        raise ControllerConfigError(
            f"{at}{name}: must be {need}, found smallest eigenvalue {lam:.6g} "
            f"(value {value!r})")
    return a


def vector(value: Any, n: int, name: str, where: str = "") -> np.ndarray:
    """A length-n float vector from a scalar (broadcast) or a list of n values."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        at = f"{where}: " if where else ""
        raise ControllerConfigError(f"{at}{name}: expected a scalar or {n} values, found "
                                    f"shape {a.shape}")
    return a.copy()


def solve_small(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A x = b`` for a small square A: Cramer's rule for 2x2 (numpy's solve costs several
    microseconds of overhead there), ``numpy.linalg.solve`` otherwise. Raises
    ``numpy.linalg.LinAlgError`` for a singular 2x2, as numpy does."""
    if A.shape == (2, 2):
        det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
        if det == 0.0 or not np.isfinite(det):
            raise np.linalg.LinAlgError(f"singular 2x2 matrix {A.tolist()}")
        return np.array([A[1, 1] * b[0] - A[0, 1] * b[1],
                         A[0, 0] * b[1] - A[1, 0] * b[0]]) / det
    return np.linalg.solve(A, b)
