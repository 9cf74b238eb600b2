"""FrictionAdaptation, Eq. (14)-(15), step by step: the regressor against the plant's friction
law, the Euler update against its closed form, the freeze, and psi_hat(0) from a previous run."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from controllers._common import ControllerConfigError
from controllers.friction import (
    FrictionAdaptation,
    load_psi_hat,
    regressor,
    regressor_matrix,
    save_psi_hat,
)
from plant.sea_arm.model import SeaArmModel

TABLE_II = [4.014, -1.012, 0.311, 2.251, 0.848, -1.118, 6.136, -18.632, 16.428]


def test_regressor_is_the_plants_friction_law():
    model = SeaArmModel()
    rng = np.random.default_rng(3)
    for qd in rng.normal(0.0, 0.5, (50, 3)).tolist() + [[0.0, 1e-4, -0.004]]:
        qd = np.asarray(qd)
        assert np.array_equal(regressor_matrix(qd, 0.005), model.Y(qd))
        # tau_f = Y psi with psi = Table II is the plant's friction (opposing motion)
        assert np.allclose(regressor_matrix(qd, 0.005) @ TABLE_II, model.friction(qd),
                           rtol=0, atol=1e-13)
        assert np.all(np.sign(model.friction(qd)) == -np.sign(qd))


def _block(**kw):
    b = FrictionAdaptation(kw)
    b.reset()
    return b


def test_output_and_euler_update_closed_form():
    psi0 = np.linspace(-1.0, 1.0, 9)
    b = _block(psi0=psi0.tolist(), Gamma=[1.0, 0.5, 0.5], alpha=10.0)
    q, qd = np.array([0.1, 0.2, 0.3]), np.array([0.4, -0.05, 0.002])
    q_f, qd_f = np.array([0.12, 0.18, 0.31]), np.array([0.35, -0.02, 0.0])
    b.q.v[:], b.qd.v[:], b.q_f.v[:], b.qd_f.v[:] = q, qd, q_f, qd_f
    N, T = 25, b.period_s
    Y = regressor_matrix(qd, 0.005)
    gamma = np.tile([1.0, 0.5, 0.5], 3)
    s = qd - qd_f + 10.0 * (q - q_f)                        # the bracket of Eq. (15)
    for k in range(N):
        b.step(k * T)
        expected = psi0 + k * T * gamma * (Y.T @ s)         # psi_hat_k (Y constant here)
        assert np.allclose(b.psi_hat_out.v, expected, rtol=0, atol=1e-13)
        assert np.allclose(b.tau_f_hat.v, Y @ expected, rtol=0, atol=1e-13)


def test_freeze_by_event_keeps_the_estimate_and_the_compensation():
    b = _block()
    b.q.v[:], b.qd.v[:] = [0.1, 0.0, 0.0], [0.5, -0.5, 0.3]
    for k in range(10):
        b.step(k * 0.004)
    b.set_parameter("update", False)
    frozen = b.psi.ravel().copy()          # the estimate after the last adapted step
    assert np.any(frozen != 0.0)
    for k in range(10, 20):
        b.step(k * 0.004)
    assert np.array_equal(b.psi_hat_out.v, frozen)
    assert np.allclose(b.tau_f_hat.v, regressor_matrix(b.qd.v, 0.005) @ frozen, atol=1e-14)
    with pytest.raises(ValueError, match="'n_joints' is fixed during a run"):
        b.set_parameter("n_joints", 2)
    assert FrictionAdaptation.Params.tunable_fields() == ("alpha", "Gamma", "update")


def test_gamma_per_joint_diagonal():
    g = [1.0, 0.5, 0.5, 2.0, 1.0, 1.0, 3.0, 1.5, 1.5]
    b = _block(Gamma=g)
    b.qd.v[:] = [0.2, 0.2, 0.2]
    b.step(0.0)
    b.step(0.004)
    step = b.psi_hat_out.v / (0.004 * np.array(g))
    assert np.allclose(step, regressor(b.qd.v, 0.005).ravel() * 0.2, rtol=1e-12)


def _run_folder(tmp_path, name, rows, component="friction", complete=True):
    d = tmp_path / name
    d.mkdir()
    cols = {f"{component}.psi_hat[{i}]": [r[i - 1] for r in rows] for i in range(1, 10)}
    pd.DataFrame(cols, index=pd.Index(np.arange(len(rows)) * 0.004, name="t")).to_parquet(
        d / "signals.parquet")
    (d / "run.json").write_text(json.dumps({"complete": complete}))
    return d


def test_psi0_from_a_run_folder_prefix_and_json(tmp_path):
    last = np.array(TABLE_II)
    run = _run_folder(tmp_path, "paper_b_fig6_friction_id-20250101-120000",
                      [np.zeros(9), 0.5 * last, last])
    assert np.array_equal(load_psi_hat(run, 9), last)
    b = _block(psi0_from=str(run))
    assert np.array_equal(b.psi_hat_out.v, last)
    # a prefix picks the newest complete run; an incomplete newer one is skipped
    _run_folder(tmp_path, "paper_b_fig6_friction_id-20250101-130000", [2 * last],
                complete=False)
    b = _block(psi0_from=str(tmp_path / "paper_b_fig6_friction_id"), psi0=[9.0] * 9)
    assert np.array_equal(b.psi_hat_out.v, last)           # psi0_from wins over psi0
    out = tmp_path / "psi_hat.json"
    assert np.array_equal(save_psi_hat(run, out, 9), last)
    assert np.array_equal(_block(psi0_from=str(out)).psi_hat_out.v, last)


def test_psi0_from_errors_name_what_is_missing(tmp_path):
    with pytest.raises(ControllerConfigError, match="run the identification scenario"):
        _block(psi0_from=str(tmp_path / "nothing_here"))
    run = _run_folder(tmp_path, "other-1", [np.ones(9)], component="fric")
    with pytest.raises(ControllerConfigError, match=r"friction\.psi_hat\[1\]"):
        _block(psi0_from=str(run))
    assert np.array_equal(_block(psi0_from=str(run), psi0_component="fric").psi_hat_out.v,
                          np.ones(9))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"psi_hat": [1.0, 2.0]}))
    with pytest.raises(ControllerConfigError, match="9 finite numbers"):
        _block(psi0_from=str(bad))
