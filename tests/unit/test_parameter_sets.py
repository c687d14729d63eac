"""The shipped parameter sets against their sources, and the validation of users' files."""

import re
import shutil

import numpy as np
import pytest

from forcer import ConfigError, Puma560
from forcer.model import available_payloads, available_presets, load_payload
from forcer.model.parameters import preset_path
from forcer.model.planar import TARN_LINK3
from forcer.spatial import combine_mass_properties, transform_mass_properties

D = np.deg2rad
RTB_TO_FGL_OFFSET = D([180, 180, 180, 0, 0, 180])   # q_RTB = q_FGL + offset


def test_presets_are_listed():
    assert available_presets() == ["corke-1994", "thesis"]
    assert "thesis" in available_payloads()


@pytest.mark.parametrize("q_rtb, expected", [
    (np.zeros(6), [0, 37.484, 0.2489, 0, 0, 0]),                      # gravload(qz)
    (np.array([0, 0, -np.pi / 2, 0, 0, 0]), [0, 46.007, 8.772, 0, 0.0283, 0]),  # gravload(qs)
])
def test_corke_set_reproduces_the_rtb_gravity_load(q_rtb, expected):
    arm = Puma560.from_preset("corke-1994", payload=None)
    np.testing.assert_allclose(arm.gravity(q_rtb - RTB_TO_FGL_OFFSET), expected, atol=6e-4)


def test_corke_set_reproduces_the_rtb_inertia():
    arm = Puma560.from_preset("corke-1994", payload=None)
    M = arm.inertia(-RTB_TO_FGL_OFFSET)   # RTB's qz
    np.testing.assert_allclose(np.diag(M), [3.961, 4.457, 0.939, 0.192, 0.171, 0.194], atol=6e-4)
    assert M[1, 2] == pytest.approx(0.3727, abs=1e-4)
    rotors = [d.armature_kg_m2 for d in arm.parameters.drives]
    np.testing.assert_allclose(rotors, [0.784, 2.325, 0.577, 0.191, 0.171, 0.194], atol=6e-4)


def test_thesis_link3_and_wrist_recombine_to_tarns_lumped_values():
    arm = Puma560.from_preset("thesis", payload=None)
    poses = arm.link_poses(np.zeros(6))
    X_3W = np.linalg.inv(poses[2])
    links = arm.parameters.links
    bodies = [transform_mass_properties(X_3W @ poses[i], links[i].mass_kg, links[i].com_m,
                                        links[i].inertia_kg_m2) for i in range(2, 6)]
    mass, com, inertia = combine_mass_properties(bodies)
    assert mass == pytest.approx(TARN_LINK3["mass_kg"], abs=1e-9)
    assert com[0] == pytest.approx(TARN_LINK3["x_m"], abs=1e-7)
    assert com[2] == pytest.approx(TARN_LINK3["z_m"], abs=1e-7)
    iyy_about_origin = inertia[1, 1] + mass * (com[0] ** 2 + com[2] ** 2)
    assert np.sqrt(iyy_about_origin / mass) == pytest.approx(TARN_LINK3["k3y_m"], abs=1e-6)


def test_no_bodies_combine_to_a_massless_body_with_a_3x3_inertia():
    mass, com, inertia = combine_mass_properties([])
    assert mass == 0.0
    np.testing.assert_array_equal(com, np.zeros(3))
    assert np.shape(inertia) == (3, 3) and not np.any(inertia)


def test_thesis_rotor_inertias_carry_tarns_constants():
    params = Puma560.from_preset("thesis").parameters
    link2 = params.links[1]
    link2_about_joint2 = link2.inertia_kg_m2[2, 2] + link2.mass_kg * (
        (params.a_m[1] + link2.com_m[0]) ** 2 + link2.com_m[1] ** 2)
    assert link2_about_joint2 + params.drives[1].armature_kg_m2 == pytest.approx(3.5654, abs=1e-5)
    assert params.drives[2].armature_kg_m2 == pytest.approx(0.5827, abs=1e-5)
    assert params.gravity_m_s2 == 9.8062


def test_thesis_payload_matches_table_4_2():
    p = load_payload("thesis")
    assert p.mass_kg == pytest.approx(0.6034, abs=1e-4)
    assert p.sensed_mass_kg == pytest.approx(0.37651, abs=1e-6)
    assert p.sensor_from_flange_m == pytest.approx(0.34925 - 0.33338, abs=1e-12)
    assert p.shaft_segments * p.shaft_segment_length_m == pytest.approx(9 * 0.0254)


def test_a_users_copy_of_a_preset_loads_the_same(tmp_path):
    path = tmp_path / "mine.toml"
    shutil.copy(preset_path("thesis"), path)
    mine = Puma560.from_file(path)
    shipped = Puma560.from_preset("thesis")
    q = D([5, -100, 60, 10, 20, 30])
    np.testing.assert_array_equal(mine.inertia(q), shipped.inertia(q))
    np.testing.assert_array_equal(mine.fkine(q), shipped.fkine(q))


def test_a_measured_gravity_error_is_written_and_read_back(tmp_path):
    import dataclasses

    from forcer.model.parameters import load_parameters, parameters_toml

    p = load_parameters(preset_path("thesis"))
    assert Puma560.from_preset("thesis").gravity_error_Nm.tolist() == [0.0] * 6   # not measured
    drives = list(p.drives)
    drives[1] = dataclasses.replace(drives[1], gravity_error_Nm=2.5)
    path = tmp_path / "measured.toml"
    path.write_text(parameters_toml(dataclasses.replace(p, drives=tuple(drives))))
    assert Puma560.from_file(path).gravity_error_Nm.tolist() == [0, 2.5, 0, 0, 0, 0]


def _edited(tmp_path, old, new, count=1):
    text = preset_path("thesis").read_text()
    assert old in text, old
    path = tmp_path / "edited.toml"
    path.write_text(text.replace(old, new, count))
    return path


@pytest.mark.parametrize("old, new, message", [
    ("gravity_m_s2 = 9.8062", "gravity_m_s2 = -9.8", r"gravity_m_s2: -9.8 is out of range"),
    ("gravity_m_s2 = 9.8062", "", r"gravity_m_s2: missing \(required\)"),
    ("gravity_m_s2 = 9.8062", "gravity_m_s2 = 9.8\ncolour = 3", r"colour: unknown key"),
    ("mass_kg = 17.4", "mass_kg = -17.4", r"link\[1\]\.mass_kg: -17.4 is out of range"),
    ("mass_kg = 17.4", "mass_kg = \"heavy\"", r"link\[1\]\.mass_kg: must be a number"),
    ("a_m = [0.0, 0.4318, -0.02032, 0.0, 0.0, 0.0]", "a_m = [0.0, 0.4318]",
     r"kinematics\.a_m: must be a list of 6 numbers"),
    ("[-225.0, 45.0]", "[45.0, -225.0]", r"joint_limits_deg\[1\]: lower limit 45 must be below"),
    ("inertia_kg_m2 = [0.13, 0.524, 0.539", "inertia_kg_m2 = [0.13, -0.524, 0.539",
     r"link\[1\]\.inertia_kg_m2: is not positive semi-definite"),
    ("gear_ratio = 107.815", "gear_ratio = 0.0", r"drive\[1\]\.gear_ratio: 0 is out of range"),
    ("coulomb_Nm = [0.126, -0.071]", "coulomb_Nm = [-0.126, 0.071]",
     r"drive\[1\]\.coulomb_Nm: .* must be \[Tc\+ >= 0, Tc- <= 0\]"),
    ("[[drive]]  # 6", "[[nodrive]]  # 6", r"drive: has 5 entries; exactly 6"),
    ("coulomb_Nm = [0.126, -0.071]", "coulomb_Nm = [0.126, -0.071]\ngravity_error_Nm = -1",
     r"drive\[1\]\.gravity_error_Nm: -1 is out of range"),
])
def test_bad_parameter_files_say_what_is_wrong_and_where(tmp_path, old, new, message):
    path = _edited(tmp_path, old, new)
    with pytest.raises(ConfigError) as err:
        Puma560.from_file(path)
    assert str(path) in str(err.value)
    assert re.search(message, str(err.value)), str(err.value)


def test_missing_or_broken_files_and_unknown_presets(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        Puma560.from_file(tmp_path / "absent.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        Puma560.from_file(broken)
    with pytest.raises(ConfigError, match="available: corke-1994, thesis"):
        Puma560.from_preset("puma-2000")
    with pytest.raises(ConfigError, match="unknown payload"):
        Puma560.from_preset("thesis", payload="anvil")
