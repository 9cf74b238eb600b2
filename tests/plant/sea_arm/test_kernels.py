"""The numba kernel of the SEA arm's M, C and g against the numpy reference."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParams


@pytest.mark.parametrize("params", [SeaArmParams(), SeaArmParams(active_joints=(1, 2, 3, 4, 5),
                                                                  j0_locked=False),
                                    SeaArmParams(active_joints=(4,))])
def test_kernel_equals_the_reference(params):
    ref = SeaArmModel(params, backend="numpy", inertia_scale=1.1, gravity_scale=0.9)
    fast = SeaArmModel(params, backend="numba", inertia_scale=1.1, gravity_scale=0.9)
    assert (ref.backend, fast.backend) == ("numpy", "numba")
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, qd = rng.uniform(-2, 2, ref.n_q), rng.uniform(-3, 3, ref.n_q)
        for a, b in zip(ref.terms(q, qd), fast.terms(q, qd)):
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)


def test_copies_and_pickles_keep_the_backend():
    m = SeaArmModel(backend="numba")
    q, qd = np.array([0.3, 0.2, 1.0]), np.array([0.5, -0.1, 0.2])
    for other in (copy.deepcopy(m), pickle.loads(pickle.dumps(m))):
        assert other.backend == "numba"
        for a, b in zip(m.terms(q, qd), other.terms(q, qd)):
            np.testing.assert_array_equal(a, b)


def test_bad_backend_is_named():
    with pytest.raises(ValueError, match="backend"):
        SeaArmModel(backend="fortran")


def test_without_velocities_only_m_and_g():
    fast, ref = SeaArmModel(backend="numba"), SeaArmModel(backend="numpy")
    q = np.array([0.4, -0.2, 1.1])
    M, C, g = fast.terms(q)
    assert C is None
    np.testing.assert_allclose(M, ref.M(q), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(g, ref.g(q), rtol=1e-12, atol=1e-14)
