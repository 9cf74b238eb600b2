"""Bad input to paper B's interaction-control blocks is refused at load, with the field named:
gains of the wrong size or sign, w parameters that let w(s) <= 0, a joint count that does not
match the known model, a known model without the needed members."""

from __future__ import annotations

import re

import pydantic
import pytest

from controllers._common import ControllerConfigError
from controllers.friction import FrictionAdaptation
from controllers.impedance import VariableImpedanceController
from controllers.observer import InteractionObserver


def fails(cls, params, *words):
    with pytest.raises((pydantic.ValidationError, ControllerConfigError)) as err:
        cls(params)
    text = str(err.value)
    for w in words:
        assert re.search(w, text), f"{w!r} not in:\n{text}"
    return text


@pytest.mark.parametrize("field", ["C_d", "K_d", "K_v", "K_z"])
def test_gain_of_wrong_size(field):
    fails(VariableImpedanceController, {field: [1.0, 2.0]}, field, "3 values", "found 2")


@pytest.mark.parametrize("field, value", [("C_d", 0.0), ("K_d", -50.0), ("K_v", [22, -1, 22]),
                                          ("K_z", [1, 1, 0])])
def test_gain_of_wrong_sign(field, value):
    fails(VariableImpedanceController, {field: value}, field, "> 0")


def test_gain_size_follows_n_joints():
    c = VariableImpedanceController({"n_joints": 2, "arm": {"active_joints": [1, 4]},
                                     "K_z": [5.0, 9.0]})
    assert c.u.size == 2 and c.K_z.tolist() == [5.0, 9.0]
    fails(VariableImpedanceController, {"n_joints": 2, "arm": {"active_joints": [1, 4]},
                                        "K_z": [5.0, 9.0, 1.0]}, "K_z", "2 values")


@pytest.mark.parametrize("l1, l2", [(-4.5, 4.5), (-6.0, 5.5), (6.0, 3.0)])
def test_w_parameters_that_reach_zero(l1, l2):
    fails(VariableImpedanceController, {"lambda1": l1, "lambda2": l2}, "lambda1", "lambda2",
          r"w\(s\)", "<= 0")


def test_w_scale_m_must_be_positive():
    fails(VariableImpedanceController, {"m": 0.0}, r"\bm\b", "> 0")


@pytest.mark.parametrize("cls", [VariableImpedanceController, InteractionObserver])
def test_joint_count_that_does_not_match_the_model(cls):
    fails(cls, {"n_joints": 2}, "n_joints = 2",
          r"3 actuated joints \(arm.active_joints \[1, 2, 4\]\)")
    fails(cls, {"n_joints": 3, "arm": {"active_joints": [1, 2, 4, 5]}}, "n_joints = 3",
          "4 actuated joints")


def test_unknown_arm_field_and_unknown_parameter():
    fails(VariableImpedanceController, {"arm": {"rotor_inertia": 0.2}}, "arm",
          "rotor_inertia", "did you mean")
    fails(VariableImpedanceController, {"Kz": 3.0}, "Kz", "Extra inputs are not permitted")


def test_model_without_the_needed_members():
    class Half:
        n = n_q = 3

        def terms(self, q, qd):
            raise AssertionError

    fails(VariableImpedanceController, {"model": Half()}, "lacks B, K, u_max")
    fails(InteractionObserver, {"model": "plant.sea_arm.model:SeaArmModl"},
          "no 'SeaArmModl'", "SeaArmModel")


def test_observer_gain():
    fails(InteractionObserver, {"K_O": -30.0}, "K_O", "> 0")
    fails(InteractionObserver, {"K_O": [30.0, 30.0]}, "K_O", "3 values")


def test_friction_block_sizes_and_signs():
    fails(FrictionAdaptation, {"Gamma": [1.0, 0.5]}, "Gamma", "3 values", "9")
    fails(FrictionAdaptation, {"Gamma": [1.0, 0.0, 0.5]}, "Gamma", "> 0")
    fails(FrictionAdaptation, {"alpha": 0.0}, "alpha", "> 0")
    fails(FrictionAdaptation, {"psi0": [1.0] * 6}, "psi0", "9 values")
    assert FrictionAdaptation({"Gamma": [1.0] * 9}).gamma.shape == (3, 3)
