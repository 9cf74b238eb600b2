"""The paper B blocks through the master: SafetyGrader (planners.vae) and SafeMPCPlanner
(planners.mpc) wired to a constant source, on the 1 ms clock with the blocks at 250 Hz."""

from __future__ import annotations

import logging
import re

import numpy as np
import pytest

import exocosim
from cosim.block import Block, BlockParams, Output
from cosim.errors import ScenarioError
from planners.demos import healthy_demonstrations, resample, stack_phase
from planners.mpc import SafeMPCPlanner as SafeMPCPlannerBlock
from planners.promp import ProMP
from planners.vae import SafetyGrader as SafetyGraderBlock
from planners.vae import VAEGrader

H = 0.004
HEALTHY_Q = [0.2, 0.4, 0.9]
ODD_TAU = [12.0, -3.0, 6.0]                 # far from the healthy torques: s ~ 100
MILD_TAU = [3.0, 5.0, 3.0]                  # near them: s ~ 2 (it depends on the training)
CALM_TAU = [2.09, 4.09, 2.27]               # the stand-in torque G sin(q): s < 1


class ConstantSource(Block):
    """q and tau_o held at the parameters' values (250 Hz)."""

    class Params(BlockParams):
        q_rad: list[float] = [0.0, 0.0, 0.0]
        tau_o_nm: list[float] = [0.0, 0.0, 0.0]

    @classmethod
    def ports(cls, p):
        return [Output("q", 3, "rad"), Output("tau_o", 3, "N.m")]

    def setup(self) -> None:
        self.q, self.tau_o = self.outputs["q"], self.outputs["tau_o"]

    def step(self, t: float) -> None:
        self.q.v[:] = self.p.q_rad
        self.tau_o.v[:] = self.p.tau_o_nm


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper_b_blocks")
    demos = healthy_demonstrations(3, 10, seed=1)
    q, dq = stack_phase([resample(d) for d in demos][:7])
    promp_file = ProMP().fit(q, dq).save(folder / "promp.npz")
    qs, taus = np.vstack([d.q for d in demos]), np.vstack([d.tau_o for d in demos])
    grader_file = VAEGrader(backend="numpy").fit(qs, taus, steps=500).save(folder / "vae.npz")
    return {"promp": str(promp_file), "vae": str(grader_file)}


def scenario(files, planner=None, tau=ODD_TAU, duration=1.0):
    return {"name": "paper_b_blocks", "duration": duration, "step": 0.001,
            "components": {
                "src": {"block": f"{__file__}:ConstantSource",
                        "parameters": {"q_rad": HEALTHY_Q, "tau_o_nm": tau}},
                "grader": {"block": "planners.vae.SafetyGrader",
                           "parameters": {"weights_file": files["vae"]}},
                "planner": {"block": "planners.mpc.SafeMPCPlanner",
                            "parameters": {"promp_file": files["promp"], "start_s": 0.2,
                                           **(planner or {})}}},
            "connections": ["src.q -> grader.q", "src.tau_o -> grader.tau_o",
                            "grader.s -> planner.s", "grader.ds_dq -> planner.ds_dq",
                            "grader.ds_dtau -> planner.ds_dtau", "src.tau_o -> planner.tau_o"],
            "record": ["grader.s", "grader.ds_dq", "grader.ds_dtau", "planner.q_d",
                       "planner.qd_d", "planner.qdd_d", "planner.phase", "planner.mpc_ok",
                       "planner.mpc_fail_count"]}


def cols(df, name, n=3):
    return df[[f"{name}[{i}]" for i in range(1, n + 1)]].to_numpy()


def block_ticks(df):
    """The outputs of the blocks' own steps (every 4 ms), indexed by the step's time: the
    master records the values after the tick at t under t + 1 ms (the end of the tick)."""
    t = df.index.to_numpy() - 0.001
    keep = np.isclose(np.mod(t + 1e-9, H), 1e-9, atol=1e-7) & (t > -1e-9)
    out = df[keep].copy()
    out.index = np.round(t[keep], 9)
    return out


def test_safety_grader_block_outputs_the_grader_score_and_gradients(files):
    res = exocosim.simulate(scenario(files, {"mpc": False}, duration=0.1))
    assert res.complete, res.error
    ref = VAEGrader.load(files["vae"], backend="numpy").score_grad_checked(
        np.array(HEALTHY_Q), np.array(ODD_TAU))
    df = res.signals.iloc[10:]
    np.testing.assert_allclose(df["grader.s"], ref[0], rtol=1e-12)
    np.testing.assert_allclose(cols(df, "grader.ds_dq"), np.tile(ref[1:4], (len(df), 1)),
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(cols(df, "grader.ds_dtau"), np.tile(ref[4:], (len(df), 1)),
                               rtol=1e-10, atol=1e-12)
    assert ref[0] > 10.0                                   # an anomalous input on purpose
    assert res.units["grader.ds_dq[1]"] == "1/rad"


def test_planner_without_mpc_outputs_the_promp_mean(files):
    res = exocosim.simulate(scenario(files, {"mpc": False}))
    df = block_ticks(res.signals)
    t = df.index.to_numpy()
    pm = ProMP.load(files["promp"])
    z = np.clip((t - 0.2) / 6.0, 0, 1)
    q, qd, qdd = pm.mean(z, 6.0)
    before = t < 0.2
    qd[before] = qdd[before] = 0.0
    np.testing.assert_allclose(cols(df, "planner.q_d"), q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cols(df, "planner.qd_d"), qd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cols(df, "planner.qdd_d"), qdd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(df["planner.phase"], z, atol=1e-12)


def test_planner_with_mpc_is_smooth_and_moves_against_the_score_gradient(files):
    res = exocosim.simulate(scenario(files, tau=MILD_TAU))
    assert res.complete, res.error
    df = block_ticks(res.signals)
    assert (df["planner.mpc_ok"] == 1).all() and (df["planner.mpc_fail_count"] == 0).all()
    q, qd, u = cols(df, "planner.q_d"), cols(df, "planner.qd_d"), cols(df, "planner.qdd_d")
    # exact constant-acceleration integration between block steps: q_d never jumps
    np.testing.assert_allclose(q[1:], q[:-1] + qd[:-1] * H + 0.5 * u[:-1] * H * H, atol=1e-12)
    np.testing.assert_allclose(qd[1:], qd[:-1] + u[:-1] * H, atol=1e-12)
    assert np.abs(u).max() <= 5.0 + 1e-6 and np.abs(qd).max() <= 1.5 + 1e-6
    # u changes only at the solves, every 5 block steps (20 ms) from the start at 0.2 s
    um = u[df.index.to_numpy() >= 0.2]
    changed = np.flatnonzero(np.any(um[1:] != um[:-1], axis=1)) + 1
    assert changed.size > 10 and np.all(changed % 5 == 0)
    # the MPC lowers the predicted s: the plan leaves the ProMP mean against ds/dq
    t = df.index.to_numpy()
    mean = ProMP.load(files["promp"]).mean(np.clip((t - 0.2) / 6.0, 0, 1), 6.0)[0]
    g = cols(df, "grader.ds_dq")[-1]
    dev = q[-1] - mean[-1]
    assert dev @ g < -0.2 * np.linalg.norm(dev) * np.linalg.norm(g)
    assert np.abs(dev).max() > 1e-3


def test_fast_and_cvxpy_solvers_give_the_same_plan_in_the_block(files):
    runs = [block_ticks(exocosim.simulate(scenario(files, {"solver": s, "tol": 1e-13},
                                                   duration=0.5)).signals)
            for s in ("fast", "cvxpy")]
    np.testing.assert_allclose(cols(runs[0], "planner.q_d"), cols(runs[1], "planner.q_d"),
                               rtol=0, atol=1e-8)


def test_a_failing_mpc_holds_the_promp_reference_and_counts(files, caplog):
    # a range of motion that excludes the start pose of joint 3: every solve is infeasible
    pm = ProMP.load(files["promp"])
    q0 = pm.mean(np.array([0.0]), 6.0)[0][0]
    bounds = {"q_min_rad": [-1.0, -1.0, q0[2] + 0.1], "q_max_rad": [2.0, 2.0, 2.5]}
    with caplog.at_level(logging.WARNING, logger="planners.mpc"):
        res = exocosim.simulate(scenario(files, bounds, duration=0.6))
    assert res.complete, res.error
    df = block_ticks(res.signals)
    after = df[df.index.to_numpy() >= 0.2]
    assert (after["planner.mpc_ok"] == 0).all()
    assert after["planner.mpc_fail_count"].iloc[-1] == 20           # one per 20 ms in 0.4 s
    # an infeasible QP: the Riccati solver ends by its iteration limit or numerically
    assert re.search(r"MPC solve failed \((MaxIterations|NumericalError)\), failure 1;",
                     caplog.text)
    # the fallback is a critically damped return (10 rad/s) to the ProMP mean: the start pose
    # was held at rest while the mean starts with a small velocity, so the error rises to
    # e(t) = v(0) t exp(-w t): at most |v(0)| / (e w), and 4 e^-3 = 0.2 of that 0.4 s later
    t = after.index.to_numpy()
    err = np.abs(cols(after, "planner.q_d") - pm.mean(np.clip((t - 0.2) / 6.0, 0, 1), 6.0)[0])
    v0 = np.abs(pm.mean(np.array([0.0]), 6.0)[1][0])
    assert np.all(err.max(0) <= v0 / (np.e * 10) * 1.1 + 1e-9)
    assert np.all(err[-1] <= 0.35 * err.max(0) + 1e-9)


def test_hold_after_the_end_and_repeat(files):
    short = {"duration_s": 0.3, "mpc": False}
    df = block_ticks(exocosim.simulate(scenario(files, short, duration=0.8)).signals)
    end = ProMP.load(files["promp"]).mean(np.array([1.0]), 0.3)[0][0]
    late = df[df.index.to_numpy() > 0.5 + 1e-9]
    np.testing.assert_allclose(cols(late, "planner.q_d"), np.tile(end, (len(late), 1)),
                               atol=1e-12)
    assert (cols(late, "planner.qd_d") == 0).all() and (late["planner.phase"] == 1).all()
    df = block_ticks(exocosim.simulate(scenario(files, {**short, "repeat": True},
                                                duration=0.8)).signals)
    t = df.index.to_numpy()
    np.testing.assert_allclose(df["planner.phase"], np.where(t < 0.2, 0, ((t - 0.2) % 0.3) / 0.3),
                               atol=1e-9)
    df = block_ticks(exocosim.simulate(scenario(files, {"duration_s": 0.3}, tau=CALM_TAU,
                                                duration=0.8)).signals)
    late = df[df.index.to_numpy() > 0.7]                # MPC on: settles on the end pose
    assert np.abs(cols(late, "planner.q_d") - end).max() < 0.05


def test_bad_parameters_are_located(files, tmp_path):
    bad = scenario(files, {"dt_mpc_s": 0.01})
    with pytest.raises(ScenarioError, match="whole multiple of the block period"):
        exocosim.simulate(bad)
    bad = scenario(files)
    bad["components"]["grader"]["parameters"]["weights_file"] = str(tmp_path / "none.npz")
    with pytest.raises(ScenarioError,
                       match=r"components.grader.parameters.weights_file.*not found"):
        exocosim.simulate(bad)
    bad = scenario(files)
    bad["components"]["grader"]["parameters"]["n"] = 2
    with pytest.raises(ScenarioError, match=r"size mismatch connecting 'src.q' \(3 element"):
        exocosim.simulate(bad)
    with pytest.raises(ValueError, match="is for 3 joints, the block has n = 2"):
        SafetyGraderBlock({"weights_file": files["vae"], "n": 2})
    with pytest.raises(ValueError, match="has 3 joints, the block has n = 2"):
        SafeMPCPlannerBlock({"promp_file": files["promp"], "n": 2,
                             "q_min_rad": [-1, -1], "q_max_rad": [1, 1]})
    bad = scenario(files, {"horizn": 10})
    with pytest.raises(ScenarioError, match="no parameter 'horizn'"):
        exocosim.simulate(bad)


def test_blocks_copy_and_pickle_with_their_state(files):
    import copy
    import pickle

    grader = SafetyGraderBlock({"weights_file": files["vae"]})
    planner = SafeMPCPlannerBlock({"promp_file": files["promp"], "start_s": 0.0})
    for blk in (grader, planner):
        blk.reset()
    grader.q.v[:], grader.tau_o.v[:] = HEALTHY_Q, MILD_TAU
    grader.step(0.0)
    planner.s.v[:], planner.ds_dq.v[:] = grader.s.v, grader.ds_dq.v
    for k in range(7):
        planner.step(k * H)
    k = 7
    for make in (copy.deepcopy, lambda b: pickle.loads(pickle.dumps(b))):
        twin = make(planner)
        for _ in range(23):                         # across solves (every 5 steps)
            outs = []
            for blk in (planner, twin):
                blk.step(k * H)
                outs.append(blk.q_d.v.copy())
            np.testing.assert_array_equal(*outs)
            k += 1
        assert twin.mpc is not planner.mpc and twin.x_q is not planner.x_q
    g2 = pickle.loads(pickle.dumps(grader))
    g2.step(0.0)
    np.testing.assert_array_equal(g2.ds_dq.v, grader.ds_dq.v)
    assert g2.grader.backend == grader.grader.backend
    g2.grader.theta[0] += 1.0                          # the views follow the copied vector
    assert g2.grader.w["W1"][0, 0] == g2.grader.theta[0]


def test_events_switch_the_mpc_off_and_fixed_fields_are_refused(files):
    scn = scenario(files, tau=MILD_TAU)
    scn["events"] = [{"at": 0.5, "set": {"planner.mpc": False}}]
    df = block_ticks(exocosim.simulate(scn).signals)
    t = df.index.to_numpy()
    mean = ProMP.load(files["promp"]).mean(np.clip((t - 0.2) / 6.0, 0, 1), 6.0)[0]
    dev = np.abs(cols(df, "planner.q_d") - mean).max(1)
    assert dev[(t > 0.3) & (t < 0.5)].max() > 1e-4 and dev[t >= 0.5].max() < 1e-12
    scn["events"] = [{"at": 0.5, "set": {"planner.horizon": 10}}]
    with pytest.raises(ScenarioError, match="horizon"):
        exocosim.simulate(scn)
