"""The friction identification on the simulated arm (issue 11: identified friction within
10 % of the plant's configured Coulomb, viscous and breakaway values for every joint)."""

import numpy as np
import pytest

from forcer.hardware.sim.arm import SimulatedArm
from forcer.model.friction import FrictionModel
from forcer.model.puma560 import Puma560
from forcer.organizer.friction_id import identified_parameters, identify


@pytest.mark.slow
def test_identified_friction_and_gravity_match_the_plant(tmp_path):
    arm = SimulatedArm.build(plant_set="corke-1994", payload="thesis", friction="stiction",
                             q0=np.deg2rad([0, -90, 90, 0, 0, 0]))
    configured = FrictionModel.from_parameters(arm.plant.params)     # the plant's own set
    prior = Puma560.from_preset("thesis")
    found = identify(arm, prior)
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
