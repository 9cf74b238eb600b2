"""Every paper A scenario gives the numbers it gave when the reference was stored.

Oracle: stored results of short runs (1 s, every output of every component, every 10th tick,
float64) in ``reference/paper_a_short.npz``, made by this file run as a script::

    python tests/evals/test_reference_results.py --regenerate

Regenerate only on purpose (a deliberate change of a model or of its numbers), never to make
this test pass after a refactoring: a refactoring must not change a signal.

The runs are shortened to 1 s (the SVR window of m = mu = 100 is full at 0.8 s, so every
planner's steady path runs) and the update stop of Figs. 6-7 is moved from 40 s to 0.9 s, so
that the frozen path runs too. Columns that are constant over the run are not stored (they
are checked against their stored constant).

Outputs added to a component since the reference was stored are not compared (a new output
changes no signal); a stored signal that is gone fails.

Tolerance: 1e-12 of each column's largest magnitude, in the environment that stored the
reference (same numpy, numba, scipy, BLAS and CPU vector extensions; the same scenario, seed
and backend give identical bytes there). In another environment the compiled steps round
differently (numpy's SIMD exp against libm's, BLAS kernels chosen per CPU), and the SVR
window's conditioning (cond(Pi) ~ 3e5 with Eq. (49)) amplifies one ulp to ~1e-8 of a
signal's scale within a second; there the tolerance is :data:`OTHER_ENV_TOL` (and signals at
rounding level are compared on the scale :data:`OTHER_ENV_FLOOR`), and the test says so.
"""

from __future__ import annotations

import logging
import platform
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios" / "paper_a"
STORE = Path(__file__).resolve().parent / "reference" / "paper_a_short.npz"
CASES = ("fig3_impedance", "fig3_svr", "fig5_pd", "fig5_pid", "fig6_m25", "fig6_m50",
         "fig6_m100", "fig7_online", "fig8_disturbed", "fig9_bmflc", "fig10_iir5")
#: overrides of every reference run; the Figs. 6-7 stop moves inside the run
SHORT = ["duration=1s", "record=[]"]
STOP = ["events=[{at: 0.9 s, set: {planner.update: false}}]"]
EVERY = 10
TOL = 1e-12
OTHER_ENV_TOL = 1e-6
#: in another environment, columns at rounding level (plant.constraint_error, ~1e-13) are
#: compared on this scale instead of their own
OTHER_ENV_FLOOR = 1e-9

pytestmark = pytest.mark.slow


def overrides(case: str) -> list[str]:
    return SHORT + (STOP if case.startswith("fig6") else [])


def environment() -> str:
    """What decides the rounding of the compiled and BLAS steps on this machine."""
    import numba
    import numpy
    import scipy

    cpu = ""
    try:
        flags = Path("/proc/cpuinfo").read_text().split("flags", 1)[1].split("\n", 1)[0]
        cpu = " ".join(f for f in ("avx2", "fma", "avx512f") if f in flags.split())
    except (OSError, IndexError):
        cpu = platform.processor()
    blas = numpy.show_config(mode="dicts")["Build Dependencies"]["blas"]
    return (f"numpy {numpy.__version__}, numba {numba.__version__}, scipy {scipy.__version__}, "
            f"blas {blas.get('name')} {blas.get('version')}, {platform.machine()} {cpu}")


def run_case(case: str) -> tuple[list[str], np.ndarray]:
    import exocosim

    logging.getLogger("cosim").setLevel(logging.ERROR)
    res = exocosim.simulate(SCENARIOS / f"{case}.yaml", overrides(case), progress=False)
    assert res.complete, f"{case}: {res.error}"
    return list(res.signals.columns), res.signals.to_numpy()


def regenerate() -> None:
    out: dict[str, np.ndarray] = {"environment": np.array(environment())}
    for case in CASES:
        cols, data = run_case(case)
        const = np.all(data == data[0], axis=0)
        out[f"{case}/columns"] = np.array(cols)
        out[f"{case}/constant"] = const
        out[f"{case}/first_row"] = data[0]
        out[f"{case}/rows"] = data[::EVERY][:, ~const]
        print(f"{case}: {data.shape[1]} columns, {int(const.sum())} constant")
    STORE.parent.mkdir(exist_ok=True)
    np.savez_compressed(STORE, **out)
    print(f"wrote {STORE} ({STORE.stat().st_size / 1e3:.0f} kB)")


@pytest.fixture(scope="module")
def reference():
    if not STORE.exists():
        pytest.fail(f"{STORE} is missing; make it with "
                    "'python tests/evals/test_reference_results.py --regenerate'")
    with np.load(STORE) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("case", CASES)
def test_scenario_gives_the_stored_numbers(case, reference):
    cols, data = run_case(case)
    stored = reference[f"{case}/columns"].tolist()
    missing = [c for c in stored if c not in cols]
    assert not missing, f"{case}: signals gone: {missing}"
    data = data[:, [cols.index(c) for c in stored]]   # outputs added since are not compared
    const = reference[f"{case}/constant"]
    np.testing.assert_array_equal(data[0], reference[f"{case}/first_row"])
    same_env = str(reference["environment"]) == environment()
    tol = TOL if same_env else OTHER_ENV_TOL
    if not same_env:
        print(f"reference stored in '{reference['environment']}', running in "
              f"'{environment()}': tolerance {tol:g}")
    np.testing.assert_array_equal(data[:, const], np.broadcast_to(data[0, const],
                                                                  data[:, const].shape))
    got, ref = data[::EVERY][:, ~const], reference[f"{case}/rows"]
    scale = np.abs(ref).max(axis=0)
    if not same_env:
        scale = np.maximum(scale, OTHER_ENV_FLOOR)
    err = np.abs(got - ref).max(axis=0) / scale
    names = np.array(stored)[~const]
    worst = np.argsort(err)[::-1][:3]
    assert err.max() <= tol, (f"{case}: largest deviation relative to the column's scale: "
                              + ", ".join(f"{names[i]} {err[i]:.3g}" for i in worst))


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        sys.exit("usage: python tests/evals/test_reference_results.py --regenerate")
    sys.path.insert(0, str(ROOT))
    regenerate()
