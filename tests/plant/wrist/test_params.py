"""The wrist's parameters (plant.wrist.params): located errors, units, the de Leva hand."""

from __future__ import annotations

import pytest

from plant import wrist as w
from plant.wrist.geometry import hand_link_inertia


@pytest.mark.parametrize("change, match", [
    (dict(hand_mass_kg=-0.1), r"hand_mass_kg: must be > 0 kg"),
    (dict(hand_mass_kg="heavy"), r"expected a number in kg"),
    (dict(hand_mass_kg=True), r"expected a number"),
    (dict(stiffness_coupling_nm_per_rad=5.0), r"positive semi-definite"),
    (dict(rom_fe_min_rad=1.0, rom_fe_max_rad=0.5), r"rom_fe_min_rad .* must be <"),
    (dict(hand_inertia_zz_kgm2=1.0), r"triangle inequality"),
    (dict(crank_length_m=0.01), r"linkage is singular or cannot close"),
    (dict(stop_damping_nms_per_rad=float("inf")), r"must be finite"),
    (dict(crank_mass_kg=0.0, rotor_inertia_kgm2=0.0, coupler_mass_kg=0.0),
     r"no inertia about its axis"),
])
def test_bad_parameters_are_named(change, match):
    with pytest.raises(w.WristParameterError, match=match):
        w.WristParams().replace(**change)


def test_unknown_parameter_lists_the_known_ones():
    with pytest.raises(w.WristParameterError, match=r"unknown parameter\(s\) hand_mas.*known:.*"
                                                    r"hand_mass_kg"):
        w.WristParams.from_mapping({"hand_mas": 0.5})


def test_every_parameter_has_a_unit():
    for name in w.WristParams().as_dict():
        assert w.unit_of(name)


def test_default_hand_matches_de_leva():
    """Issue 4 and de Leva (1996, Table 4, male): the hand is 0.61 % of the body mass (75 kg),
    its CoM at 79.0 % of the 86.2 mm from the wrist centre to the 3rd metacarpale, radii of
    gyration 51.3 % (FE, transverse axis) and 62.8 % (RUD, sagittal axis). The inertia about
    the wrist is the parallel-axis theorem by hand, m (r_gyr^2 + r_com^2), against the link
    inertia that geometry.hand_link_inertia assembles; both within the 1-3.5e-3 kg.m2 of the
    issue."""
    p = w.WristParams()
    about_wrist = hand_link_inertia(p.replace(hand_cuff_mass_kg=0.0, coupler_mass_kg=0.0))
    i_o = about_wrist.about_origin()
    mass, length = 0.0061 * 75.0, 0.0862
    assert p.hand_mass_kg == pytest.approx(mass, abs=0.005)      # 0.4575 kg, rounded to 0.46
    m = p.hand_mass_kg
    i_fe = m * ((0.513 * length) ** 2 + (0.790 * length) ** 2)
    i_rud = m * ((0.628 * length) ** 2 + (0.790 * length) ** 2)
    assert i_o[1, 1] == pytest.approx(i_fe, rel=1e-12)
    assert i_o[2, 2] == pytest.approx(i_rud, rel=1e-12)
    assert 1e-3 <= i_fe <= 3.5e-3 and 1e-3 <= i_rud <= 3.6e-3
