"""The friction identification on the simulated arm (the target: identified friction within
10 % of the plant's configured Coulomb, viscous and breakaway values for every joint)."""

import numpy as np
import pytest

from forcer.model.puma560 import Puma560
from forcer.experiments.friction import (compensation_case, identified_parameters,
                                          run_identification, tracking_and_pauses)


@pytest.fixture(scope="module")
def identification(tmp_path_factory):
    """The identification as friction-id and friction-compensation run it (one run, ~35 s):
    its folder (with the two parameter files) and what it found."""
    folder = tmp_path_factory.mktemp("identification")
    found, _, _ = run_identification(folder)
    return folder, found


@pytest.mark.slow
def test_identified_friction_and_gravity_match_the_plant(identification, tmp_path):
    folder, found = identification
    configured = Puma560.from_preset("corke-1994").friction_model     # the plant's own set
    prior = Puma560.from_preset("thesis")
    for j in range(6):
        s, b = found.sweeps[j], found.breakaway[j]
        pairs = {"Tc+": (s.coulomb_positive_Nm, configured.coulomb_positive_Nm[j]),
                 "Tc-": (s.coulomb_negative_Nm, configured.coulomb_negative_Nm[j]),
                 "B": (s.viscous_Nm_s_per_rad, configured.viscous_Nm_s_per_rad[j]),
                 "Ts+": (b.static_positive_Nm, configured.static_positive_Nm[j]),
                 "Ts-": (b.static_negative_Nm, configured.static_negative_Nm[j])}
        for name, (value, truth) in pairs.items():
            assert value == pytest.approx(truth, rel=0.10), (j + 1, name, value, truth)
        assert s.standard_errors["coulomb_positive_Nm"] < 0.02 * abs(s.coulomb_positive_Nm)
    # the identified set loads, and its gravity is the plant's (thesis model: 3 N m off)
    params, residuals = identified_parameters(prior, found)
    assert residuals["gravity_rms_after_Nm"] < 0.2 * residuals["gravity_rms_before_Nm"]
    from forcer.model.parameters import parameters_toml

    path = tmp_path / "identified.toml"
    path.write_text(parameters_toml(params))
    model = Puma560.from_file(path)
    plant_model = Puma560.from_preset("corke-1994")
    for q in np.deg2rad([[0, -135, 135, 0, 0, 0], [0, -115, 0, 0, 0, 0], [0, -90, 45, 0, 0, 0]]):
        assert model.gravity(q)[1:3] == pytest.approx(plant_model.gravity(q)[1:3], abs=0.3)
    np.testing.assert_allclose(model.friction_model.static_positive_Nm,
                               [b.static_positive_Nm for b in found.breakaway])
    # the friction-only set keeps the thesis gravity and carries its measured error (the
    # thesis model is about 3 N m off on joint 2); the fitted set's error is far smaller
    friction_only = Puma560.from_file(folder / "identified-friction.toml")
    fitted = Puma560.from_file(folder / "identified.toml")
    assert friction_only.gravity_error_Nm[1] > 2.0
    assert fitted.gravity_error_Nm[1] < 0.2 * friction_only.gravity_error_Nm[1]
    assert friction_only.gravity_error_Nm[[0, 3, 4, 5]].tolist() == [0.0] * 4   # not measured


def _measured(scenario, case, folder):
    from forcer.organizer.runner import run

    config = compensation_case(scenario, case, folder)
    return tracking_and_pauses(config, run(config, None).history)


@pytest.mark.slow
def test_identified_compensation_brings_the_stationary_error_to_the_frictionless_one(
        identification):
    # the target: within 1 mm of the run with plant friction off (the thesis gravity's error
    # stays: 6.6 mm), below 3 mm with the identified gravity too; before compensation 35 mm
    folder, _ = identification
    off = _measured("stationary", "plant friction off", folder)
    comp = _measured("stationary", "identified friction", folder)
    full = _measured("stationary", "identified friction + gravity", folder)
    before = _measured("stationary", "before (no compensation)", folder)
    assert off["x_final_mm"] > 5.0                           # the thesis gravity's error
    assert abs(comp["x_final_mm"] - off["x_final_mm"]) < 1.0, (comp, off)
    assert full["x_final_mm"] < 3.0
    assert before["x_final_mm"] > 25.0 and before["pauses"] > 0
    assert comp["pauses"] == full["pauses"] == 0


@pytest.mark.slow
def test_identified_compensation_tracks_the_linear_test_inside_the_thesis_errors(identification):
    folder, _ = identification
    for case in ("identified friction", "identified friction + gravity"):
        m = _measured("linear", case, folder)
        assert m["x_max_mm"] < 27.0 and m["z_max_mm"] < 68.0, (case, m)   # thesis: 27, 68
        assert m["pauses"] == 0


@pytest.mark.slow
def test_the_friction_observer_holds_and_tracks_without_an_identification(tmp_path):
    """The observer (friction_compensation = "observer") on the thesis model: it cancels the
    friction and the model's gravity error together, so the stationary test ends closer to
    its set point than the frictionless plant with the thesis gravity (6.6 mm) and the linear
    test tracks inside the identified compensation's errors."""
    folder = tmp_path                      # the case needs no identified parameter file
    case = "friction observer (thesis model)"
    stationary, linear = _measured("stationary", case, folder), _measured("linear", case, folder)
    off = _measured("stationary", "plant friction off", folder)
    print(f"\nobserver: stationary final {stationary['x_final_mm']:.2f} mm (friction off "
          f"{off['x_final_mm']:.2f}), linear max {linear['x_max_mm']:.2f} / "
          f"{linear['z_max_mm']:.2f} mm, pauses {stationary['pauses']} / {linear['pauses']}")
    assert stationary["x_final_mm"] < 1.0 < off["x_final_mm"]
    assert linear["x_max_mm"] < 1.4 and linear["z_max_mm"] < 2.7     # identified + gravity
