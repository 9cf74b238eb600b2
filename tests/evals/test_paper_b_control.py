"""Paper B's interaction-control findings on its scenarios (scenarios/paper_b/fig6*, fig7*,
fig9*), end to end: the Exudyn sea_arm_plant FMU, the human C FMU, the blocks of
controllers/ and the VAE grader of planners/.

* F1 (Table II recovered): fig6_friction_id.yaml, 600 s, on Table II and on a second friction
  set given by --set. What is asserted: adaptation, not tuning (each run's identified curve is
  near its own plant's friction and far from the other set's). The paper's tolerances
  (parameters within 10 %, J4's quadratic within 20 %, the curve within 0.1 N.m) are an
  expected failure, kept strict so that it reports when they start to hold.
* F2 (compensation halves the error): fig7_no_compensation.yaml against fig7_compensation.yaml
  (which reads the Table II identification run through psi0_from); paper 0.068 -> 0.034 rad.
* F5 (Fig. 9, w escalates then relaxes): fig9_hold.yaml with the project's healthy grader;
  max w during the hold > 10.5, w 1 s after the release < 6.5.

The numbers are printed for the notes (pytest -s).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import exocosim
from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParams

S = Path(__file__).resolve().parents[2] / "scenarios" / "paper_b"
pytestmark = pytest.mark.slow

SET_2 = {"friction_coulomb_nm": (3.0, 1.5, 0.0, 2.5, 0.0),
         "friction_viscous_nms_per_rad": (0.8, 1.2, 0.0, 2.0, 0.0),
         "friction_quadratic_nms2_per_rad2": (0.2, 0.3, 0.0, 1.0, 0.0)}
JOINTS = (1, 2, 4)


def set_2_overrides() -> list[str]:
    return [f"plant.{name}[{j}]={values[j - 1]}" for name, values in SET_2.items()
            for j in JOINTS]


def run(name: str, out: Path, *sets: str):
    logging.getLogger("cosim").setLevel(logging.ERROR)
    r = exocosim.run(S / f"{name}.yaml", list(sets), out=out, progress=False)
    assert r.result.complete, r.result.error
    return r


def metric(r, name: str) -> np.ndarray:
    """The scenario's metric ``name`` (one value per element) from the run's folder."""
    rows = pd.read_csv(r.folder / "metrics.csv")
    return rows[rows.metric == name].value.to_numpy()


def columns(df, name: str, n: int) -> np.ndarray:
    return df[[f"{name}[{i}]" for i in range(1, n + 1)]].to_numpy()


def friction_fit(r, params: SeaArmParams) -> dict:
    """psi_hat at the end and the curve error per joint over the speeds visited."""
    model = SeaArmModel(params)
    df = r.result.signals
    psi_hat = columns(df, "friction.psi_hat", 9)[-1]
    qd = columns(df, "plant.qd", 3)
    v = np.linspace(qd.min(0), qd.max(0), 400)
    curve = np.array([model.friction(x) for x in v])
    fit = np.array([model.friction(x, psi_hat) for x in v])
    return {"psi": model.psi, "psi_hat": psi_hat, "v": v, "curve": curve, "fit": fit,
            "rel": (psi_hat - model.psi) / np.abs(model.psi),
            "curve_error": np.abs(fit - curve).max(0)}


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("paper_b_control")


@pytest.fixture(scope="module")
def identification(out):
    """The 600 s identification on Table II and on the second set."""
    table_ii = run("fig6_friction_id", out / "table_ii")
    second = run("fig6_friction_id", out / "set_2", *set_2_overrides())
    fits = {"table_ii": friction_fit(table_ii, SeaArmParams()),
            "set_2": friction_fit(second, SeaArmParams(**SET_2))}
    for name, f in fits.items():
        print(f"\n{name}: psi   {np.round(f['psi'], 3)}\n{name}: psi^  "
              f"{np.round(f['psi_hat'], 3)}\n{name}: rel   {np.round(f['rel'], 3)}\n"
              f"{name}: curve error per joint {np.round(f['curve_error'], 3)} N.m over "
              f"{np.round(f['v'][0], 2)} .. {np.round(f['v'][-1], 2)} rad/s")
    return {"runs": {"table_ii": table_ii, "set_2": second}, "fits": fits}


def test_identification_adapts_to_the_plant_F1(identification):
    """Each run's identified curve is at most half as far from its own plant's friction as
    from the other set's (the two differ by 1.5-5 N.m over these speeds; measured: 3.3x or
    more), and within a quarter of the friction it started without (psi_hat(0) = 0;
    measured: 18 % or less): adaptation, not tuning."""
    f1, f2 = identification["fits"]["table_ii"], identification["fits"]["set_2"]
    for own, other in ((f1, f2), (f2, f1)):
        to_own = own["curve_error"]
        other_curve = np.array([SeaArmModel(SeaArmParams(**({} if other is f1 else SET_2)))
                                .friction(x) for x in own["v"]])
        to_other = np.abs(own["fit"] - other_curve).max(0)
        print(f"curve error to its own plant {np.round(to_own, 3)}, to the other set "
              f"{np.round(to_other, 3)} N.m")
        assert np.all(to_own < 0.5 * to_other)
        initial = np.abs(own["curve"]).max(0)               # psi_hat(0) = 0
        assert np.all(to_own < 0.25 * initial)


@pytest.mark.xfail(strict=True, reason=(
    "F1 at the paper's tolerances is not reproduced on this plant: the weakest direction of "
    "E[Y^T Y] (1/400 of the strongest) takes up the SEA's unmodelled torque terms, and Table "
    "II's negative friction slopes behind the spring (J4, J2 at speed) make the link-spring "
    "mode unstable (stick-slip), see tests/controllers/sea_arm/test_impedance_stability.py"))
@pytest.mark.parametrize("which", ["table_ii", "set_2"])
def test_paper_tolerances_F1(identification, which):
    f = identification["fits"][which]
    tol = np.full(9, 0.10)
    tol[8] = 0.20                                          # J4's quadratic
    assert np.all(np.abs(f["rel"]) <= tol)
    assert np.all(f["curve_error"] <= 0.1)


def test_compensation_halves_the_error_F2(identification, out):
    psi_run = identification["runs"]["table_ii"].folder
    off = run("fig7_no_compensation", out / "fig7")
    on = run("fig7_compensation", out / "fig7", f"friction.psi0_from={psi_run}")
    e_off, e_on = metric(off, "mean_abs_error")[0], metric(on, "mean_abs_error")[0]
    psi_used = columns(on.result.signals, "friction.psi_hat", 9)[0]
    assert np.array_equal(psi_used, identification["fits"]["table_ii"]["psi_hat"])
    ratio = e_on / e_off
    print(f"\nmean_abs_error: without compensation {e_off:.4f} rad (paper 0.068), with "
          f"{e_on:.4f} rad (paper 0.034); ratio {ratio:.3f} (paper 0.50)")
    assert 0.0 < ratio <= 0.5
    assert 0.002 < e_off < 0.2


def test_weight_escalates_during_the_hold_and_relaxes_F5(out):
    held = run("fig9_hold", out / "fig9")
    w_hold = metric(held, "max w during the hold")[0]
    w_after = metric(held, "w 1 s after the release")[0]
    sig = held.result.signals
    w = sig["controller.w"].to_numpy()
    t = sig.index.to_numpy()
    imp = metric(held, "RMS impedance error")
    tau_w = np.sqrt(np.mean((columns(sig, "observer.tau_e_hat", 3) / w[:, None])[t >= 1.0] ** 2,
                            axis=0))
    print(f"\nw: before the hold {w[t < 3.0].max():.2f}, max during {w_hold:.2f} (paper: > "
          f"10.5), 1 s after the release {w_after:.2f} (< 6.5); RMS impedance error "
          f"{np.round(imp, 3)} N.m against RMS(tau_e_hat / w) {np.round(tau_w, 3)} N.m")
    assert 10.5 < w_hold <= 15.0
    assert 6.0 <= w_after < 6.5
    assert w[t < 2.9].max() < 10.5                        # it is the hold that raises w
