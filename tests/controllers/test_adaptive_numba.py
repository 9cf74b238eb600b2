"""The numba step of AdaptiveController (controllers/_adaptive_numba.py with the wrist model's
control_terms) against the numpy step, the reference that test_adaptive_controller.py checks
against the analytic arm, hand-computed laws and Lyapunov functions.

Both controllers get the same inputs (random states and references, and a closed loop on the
reduced wrist model); every output, p_tilde_hat and the BMFLC weights must agree to 1e-12
relative to their scale (measured: ~1e-16 without BMFLC, ~2e-14 with it, where W x sums 62
products in another order than numpy's BLAS)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from controllers._common import ControllerConfigError
from controllers.adaptive import AdaptiveController, ModelBasedPD
from cosim import kernels
from cosim.errors import BlockError
from plant.wrist import WristModel

T = 0.004
TOL = 1e-12
ADAPTED = ["hand_Ixx", "hand_Iyy", "hand_Izz", "K_rud", "K_fe", "D_rud", "D_fe"]
#: the controller of scenarios/paper_a/common.yaml and adaptive.yaml (Figs. 5-10)
FIG8 = {"K1": 4.0, "R": 0.0625, "Gamma_inv": 1.0, "Gamma_scaling": "nominal",
        "adapt_parameters": ADAPTED,
        "model_params": {"hand_inertia_yy_kgm2": 0.00063, "hand_inertia_zz_kgm2": 0.00094,
                         "stiffness_fe_nm_per_rad": 0.7}}
FIG9 = {**FIG8, "bmflc": True, "bmflc_input": "raw"}


def pair(params: dict) -> list[AdaptiveController]:
    ctrls = [AdaptiveController({**params, "backend": b}) for b in ("numpy", "numba")]
    assert [c.backend for c in ctrls] == ["numpy", "numba"]
    return ctrls


def close(a: np.ndarray, b: np.ndarray, what: str) -> None:
    scale = max(float(np.max(np.abs(b))), 1e-300)
    assert np.max(np.abs(a - b)) <= TOL * scale, (what, a, b)


def compare(ctrls: list[AdaptiveController]) -> None:
    ref, fast = ctrls
    for name, port in ref.outputs.items():
        close(fast.outputs[name].v, port.v, name)
    close(fast.p_tilde, ref.p_tilde, "p_tilde")
    close(fast.W, ref.W, "W")


def random_inputs(n: int, seed: int, raw: bool = False):
    """Wrist-range q, qd and references (r, rd, rdd), plus q_raw, qd_raw with a tremor-like
    perturbation."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.uniform([-0.3, -0.8], [0.3, 0.8])
        vals = [q, rng.normal(scale=1.0, size=2), q + rng.normal(scale=0.05, size=2),
                rng.normal(scale=0.5, size=2), rng.normal(scale=3.0, size=2)]
        if raw:
            vals += [q + rng.normal(scale=0.01, size=2), vals[1] + rng.normal(size=2)]
        yield vals


def feed(ctrls, vals, t: float) -> None:
    for c in ctrls:
        ports = [c.q, c.qd, c.r, c.rd, c.rdd]
        if len(vals) > 5:
            ports += [c.q_raw, c.qd_raw]
        for port, v in zip(ports, vals):
            port.v[:] = v
        c.step(t)


@pytest.mark.parametrize("params", [FIG8, FIG9], ids=["fig8", "fig9_bmflc"])
def test_paper_configurations_equal_numpy_on_random_histories(params):
    ctrls = pair(params)
    assert ctrls[1]._rows.tolist() == [4, 7, 9, 16, 18, 19, 21]     # only the adapted rows
    for k, vals in enumerate(random_inputs(3000, seed=1, raw="bmflc" in params)):
        feed(ctrls, vals, k * T)
        compare(ctrls)
    assert np.max(np.abs(ctrls[0].p_tilde)) > 0.0                   # it adapted
    assert (np.max(np.abs(ctrls[0].W)) > 0.0) == ("bmflc" in params)


VARIANTS = {
    "full_gains": {"K1": [[4.0, 0.5], [0.5, 3.0]], "R": [[0.08, 0.01], [0.01, 0.05]],
                   "Gamma_inv": 0.1},
    "share_p0_clip": {**FIG8, "share": 0.6, "tau_max_nm": [0.05, 0.08],
                      "p0": (WristModel().parameters() * 1.1).tolist()},
    "full_gamma": {"R": 0.0625, "Gamma_scaling": "nominal",
                   "Gamma_inv": (0.5 * np.eye(24) + 0.02).tolist()},
    "printed_bmflc_filtered": {**FIG8, "z_delta_form": "printed", "bmflc": True,
                               "Gamma_bmflc_inv": 0.3},
    "no_adaptation": {**FIG8, "adapt": False, "bmflc": True},
    "default_eq49": {},
}


@pytest.mark.parametrize("name", VARIANTS)
def test_other_configurations_equal_numpy(name):
    ctrls = pair(VARIANTS[name])
    for k, vals in enumerate(random_inputs(600, seed=2)):
        feed(ctrls, vals, k * T)
        compare(ctrls)
    if name == "share_p0_clip":
        assert np.all(np.abs(ctrls[0].tau.v) <= [0.05, 0.08])
        # rows evaluated: the adapted parameters and every one where p0 != p_known
        names = WristModel.parameter_names()
        expected = set(np.flatnonzero(WristModel().parameters())) | {names.index(n)
                                                                     for n in ADAPTED}
        assert set(ctrls[1]._rows.tolist()) == expected and len(expected) > 7


def test_model_based_pd_equals_numpy():
    ctrls = [ModelBasedPD({"backend": b}) for b in ("numpy", "numba")]
    assert ctrls[1].backend == "numba" and ctrls[1]._rows.size == 0
    for k, vals in enumerate(random_inputs(300, seed=3)):
        feed(ctrls, vals, k * T)
        compare(ctrls)


def test_events_during_a_run_keep_both_steps_equal():
    """Parameter changes rebuild the numba step's rows and gains like the numpy step's."""
    ctrls = pair(FIG8)
    events = {200: ("adapt", False), 400: ("Gamma_inv", 2.0), 500: ("adapt", True),
              700: ("bmflc", True), 900: ("adapt_parameters", ["K_rud", "hand_Izz"]),
              1100: ("R", 0.1), 1200: ("z_delta_form", "printed")}
    for k, vals in enumerate(random_inputs(1400, seed=4)):
        if k in events:
            for c in ctrls:
                c.set_parameter(*events[k])
        feed(ctrls, vals, k * T)
        compare(ctrls)
    assert ctrls[1].backend == "numba"


def test_reset_restarts_both_identically():
    ctrls = pair(FIG9)
    inputs = list(random_inputs(200, seed=5, raw=True))
    for c in ctrls:
        for k, vals in enumerate(inputs):
            feed([c], vals, k * T)
    first = [c.outputs["tau"].v.copy() for c in ctrls]
    for c in ctrls:
        c.reset()
        for k, vals in enumerate(inputs):
            feed([c], vals, k * T)
    for a, b in zip(first, (c.outputs["tau"].v for c in ctrls)):
        np.testing.assert_array_equal(a, b)
    compare(ctrls)


def test_closed_loop_on_the_reduced_wrist_equals_numpy():
    """2 s at 250 Hz on the reduced wrist model (RK4 at 1 ms, torques held), tracking a
    sine; the two controllers' trajectories stay equal to rounding in feedback."""
    plant = WristModel()
    runs = []
    for ctrl in pair(FIG9):
        x = np.array([0.0, 0.3, 0.0, 0.0])
        qs = []
        for k in range(500):
            t = k * T
            w = 2 * np.pi * 0.5
            r = np.array([0.1 * np.sin(w * t), 0.3 + 0.2 * np.sin(w * t)])
            rd = np.array([0.1 * w * np.cos(w * t), 0.2 * w * np.cos(w * t)])
            rdd = -w * w * (r - [0.0, 0.3])
            tremor = 0.01 * np.sin(2 * np.pi * 4.5 * t)
            feed([ctrl], [x[:2], x[2:], r, rd, rdd, x[:2] + tremor, x[2:]], t)
            tau = ctrl.tau.v.copy()

            def f(y, tau=tau):
                qdd = plant.forward_dynamics(y[:2], y[2:], np.zeros(2), tau)
                return np.concatenate([y[2:], qdd])
            for _ in range(4):
                h = 1e-3
                k1 = f(x)
                k2 = f(x + h / 2 * k1)
                k3 = f(x + h / 2 * k2)
                k4 = f(x + h * k3)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            qs.append(x.copy())
        runs.append((np.array(qs), ctrl.p_tilde.copy()))
    (q_ref, p_ref), (q_fast, p_fast) = runs
    assert np.max(np.abs(q_ref[-100:, 1] - 0.3)) < 0.5       # it tracks, it did not diverge
    close(q_fast, q_ref, "trajectory")
    close(p_fast, p_ref, "p_tilde")


# -- errors and backend choice ---------------------------------------------------------------
def test_non_finite_input_gives_the_numpy_message():
    messages = []
    for c in pair(FIG8):
        c.q.v[:] = [0.1, np.nan]
        with pytest.raises(BlockError, match=r"u2 is not finite \(non-finite input\(s\) q\)") as e:
            c.step(0.0)
        messages.append(str(e.value))
    assert messages[0] == messages[1]


class SingularJ(WristModel):
    """The wrist with a rank-1 actuator Jacobian (both paths must refuse it alike)."""

    def J_ue(self, q):
        return np.ones((2, 2))

    def bind_control_terms(self, rows):
        fill = super().bind_control_terms(rows)

        def singular(q, qd, out):
            fill(q, qd, out)
            out[10:14] = 1.0
        return singular


def test_singular_actuator_jacobian_gives_the_numpy_message():
    messages = []
    for b in ("numpy", "numba"):
        c = AdaptiveController({**FIG8, "model": SingularJ, "backend": b})
        with pytest.raises(BlockError, match=r"J_ue is singular at q = \[0.0, 0.0\] "
                                             r"\(J_ue = \[\[1.0, 1.0\], \[1.0, 1.0\]\]\)") as e:
            c.step(0.0)
        messages.append(str(e.value))
    assert messages[0] == messages[1]


def test_backend_choice_and_what_numba_does_not_cover(oracle):
    arm = {"model": oracle.path, "model_params": oracle.P_TRUE}
    assert AdaptiveController(arm).backend == "numpy"           # no bind_control_terms
    assert AdaptiveController({**FIG8, "M2": "estimated"}).backend == "numpy"
    assert AdaptiveController(FIG8).backend == "numba"
    with pytest.raises(ControllerConfigError, match=r"backend 'numba' does not cover model "
                                                    r"TwoLinkArm, which has no "
                                                    r"bind_control_terms"):
        AdaptiveController({**arm, "backend": "numba"})
    with pytest.raises(ControllerConfigError, match=r"does not cover M2: estimated"):
        AdaptiveController({**FIG8, "M2": "estimated", "backend": "numba"})
    with pytest.raises(ControllerConfigError, match=r"does not cover n_q = 2, n_u = 3"):
        AdaptiveController({"model": oracle.path, "model_params": {**oracle.P_TRUE, "n_u": 3},
                            "backend": "numba"})
    c = AdaptiveController({**arm, "backend": "numpy"})
    with pytest.raises(ValueError, match=r"parameter 'backend' is fixed during a run"):
        c.set_parameter("backend", "numba")
    assert c.p.backend == "numpy" and c.backend == "numpy"


def test_numba_backend_without_numba_is_an_error(monkeypatch):
    monkeypatch.setitem(kernels._kernels, "controllers._adaptive_numba",
                        {"error": ImportError("No module named 'numba'")})
    with pytest.raises(ControllerConfigError, match=r"backend 'numba' needs numba, which does "
                                                    r"not import or compile here"):
        AdaptiveController({**FIG8, "backend": "numba"})
    assert AdaptiveController(FIG8).backend == "numpy"


def test_kernel_modules_import_nothing_of_the_project():
    root = Path(__file__).resolve().parents[2] / "controllers"
    for path in ("_adaptive_numba.py", "_ekf_numba.py"):
        for node in ast.walk(ast.parse((root / path).read_text())):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""])
                assert all(n.split(".")[0] in {"math", "numpy", "numba", "__future__"}
                           or n == "cosim.kernels_numba" for n in names), (path, names)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_continue_like_the_original_and_share_no_state(how):
    import copy
    import pickle

    ctrl = AdaptiveController({**FIG9, "backend": "numba"})
    inputs = list(random_inputs(300, seed=6, raw=True))
    for k, vals in enumerate(inputs[:100]):
        feed([ctrl], vals, k * T)
    twin = copy.deepcopy(ctrl) if how == "deepcopy" else pickle.loads(pickle.dumps(ctrl))
    assert twin.backend == "numba"
    p_before = ctrl.p_tilde.copy()
    for k, vals in enumerate(inputs[100:], start=100):
        feed([twin], vals, k * T)
    np.testing.assert_array_equal(ctrl.p_tilde, p_before)          # the original is untouched
    for k, vals in enumerate(inputs[100:], start=100):
        feed([ctrl], vals, k * T)
    for name, port in ctrl.outputs.items():
        np.testing.assert_array_equal(twin.outputs[name].v, port.v, err_msg=name)
