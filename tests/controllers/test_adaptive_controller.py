"""AdaptiveController (paper A, Eq. (11)-(13), (24)-(26)) against independent oracles: the
analytic 2-link arm of conftest.py (M, C, h written out by hand) integrated by solve_ivp, the
Lyapunov function of Eq. (14), hand-computed control laws and numpy's pseudo-inverse."""

from __future__ import annotations

import numpy as np
import pytest

from controllers._common import ControllerConfigError
from controllers.adaptive import AdaptiveController, ModelBasedPD

T = 0.004


def sine_ref(a, w):
    a, w = np.asarray(a, float), np.asarray(w, float)

    def ref(t):
        return a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
    return ref


def scaled(p: dict, s: float) -> dict:
    return {k: s * v for k, v in p.items()}


def set_inputs(ctrl, q, qd, r, rd, rdd):
    ctrl.q.v[:], ctrl.qd.v[:] = q, qd
    ctrl.r.v[:], ctrl.rd.v[:], ctrl.rdd.v[:] = r, rd, rdd


def hand_law(arm, q, qd, r, rd, rdd, K1, R):
    """Slotine-Li law with the true model, written from Eq. (11)-(12) with p known."""
    eps, eps_d = q - r, qd - rd
    zeta, zeta_d = rd - K1 @ eps, rdd - K1 @ eps_d
    xi = eps_d + K1 @ eps
    return arm.M(q) @ zeta_d + arm.C(q, qd) @ zeta + arm.h(q, qd) - R @ xi, xi


def random_states(rng, n):
    for _ in range(n):
        yield (rng.uniform(-1.5, 1.5, 2), rng.uniform(-2, 2, 2), rng.uniform(-1.5, 1.5, 2),
               rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2))


# -- the oracle model itself -----------------------------------------------------------------
def test_arm_oracle_is_a_consistent_rigid_body_model(oracle):
    """Y p = M zd + C z + h, and Mdot - 2C is skew-symmetric (finite differences of M)."""
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    rng = np.random.default_rng(0)
    for q, qd, z, zd, _ in random_states(rng, 20):
        lhs = arm.regressor(q, qd, z, zd).T @ arm.parameters()
        rhs = arm.M(q) @ zd + arm.C(q, qd) @ z + arm.h(q, qd)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-13, atol=1e-13)
        d = 1e-6
        Mdot = (arm.M(q + d * qd) - arm.M(q - d * qd)) / (2 * d)
        S = Mdot - 2 * arm.C(q, qd)
        np.testing.assert_allclose(S + S.T, 0.0, atol=1e-8)


# -- the law at random states ----------------------------------------------------------------
def test_gamma_zero_with_true_model_is_exactly_model_based_pd(oracle):
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": oracle.P_TRUE,
                               "Gamma_inv": 0.0})
    K1, R = 4.0 * np.eye(2), 16.0 * np.eye(2)
    rng = np.random.default_rng(1)
    for k, (q, qd, r, rd, rdd) in enumerate(random_states(rng, 25)):
        set_inputs(ctrl, q, qd, r, rd, rdd)
        ctrl.step(k * T)
        u2, xi = hand_law(arm, q, qd, r, rd, rdd, K1, R)
        np.testing.assert_allclose(ctrl.u2.v, u2, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ctrl.xi_out.v, xi, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(arm.J_ue(q).T @ ctrl.tau.v, u2, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(ctrl.p_hat_out.v, arm.parameters())


def test_gain_R_given_directly(oracle):
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": oracle.P_TRUE,
                               "Gamma_inv": 0.0, "R": [0.0625, 0.25]})
    state = next(random_states(np.random.default_rng(8), 1))
    set_inputs(ctrl, *state)
    ctrl.step(0.0)
    u2, _ = hand_law(arm, *state, 4.0 * np.eye(2), np.diag([0.0625, 0.25]))
    np.testing.assert_allclose(ctrl.u2.v, u2, rtol=1e-12)


def test_model_as_class_or_instance_and_regressor_only_when_needed(oracle):
    class NoRegressor(oracle.TwoLinkArm):
        def regressor(self, q, qd, zeta, zeta_d):
            raise AssertionError("regressor called")

    pd = AdaptiveController({"model": NoRegressor, "Gamma_inv": 0.0})
    inst = AdaptiveController({"model": oracle.TwoLinkArm(), "Gamma_inv": 0.0})
    state = next(random_states(np.random.default_rng(9), 1))
    for c in (pd, inst):
        set_inputs(c, *state)
        c.step(0.0)                       # model-based PD never needs J_p
    np.testing.assert_array_equal(pd.u2.v, inst.u2.v)
    adaptive = AdaptiveController({"model": NoRegressor})
    set_inputs(adaptive, *state)
    with pytest.raises(AssertionError, match="regressor called"):
        adaptive.step(0.0)
    with pytest.raises(ControllerConfigError, match="'model_params' given"):
        AdaptiveController({"model": oracle.TwoLinkArm(), "model_params": {"a1": 1.0}})


def test_model_based_pd_block_is_the_pd_configuration(oracle):
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    pd = ModelBasedPD({"model": oracle.path, "model_params": oracle.P_TRUE, "R_inv": 0.25})
    assert pd.p.adapt is False and pd.p.Gamma_inv == 0.0
    for k, state in enumerate(random_states(np.random.default_rng(10), 10)):
        set_inputs(pd, *state)
        pd.step(k * T)
        u2, _ = hand_law(arm, *state, 4.0 * np.eye(2), 4.0 * np.eye(2))
        np.testing.assert_allclose(pd.u2.v, u2, rtol=1e-12, atol=1e-12)


def test_estimated_M2_uses_the_adapted_model(oracle):
    """Known model 0.6 p, estimate at the true p: 'M2: estimated' must give Eq. (25) with the
    true M and C (the correction dM, dC is read off the regressor column by column)."""
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": scaled(oracle.P_TRUE, .6),
                               "Gamma_inv": 0.0, "p0": arm.parameters().tolist(),
                               "M2": "estimated"})
    for k, (q, qd, r, rd, rdd) in enumerate(random_states(np.random.default_rng(11), 10)):
        set_inputs(ctrl, q, qd, r, rd, rdd)
        ctrl.step(k * T)
        xi = qd - rd + 4.0 * (q - r)
        expected = 4.0 * (qd - rd) + np.linalg.solve(
            arm.M(q), arm.C(q, qd) @ xi + 16.0 * xi)
        np.testing.assert_allclose(ctrl.zd_out.v, expected, rtol=1e-10, atol=1e-12)


def test_controllers_import_only_the_block_contract():
    """controllers/ may import cosim.block, cosim.errors, cosim.kernels (``from cosim import
    kernels``), cosim.classpath and plant.model, nothing else of the project (DESIGN: blocks
    do not import the master)."""
    import ast
    from pathlib import Path
    root = Path(__file__).resolve().parents[2] / "controllers"
    allowed = {"cosim", "cosim.block", "cosim.errors", "cosim.kernels", "cosim.classpath",
               "plant.model"}
    for path in ("adaptive.py", "bmflc.py", "ekf.py", "_common.py"):
        tree = ast.parse((root / path).read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top in {"cosim", "plant", "planners", "fmus"}:
                    assert name in allowed, f"{path} imports {name}"


def test_adapt_false_freezes_the_estimate(oracle):
    ctrl = AdaptiveController({"model": oracle.path, "model_params": scaled(oracle.P_TRUE, .5),
                               "adapt": False})
    rng = np.random.default_rng(2)
    for k, state in enumerate(random_states(rng, 5)):
        set_inputs(ctrl, *state)
        ctrl.step(k * T)
    np.testing.assert_array_equal(ctrl.p_hat_out.v, 0.5 * oracle.TwoLinkArm().parameters())


def test_regressor_identity_eq13_through_the_controller(oracle):
    """Known model at 0.6 p, estimate started at the true p (p0 list), Gamma 0:
    J_p^T p_tilde + u_f must equal M zeta_d + C zeta + h of the true arm, Eq. (13)."""
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": scaled(oracle.P_TRUE, .6),
                               "Gamma_inv": 0.0, "p0": arm.parameters().tolist()})
    rng = np.random.default_rng(3)
    for k, (q, qd, r, rd, rdd) in enumerate(random_states(rng, 25)):
        set_inputs(ctrl, q, qd, r, rd, rdd)
        ctrl.step(k * T)
        u2, _ = hand_law(arm, q, qd, r, rd, rdd, 4.0 * np.eye(2), 16.0 * np.eye(2))
        np.testing.assert_allclose(ctrl.u2.v, u2, rtol=1e-11, atol=1e-11)


def test_update_law_eq11b_is_one_euler_step(oracle):
    known = oracle.TwoLinkArm(**scaled(oracle.P_TRUE, .6))
    G = np.diag([1.0, 2.0, 0.5, 3.0, 1.0, 0.2, 4.0])
    ctrl = AdaptiveController({"model": oracle.path, "model_params": scaled(oracle.P_TRUE, .6),
                               "Gamma_inv": G.tolist()})
    rng = np.random.default_rng(4)
    q, qd, r, rd, rdd = next(random_states(rng, 1))
    set_inputs(ctrl, q, qd, r, rd, rdd)
    ctrl.step(0.0)
    np.testing.assert_array_equal(ctrl.p_hat_out.v, known.parameters())  # used at step 0
    ctrl.step(T)                                   # the output shows the estimate it used
    eps, eps_d = q - r, qd - rd
    J = known.regressor(q, qd, rd - 4 * eps, rdd - 4 * eps_d)
    expected = known.parameters() - T * G @ (J @ (eps_d + 4 * eps))
    np.testing.assert_allclose(ctrl.p_hat_out.v, expected, rtol=1e-13)


def test_actuator_mapping_minimum_norm_and_saturation(oracle):
    rng = np.random.default_rng(5)
    params = dict(oracle.P_TRUE, n_u=3)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": params, "Gamma_inv": 0})
    arm = oracle.TwoLinkArm(**params)
    lim = AdaptiveController({"model": oracle.path, "model_params": params, "Gamma_inv": 0,
                              "tau_max_nm": [0.5, 1.0, 0.2]})
    for k, state in enumerate(random_states(rng, 20)):
        for c in (ctrl, lim):
            set_inputs(c, *state)
            c.step(k * T)
        J_ue = arm.J_ue(state[0])
        np.testing.assert_allclose(ctrl.tau.v, np.linalg.pinv(J_ue.T) @ ctrl.u2.v, rtol=1e-10,
                                   atol=1e-12)
        np.testing.assert_allclose(J_ue.T @ ctrl.tau.v, ctrl.u2.v, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(lim.tau.v, np.clip(ctrl.tau.v, [-.5, -1, -.2], [.5, 1, .2]),
                                   rtol=1e-12, atol=1e-12)
    assert np.any(np.abs(ctrl.tau.v) > [0.5, 1.0, 0.2])   # the limits were active


def test_z_delta_eq25_by_hand(oracle):
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    rng = np.random.default_rng(6)
    for form in ("derived", "printed"):
        ctrl = AdaptiveController({"model": oracle.path, "model_params": oracle.P_TRUE,
                                   "z_delta_form": form, "K1": [3.0, 5.0], "R_inv": [0.1, .05]})
        for k, (q, qd, r, rd, rdd) in enumerate(random_states(rng, 10)):
            set_inputs(ctrl, q, qd, r, rd, rdd)
            ctrl.step(k * T)
            K1, R = np.diag([3.0, 5.0]), np.diag([10.0, 20.0])
            xi = qd - rd + K1 @ (q - r)
            lin = (qd - rd) if form == "derived" else (q - r)
            expected = K1 @ lin + np.linalg.solve(arm.M(q), (arm.C(q, qd) + R) @ xi)
            np.testing.assert_allclose(ctrl.zd_out.v, expected, rtol=1e-12, atol=1e-12)


# -- closed loop with the solve_ivp plant ----------------------------------------------------
def lyapunov(run, arm, ctrl, Gamma):
    """Eq. (14) with K2 = 2 R K1 (then dV/dt = -eps_d^T R eps_d - eps^T K1 R K1 eps <= 0)."""
    K2 = 2 * ctrl.R @ ctrl.K1
    xi, eps = run.outputs["xi"], run.outputs["eps"]
    pt = run.outputs["p_hat"] - arm.parameters()
    return np.array([0.5 * (xi[k] @ arm.M(run.q[k]) @ xi[k] + eps[k] @ K2 @ eps[k]
                            + pt[k] @ Gamma @ pt[k]) for k in range(len(run.t))])


def test_lyapunov_decreases_and_tracking_error_converges(oracle):
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": scaled(oracle.P_TRUE, .6)})
    run = oracle.run_loop(ctrl, arm, 5.0, sine_ref([0.5, 0.4], [1.3, 2.1]),
                          np.array([0.3, -0.2, 0.0, 0.0]))
    V = lyapunov(run, arm, ctrl, np.eye(7))
    dV = np.diff(V)
    # non-increasing at every controller sample, up to discretisation
    assert dV.max() <= 1e-9 * V[0], f"V rose by {dV.max():.3g} (V0 = {V[0]:.3g})"
    assert V[-1] < 0.05 * V[0]
    eps = run.q - run.r
    last = eps[run.t >= 4.0]
    rms_last = np.sqrt(np.mean(last**2))
    assert rms_last < 0.03 * np.abs(eps[0]).max(), rms_last
    # and adaptation beats the same wrong model without it
    frozen = AdaptiveController({"model": oracle.path, "model_params": scaled(oracle.P_TRUE, .6),
                                 "Gamma_inv": 0.0})
    run0 = oracle.run_loop(frozen, arm, 5.0, sine_ref([0.5, 0.4], [1.3, 2.1]),
                           np.array([0.3, -0.2, 0.0, 0.0]))
    rms0 = np.sqrt(np.mean((run0.q - run0.r)[run0.t >= 4.0] ** 2))
    assert rms_last < 0.8 * rms0, (rms_last, rms0)   # measured ratio 0.59


def test_true_model_pd_tracks_to_discretisation_level(oracle):
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": oracle.P_TRUE,
                               "Gamma_inv": 0.0})
    run = oracle.run_loop(ctrl, arm, 3.0, sine_ref([0.5, 0.4], [1.3, 2.1]),
                          np.array([0.3, -0.2, 0.0, 0.0]))
    eps = run.q - run.r
    assert np.abs(eps[run.t >= 2.0]).max() < 1e-3


@pytest.mark.slow
def test_parameter_estimates_converge_under_persistent_excitation(oracle):
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": scaled(oracle.P_TRUE, .6),
                               "Gamma_inv": 10.0})
    a = np.array([[0.6, 0.3, 0.15], [0.5, 0.3, 0.2]])
    w = np.array([[1.1, 2.7, 4.3], [1.7, 3.1, 5.3]])

    def ref(t):
        s, c = np.sin(w * t), np.cos(w * t)
        return (a * s).sum(1), (a * w * c).sum(1), -(a * w * w * s).sum(1)

    run = oracle.run_loop(ctrl, arm, 30.0, ref, np.array([0.2, -0.1, 0.0, 0.0]),
                          record=("p_hat",), rtol=1e-8)
    err = np.linalg.norm(run.outputs["p_hat"] - arm.parameters(), axis=1)
    err0 = np.linalg.norm(0.6 * arm.parameters() - arm.parameters())
    assert err[-1] < 0.15 * err0, (err[-1], err0)
    assert err[run.t >= 25].mean() < 0.5 * err[(run.t >= 10) & (run.t < 15)].mean()


def test_delta_estimates_the_interaction_eq24(oracle):
    """Human torque u1 on a plant whose full model is the known model: Eq. (16) with M2 = M,
    M1 = 0 gives lambda = u1 and v = 0, so delta_k = M(q_k)^-1 u1(t_k) (Eq. (24)); the output of
    step k+1 is delta_k (Eq. (26) needs q_{k+1})."""
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ref = sine_ref([0.5, 0.4], [1.3, 2.1])

    def u1(t, x):
        return np.array([0.8 * np.sin(0.7 * t + 0.3), 0.4 * np.cos(1.1 * t)])

    r0, rd0, _ = ref(0.0)
    errs = {}
    for form in ("derived", "printed"):
        ctrl = AdaptiveController({"model": oracle.path, "model_params": oracle.P_TRUE,
                                   "Gamma_inv": 0.0, "z_delta_form": form, "R_inv": 0.5})
        run = oracle.run_loop(ctrl, arm, 3.0, ref, np.concatenate([r0, rd0]), u_ext=u1,
                              record=("delta",))
        d = run.outputs["delta"]
        assert np.all(d[:2] == 0.0)
        expected = np.array([np.linalg.solve(arm.M(run.q[k]), u1(run.t[k], None))
                             for k in range(len(run.t))])
        keep = run.t[1:-1] >= 0.1          # after the first fast transient of the loop
        err = (d[2:] - expected[1:-1])[keep]
        errs[form] = np.sqrt(np.mean(err**2, axis=0) / np.mean(expected[1:-1][keep]**2, axis=0))
    assert np.all(errs["derived"] < 0.01), errs          # measured 0.2 % and 0.3 %
    # the printed Eq. (25) (K1 eps instead of K1 eps_dot) does not give the interaction
    assert np.all(errs["printed"] > 5 * errs["derived"]), errs


# -- bad parameters --------------------------------------------------------------------------
@pytest.mark.parametrize("params, match", [
    ({"K1": [1.0, 2.0, 3.0]}, "K1: expected a scalar, 2 diagonal values"),
    ({"K1": -1.0}, "K1: must be positive definite"),
    ({"K1": [[1.0, 2.0], [0.0, 1.0]]}, "K1: must be symmetric"),
    ({"R_inv": 0.0}, "R_inv: must be positive definite"),
    ({"R": -2.0}, "R: must be positive definite"),
    ({"R": 2.0, "R_inv": 0.5}, "give either R .* or R_inv, not both"),
    ({"Gamma_inv": -1.0}, "Gamma_inv: must be positive semidefinite"),
    ({"Gamma_inv": [1.0, 1.0]}, "Gamma_inv: expected a scalar, 7 diagonal values"),
    ({"p0": [1.0, 2.0]}, "p0: expected a scalar or 7 values"),
    ({"tau_max_nm": -1.0}, "tau_max_nm must be > 0"),
    ({"tau_max_nm": [1.0, 1.0, 1.0]}, "tau_max_nm: expected a scalar or 2 values"),
    ({"n_q": 3}, "n_q = 3 but the model has n_q = 2"),
    ({"bmflc_band_hz": (3.0, 130.0)}, "at or above the Nyquist frequency 125 Hz"),
    ({"bmflc_band_hz": (6.0, 3.0)}, "expected 0 < f_low < f_high"),
    ({"model_params": {"mass": 1.0}}, "cannot build model TwoLinkArm with model_params"),
])
def test_bad_parameters_raise_clear_errors(oracle, params, match):
    # ValueError: a ValidationError of the Params (checked at validate) or a
    # ControllerConfigError of ports()/check()/setup()
    base = {"model": oracle.path, "model_params": oracle.P_TRUE}
    with pytest.raises(ValueError, match=match):
        AdaptiveController({**base, **params})


@pytest.mark.parametrize("model, match", [
    ("no_such_package.models:Arm", "cannot import module 'no_such_package.models'"),
    ("controllers.bmflc:NoSuchModel", "has no class 'NoSuchModel'; classes there: .*BMFLC"),
    ("controllers.bmflc.BMFLC", "does not implement plant.model.RigidBodyModel; missing: n_q"),
])
def test_bad_model_path_raises_clear_errors(model, match):
    with pytest.raises(ValueError, match=match):
        AdaptiveController({"model": model})


def test_bad_spelling_and_unknown_parameter_are_validation_errors(oracle):
    from pydantic import ValidationError
    with pytest.raises(ValidationError, match="is not a class path"):
        AdaptiveController({"model": "os.system('x')"})
    with pytest.raises(ValidationError, match="for your own module write 'os.path:join'"):
        AdaptiveController({"model": "os.path.join"})
    with pytest.raises(ValidationError, match="K_1"):
        AdaptiveController({"model": oracle.path, "K_1": 4.0})
    with pytest.raises(ValidationError, match="Gamma_bmflc_inv"):
        AdaptiveController({"model": oracle.path, "Gamma_bmflc_inv": -2.0})


def test_runtime_parameter_changes(oracle):
    arm = oracle.TwoLinkArm(**oracle.P_TRUE)
    ctrl = AdaptiveController({"model": oracle.path, "model_params": oracle.P_TRUE,
                               "Gamma_inv": 0.0})
    ctrl.set_parameter("K1", 2.0)
    state = next(random_states(np.random.default_rng(7), 1))
    set_inputs(ctrl, *state)
    ctrl.step(0.0)
    u2, _ = hand_law(arm, *state, 2.0 * np.eye(2), 16.0 * np.eye(2))
    np.testing.assert_allclose(ctrl.u2.v, u2, rtol=1e-12)
    with pytest.raises(ValueError, match="'bmflc_step_hz' is fixed during a run; tunable: K1"):
        ctrl.set_parameter("bmflc_step_hz", 0.5)
    assert ctrl.p.bmflc_step_hz == 0.1
    with pytest.raises(ValueError, match="R_inv: must be positive definite"):
        ctrl.set_parameter("R_inv", -1.0)          # the Params refuse it; nothing changes
    assert ctrl.p.R_inv == 0.0625
    np.testing.assert_array_equal(ctrl.R, 16.0 * np.eye(2))


def test_default_model_is_the_wrist_model_path():
    assert AdaptiveController.Params().model == "plant.wrist.reduced.WristModel"


def test_bad_runtime_inputs_raise_located_errors(oracle):
    from cosim.errors import BlockError
    ctrl = AdaptiveController({"model": oracle.path, "model_params": oracle.P_TRUE})
    ctrl.r.v[:] = [0.0, np.nan]
    with pytest.raises(BlockError, match=r"at t = 0.008 s: u2 is not finite \(non-finite input"
                                         r"\(s\) r\)"):
        ctrl.step(0.008)

    class Singular(oracle.TwoLinkArm):
        def J_ue(self, q):
            return np.array([[1.0, 2.0], [2.0, 4.0]])

    bad = AdaptiveController({"model": Singular})
    with pytest.raises(BlockError, match="J_ue is singular at q = \\[0.0, 0.0\\]"):
        bad.step(0.0)
