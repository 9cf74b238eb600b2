"""The adaptive controller's actuator torques stay inside tau_max_nm for any state, reference
and limits (hypothesis), with adaptation running, on the wrist model (numba step) and with
BMFLC on."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.adaptive import AdaptiveController

vec = st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0))


@settings(max_examples=40, deadline=None)
@given(q=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.4, 0.8)), qd=vec, r=vec, rd=vec, rdd=vec,
       tau_max=st.tuples(st.floats(1e-3, 5.0), st.floats(1e-3, 5.0)), bmflc=st.booleans(),
       gamma=st.floats(0.0, 10.0))
def test_actuator_torques_never_exceed_tau_max(q, qd, r, rd, rdd, tau_max, bmflc, gamma):
    c = AdaptiveController({"tau_max_nm": list(tau_max), "Gamma_inv": gamma,
                            "Gamma_scaling": "nominal", "bmflc": bmflc})
    c.reset()
    for k in range(5):
        c.q.v[:], c.qd.v[:] = q, qd
        c.r.v[:], c.rd.v[:], c.rdd.v[:] = r, rd, rdd
        c.step(k * c.period_s)
        tau = c.tau.v
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= np.array(tau_max)), (k, tau.tolist())
    # the limit is reached for large errors: the clip is doing the work, not small torques
    if max(abs(x) for x in r) > 10.0 and max(tau_max) < 0.1:
        assert np.any(np.isclose(np.abs(c.tau.v), tau_max))
