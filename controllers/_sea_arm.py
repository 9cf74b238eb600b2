"""What paper B's interaction-control blocks share (controllers/friction.py, observer.py,
impedance.py): the known model of the SEA arm and checked per-joint gains.

The known model
---------------
By default it is the reduced model :class:`plant.sea_arm.model.SeaArmModel` built from
``arm`` (fields of :class:`plant.sea_arm.params.SeaArmParams`, e.g. ``active_joints: [1, 2, 4]``
or a wrong ``rotor_inertia_kgm2``) and ``model_params`` (its keyword arguments:
``inertia_scale``, ``gravity_scale``, ``stiffness_scale``, ``rotor_scale``, ``backend``). A lab
may hand in another object (or a ``"module:Class"`` path) with the same members:

* ``n`` (actuated joints), ``n_q`` (= n: the blocks work on the actuated coordinates only),
* ``terms(q, qd) -> (M, C, g)`` (n x n, n x n, n) of Eq. (1),
* ``B`` and ``K`` (n,): rotor inertias and SEA stiffnesses of Eq. (1)-(2),
* ``u_max`` (n,): the actuator torque limits (N.m).

Nothing is executed from strings: a path is imported with :func:`importlib.import_module`.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import field_validator, model_validator

from cosim.block import BlockParams

from ._common import ControllerConfigError, check_model_path

DEFAULT_MODEL = "plant.sea_arm.model:SeaArmModel"
#: what a known model must have (see the module docstring)
REQUIRED = ("n", "n_q", "terms", "B", "K", "u_max")


class JointsParams(BlockParams):
    """Parameters of a block sized by the number of actuated joints (fixed during a run)."""

    #: actuated joints (paper B's experiments: J1, J2, J4, so 3); sizes every port
    n_joints: int = 3

    @field_validator("n_joints")
    @classmethod
    def _n(cls, v: int) -> int:
        if v < 1:
            raise ValueError(f"n_joints: must be >= 1, found {v}")
        return v


class SeaArmBlockParams(JointsParams):
    """The parameters every block on the SEA arm's known model has (fixed during a run);
    n_joints must match the known model (and the plant)."""

    #: the known model: "module:Class", a class, or a built object (see the module docstring)
    model: Any = DEFAULT_MODEL
    #: keyword arguments of the model class (SeaArmModel: inertia_scale, ..., backend)
    model_params: dict[str, Any] = {}
    #: SeaArmParams fields of the known arm (e.g. active_joints: [1, 2, 4])
    arm: dict[str, Any] = {}

    @field_validator("model")
    @classmethod
    def _model_path(cls, v: Any) -> Any:
        return check_model_path(v) if isinstance(v, str) else v

    @model_validator(mode="after")
    def _arm_matches(self) -> SeaArmBlockParams:
        """With the default model, the arm's active joints must number n_joints (cheap: no
        model is built; other models are checked when the block is built)."""
        if self.model != DEFAULT_MODEL:
            return self
        from plant.sea_arm.params import SeaArmParameterError, SeaArmParams

        try:
            arm = SeaArmParams.from_mapping(self.arm, where="arm")
        except SeaArmParameterError as exc:
            raise ValueError(str(exc)) from None
        if arm.n != self.n_joints:
            raise ValueError(
                f"n_joints = {self.n_joints} does not match the known arm, which has "
                f"{arm.n} actuated joints (arm.active_joints {list(arm.active_joints)}); set "
                f"n_joints to {arm.n} or arm.active_joints to {self.n_joints} joints, as the "
                "plant has")
        return self


def load_sea_model(spec: Any, model_params: Mapping[str, Any] | None,
                   arm: Mapping[str, Any] | None, n_joints: int, where: str) -> Any:
    """Build (or take) the known model and check it against ``n_joints``.

    ``spec``: a ``"module:Class"`` path, a class, or a built object (then ``model_params`` and
    ``arm`` must be empty). For :class:`~plant.sea_arm.model.SeaArmModel` the default backend
    is ``"auto"`` (its numba kernel for M, C, g when numba is there).
    """
    kwargs = dict(model_params or {})
    arm = dict(arm or {})
    cls = _resolve(spec, where) if isinstance(spec, str) else spec
    if isinstance(cls, type):
        from plant.sea_arm.model import SeaArmModel
        from plant.sea_arm.params import SeaArmParameterError, SeaArmParams

        if issubclass(cls, SeaArmModel):
            kwargs.setdefault("backend", "auto")
        if arm:
            try:
                kwargs["params"] = SeaArmParams.from_mapping(arm, where=f"{where}: arm")
            except SeaArmParameterError as exc:
                raise ControllerConfigError(str(exc)) from None
        try:
            model = cls(**kwargs)
        except (TypeError, ValueError) as exc:
            raise ControllerConfigError(
                f"{where}: cannot build the known model {cls.__name__} with "
                f"model_params {dict(model_params or {})}: {exc}") from exc
    else:
        if kwargs or arm:
            raise ControllerConfigError(
                f"{where}: 'model_params' or 'arm' given ({sorted({**kwargs, **arm})}) but "
                "'model' is an already built object")
        model = cls
    missing = [name for name in REQUIRED if not hasattr(model, name)]
    if missing:
        raise ControllerConfigError(
            f"{where}: the known model {type(model).__name__} lacks {', '.join(missing)}; "
            f"a SEA arm model needs {', '.join(REQUIRED)} (controllers/_sea_arm.py)")
    n = int(model.n)
    if int(model.n_q) != n:
        raise ControllerConfigError(
            f"{where}: the known model has n_q = {model.n_q} coordinates for n = {n} actuated "
            "joints (an unlocked J0?); these blocks need n_q = n (SeaArmParams.j0_locked)")
    if n != n_joints:
        joints = getattr(getattr(model, "params", None), "active_joints", None)
        which = f" (active_joints {list(joints)})" if joints is not None else ""
        raise ControllerConfigError(
            f"{where}: parameter n_joints = {n_joints} does not match the known model "
            f"{type(model).__name__}, which has {n} actuated joints{which}; set n_joints to "
            f"{n} or arm.active_joints to {n_joints} joints, as the plant has")
    for name in ("B", "K", "u_max"):
        v = np.asarray(getattr(model, name), dtype=float)
        if v.shape != (n,) or not np.all(v > 0.0):
            raise ControllerConfigError(
                f"{where}: the known model's {name} must be {n} positive numbers, found "
                f"{v.tolist()}")
    return model


def _resolve(spec: str, where: str) -> Any:
    module_name, _, class_name = check_model_path(spec).partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ControllerConfigError(f"{where}: parameter 'model' = {spec!r}: cannot import "
                                    f"module '{module_name}' ({exc})") from exc
    try:
        return getattr(module, class_name)
    except AttributeError:
        names = sorted(n for n in vars(module) if not n.startswith("_"))
        raise ControllerConfigError(
            f"{where}: parameter 'model' = {spec!r}: module '{module_name}' has no "
            f"'{class_name}'; it defines: {', '.join(names)}") from None


def per_joint(value: Any, n: int, name: str, *, positive: bool = True,
              allow_zero: bool = False) -> np.ndarray:
    """A diagonal gain as n values from a scalar (the same for every joint) or a list of n.

    Raises ``ValueError`` naming ``name`` (pydantic locates it at the field) for a wrong size,
    a non-finite value or, with ``positive``, a value <= 0 (< 0 with ``allow_zero``).
    """
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    elif a.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or {n} values (one per actuated joint, "
                         f"n_joints = {n}), found {a.size} values {np.asarray(value).tolist()}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite, found {a.tolist()}")
    if positive:
        bad = a < 0.0 if allow_zero else a <= 0.0
        if np.any(bad):
            need = ">= 0" if allow_zero else "> 0 (a diagonal positive definite gain)"
            raise ValueError(f"{name}: every value must be {need}, found {a.tolist()} "
                             f"(joint index {int(np.flatnonzero(bad)[0]) + 1})")
    return a


def check_diagonal(value: Any, info: Any, name: str, **kw: Any) -> Any:
    """A pydantic field-validator body: check ``value`` with :func:`per_joint` against the
    already validated ``n_joints`` (declare ``n_joints`` before the gains)."""
    n = info.data.get("n_joints")
    if n is None:            # n_joints itself failed; its own error is reported
        return value
    per_joint(value, n, name, **kw)
    return value


def check_finite(block: Any, t: float, value: np.ndarray, name: str) -> None:
    """Raise a located error when ``value`` (an output being computed) is not finite, naming
    the non-finite inputs, or the known model when every input is finite."""
    if np.all(np.isfinite(value)):
        return
    from cosim.errors import BlockError

    bad = [p.name for p in block.inputs.values() if not np.all(np.isfinite(p.v))]
    cause = f"non-finite input(s) {', '.join(bad)}" if bad else "the known model's terms"
    raise BlockError(f"{type(block).__name__} at t = {t:.6g} s: {name} = {value.tolist()} is "
                     f"not finite; cause: {cause}")
