"""Paper B's friction adaptation, Eq. (14)-(15): the cable friction tau_f = Y(qd) psi of each
actuated joint, estimated online while the arm tracks a persistently exciting trajectory q_f.

Regressor and sign (PAPER_B.md Sec. 1 (14)): Y(qd) = -[tanh(qd / v_s), qd, qd |qd|] per joint
(n x 3n, joint-major columns), the same regularized sign as the plant
(plant.sea_arm.model.SeaArmModel.Y), so psi holds Table II's numbers (a, b, c per joint) and
tau_f = Y psi opposes motion; Eq. (1) adds +tau_f and Eq. (19) subtracts tau_f_hat.

Adaptation law, Eq. (15), integrated by forward Euler at the block period T::

    psi_hat_{k+1} = psi_hat_k + T Gamma Y^T(qd_k) [qd_k - qd_f,k + alpha (q_k - q_f,k)]

with alpha = 10 /s and Gamma = I_n (x) diag(1, 0.5, 0.5) (paper B, Step 2; Gamma's three
numbers read per parameter type, PAPER_B.md Sec. 1 (15)). The output of step k is
``tau_f_hat = Y(qd_k) psi_hat_k`` (the estimate before this step's update) and ``psi_hat_k``.
The law converges when the tracking controller's error variable equals the bracket: run
Eq. (19) (controllers.impedance.VariableImpedanceController) with q_d = q_f, no wearer
(tau_e_hat = 0) and C_d^-1 K_d = alpha I; then (M+B) z' + (C + K_z) z = Y (psi - psi_hat) and
V = z^T (M+B) z / 2 + (psi - psi_hat)^T Gamma^-1 (psi - psi_hat) / 2 does not grow.

Regressor velocity (``regressor_velocity``): "measured" is Eq. (14)-(15) as printed, Y of the
measured qd; "reference" evaluates Y at the reference qd_f instead (the desired-compensation
form of adaptive friction compensation, Sadegh & Horowitz 1990), for both tau_f_hat and the
update. On the SEA arm the measured form correlates Y with the link's stick-slip at
reversals and at negative friction slopes and biases psi_hat two to four times more
(tests/controllers/sea_arm/, scenarios/paper_b/fig6_friction_id.yaml); with a wearer, whose
motion may leave the plan, use "measured".

Freezing: ``update`` is tunable; an event ``set: {friction.update: false}`` stops the
adaptation and the block keeps compensating with the frozen estimate. Freeze it whenever a
wearer is present (tau_e and tau_f are coupled in Eq. (1), PAPER_B.md Sec. 1 (15)).

Starting from an identification run (``psi0_from``)
----------------------------------------------------
``psi0`` is the initial estimate as a list of 3n numbers (default zeros: no compensation at
first). ``psi0_from`` names where a previous run left its estimate, and then wins over
``psi0``:

* a run folder (``results/paper_b_fig6_friction_id-20250101-120000``): the last recorded row of
  ``<psi0_component>.psi_hat[1..3n]`` in its ``signals.parquet`` (record ``friction.psi_hat``
  in the identification scenario);
* a run-folder prefix (``results/paper_b_fig6_friction_id``): the newest complete run folder
  whose name starts with it (``<prefix>-<stamp>``), as ``exocosim run`` names them;
* a JSON file ``{"psi_hat": [...]}`` (what :func:`save_psi_hat` writes from a run folder).

Relative paths are taken from the working directory. The value read is logged.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import ValidationInfo, field_validator

from cosim.block import Block, Input, Output, tunable

from ._common import ControllerConfigError
from ._sea_arm import JointsParams, per_joint

log = logging.getLogger(__name__)

#: Gamma of paper B, Step 2, per parameter type (Coulomb, viscous, quadratic)
GAMMA_PAPER = (1.0, 0.5, 0.5)
SIGNALS_FILE = "signals.parquet"          # the run folder's signals (cosim/results.py)


def regressor(qd: np.ndarray, v_s: float, out: np.ndarray | None = None) -> np.ndarray:
    """Y(qd) of Eq. (14) as the n x 3 per-joint rows -[tanh(qd/v_s), qd, qd|qd|] (row i holds
    joint i's three columns of the block-diagonal n x 3n Y). ``out`` (n, 3) is filled if given.
    """
    qd = np.asarray(qd, dtype=float)
    if out is None:
        out = np.empty((qd.size, 3))
    out[:, 0] = -np.tanh(qd / v_s)
    out[:, 1] = -qd
    out[:, 2] = -qd * np.abs(qd)
    return out


def regressor_matrix(qd: np.ndarray, v_s: float) -> np.ndarray:
    """The full block-diagonal Y(qd) (n x 3n) of Eq. (14): tau_f = Y psi."""
    rows = regressor(qd, v_s)
    n = rows.shape[0]
    Y = np.zeros((n, 3 * n))
    for i in range(n):
        Y[i, 3 * i: 3 * i + 3] = rows[i]
    return Y


class FrictionAdaptation(Block):
    """Eq. (15): psi_hat from the tracking error of q_f; outputs tau_f_hat = Y(qd) psi_hat."""

    period_s = 0.004
    feedthrough = True          # tau_f_hat depends on this step's qd

    class Params(JointsParams):
        #: alpha of Eq. (15), 1/s (paper B, Step 2)
        alpha: float = tunable(10.0)
        #: Gamma of Eq. (15): 3 values per parameter type (a, b, c; the same on every joint)
        #: or 3n values (the whole diagonal, joint-major). Paper B: diag(1, 0.5, 0.5)
        Gamma: list[float] = tunable(list(GAMMA_PAPER))
        #: the initial estimate psi_hat(0), 3n values (a, b, c per joint); None: zeros
        psi0: list[float] | None = None
        #: read psi_hat(0) from a previous run (see the module docstring); wins over psi0
        psi0_from: str | None = None
        #: the component whose psi_hat a run folder recorded
        psi0_component: str = "friction"
        #: adapt (Eq. (15)); false freezes psi_hat (tunable: an event sets it)
        update: bool = tunable(True)
        #: v_s of the regularized sign tanh(qd / v_s), rad/s (the plant's, SeaArmParams)
        sign_velocity_rad_s: float = 0.005
        #: the velocity inside Y: "measured" qd (Eq. (14)-(15) as printed) or the reference
        #: "reference" qd_f (see the module docstring)
        regressor_velocity: Literal["measured", "reference"] = "measured"

        @field_validator("alpha", "sign_velocity_rad_s")
        @classmethod
        def _positive(cls, v: float, info: ValidationInfo) -> float:
            if not v > 0.0:
                raise ValueError(f"{info.field_name}: must be > 0, found {v}")
            return v

        @field_validator("Gamma")
        @classmethod
        def _gamma(cls, v: list[float], info: ValidationInfo) -> list[float]:
            n = info.data.get("n_joints")
            if n is not None and len(v) not in (3, 3 * n):
                raise ValueError(f"Gamma: expected 3 values (per parameter type) or {3 * n} "
                                 f"(the diagonal for n_joints = {n}), found {len(v)}")
            per_joint(v, len(v), "Gamma")
            return v

        @field_validator("psi0")
        @classmethod
        def _psi0(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
            n = info.data.get("n_joints")
            if v is not None and n is not None:
                per_joint(v, 3 * n, "psi0", positive=False)
            return v

    @classmethod
    def ports(cls, p: Params) -> list:
        n = p.n_joints
        return [Input("q", n, "rad", description="joint angles"),
                Input("qd", n, "rad/s", description="joint velocities"),
                Input("q_f", n, "rad", description="persistently exciting trajectory q_f"),
                Input("qd_f", n, "rad/s", description="rate of q_f"),
                Output("tau_f_hat", n, "N.m", description="Y psi_hat, Eq. (14)"),
                Output("psi_hat", 3 * n, None, description="a, b, c per joint (N.m, "
                       "N.m.s/rad, N.m.s2/rad2), Table II's order")]

    def setup(self) -> None:
        self.n = self.p.n_joints
        self.q, self.qd = self.inputs["q"], self.inputs["qd"]
        self.q_f, self.qd_f = self.inputs["q_f"], self.inputs["qd_f"]
        self.tau_f_hat, self.psi_hat_out = self.outputs["tau_f_hat"], self.outputs["psi_hat"]
        self.retune()
        self.psi_start = self._initial_estimate()
        self._rows = np.empty((self.n, 3))
        self._measured = self.p.regressor_velocity == "measured"
        self.reset()

    def _initial_estimate(self) -> np.ndarray:
        n, p = self.n, self.p
        if p.psi0_from is not None:
            psi = load_psi_hat(p.psi0_from, 3 * n, p.psi0_component,
                               where=f"{type(self).__name__}.psi0_from")
            log.info("%s: psi_hat(0) from %s: %s", type(self).__name__, p.psi0_from,
                     np.round(psi, 6).tolist())
            return psi
        return np.zeros(3 * n) if p.psi0 is None else np.asarray(p.psi0, dtype=float)

    def reset(self) -> None:
        super().reset()
        self.psi = self.psi_start.reshape(self.n, 3).copy()
        self.psi_hat_out.v[:] = self.psi.ravel()

    def retune(self) -> None:
        g = np.asarray(self.p.Gamma, dtype=float)
        self.gamma = (np.tile(g, self.n) if g.size == 3 else g).reshape(self.n, 3)

    def step(self, t: float) -> None:
        qd, qd_f = self.qd.v, self.qd_f.v
        v = qd if self._measured else qd_f
        Y = regressor(v, self.p.sign_velocity_rad_s, self._rows)        # Eq. (14)
        psi = self.psi
        self.tau_f_hat.v[:] = np.einsum("ij,ij->i", Y, psi)
        self.psi_hat_out.v[:] = psi.ravel()
        if self.p.update:
            bracket = qd - qd_f + self.p.alpha * (self.q.v - self.q_f.v)
            psi += self.period_s * self.gamma * Y * bracket[:, None]    # Eq. (15), Euler


# -- psi_hat from a previous run ---------------------------------------------------------------
def load_psi_hat(source: str | Path, size: int, component: str = "friction",
                 where: str = "psi0_from") -> np.ndarray:
    """psi_hat (``size`` values) from a run folder, a run-folder prefix or a JSON file (see the
    module docstring). Errors name ``where`` and what was looked for."""
    path = Path(source)
    if path.is_file():
        return _from_json(path, size, where)
    if not path.is_dir():
        path = _newest_run(path, where)
    signals = path / SIGNALS_FILE
    if not signals.is_file():
        raise ControllerConfigError(f"{where}: {path} is not a run folder ({SIGNALS_FILE} "
                                    "is missing)")
    import pandas as pd

    cols = [f"{component}.psi_hat[{i}]" for i in range(1, size + 1)]
    try:
        df = pd.read_parquet(signals, columns=cols)
    except (KeyError, ValueError) as exc:
        raise ControllerConfigError(
            f"{where}: {signals} has no columns {cols[0]}..{cols[-1]}; record "
            f"'{component}.psi_hat' in the identification run (or set psi0_component): "
            f"{exc}") from None
    if df.empty:
        raise ControllerConfigError(f"{where}: {signals} has no rows")
    psi = df.iloc[-1].to_numpy(dtype=float)
    if not np.all(np.isfinite(psi)):
        raise ControllerConfigError(f"{where}: the last psi_hat in {signals} is not finite: "
                                    f"{psi.tolist()}")
    return psi


def save_psi_hat(run_dir: str | Path, out_file: str | Path, size: int,
                 component: str = "friction") -> np.ndarray:
    """Write the final psi_hat of a run folder to a JSON file ``{"psi_hat": [...],
    "run": <folder>}`` that ``psi0_from`` reads. Returns the values."""
    psi = load_psi_hat(run_dir, size, component, where="save_psi_hat")
    Path(out_file).write_text(json.dumps({"psi_hat": psi.tolist(), "run": str(run_dir)},
                                         indent=2))
    return psi


def _from_json(path: Path, size: int, where: str) -> np.ndarray:
    try:
        data = json.loads(path.read_text())
        psi = np.asarray(data["psi_hat"], dtype=float)
    except (ValueError, KeyError, TypeError) as exc:
        raise ControllerConfigError(f"{where}: {path} is not a JSON file with a list "
                                    f"'psi_hat' ({type(exc).__name__}: {exc})") from None
    if psi.shape != (size,) or not np.all(np.isfinite(psi)):
        raise ControllerConfigError(f"{where}: {path}: psi_hat must be {size} finite numbers "
                                    f"(a, b, c per joint), found {psi.tolist()}")
    return psi


def _newest_run(prefix: Path, where: str) -> Path:
    parent = prefix.parent if str(prefix.parent) else Path(".")
    runs = sorted((d for d in parent.glob(f"{prefix.name}-*")
                   if d.is_dir() and (d / SIGNALS_FILE).is_file() and _complete(d)),
                  key=lambda d: d.stat().st_mtime)
    if not runs:
        raise ControllerConfigError(
            f"{where}: '{prefix}' is neither a file nor a run folder, and {parent} holds no "
            f"complete run folder named '{prefix.name}-<stamp>'; run the identification "
            "scenario first (e.g. python -m cosim.cli run scenarios/paper_b/"
            "fig6_friction_id.yaml)")
    return runs[-1]


def _complete(run_dir: Path) -> bool:
    rec = run_dir / "run.json"
    if not rec.is_file():
        return True
    try:
        return bool(json.loads(rec.read_text()).get("complete", True))
    except ValueError:
        return False
