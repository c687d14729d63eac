"""The friction-fitting maths on synthetic data, and the parameter-file round trip."""

import numpy as np
import pytest

from forcer.errors import ConfigError, ModelInputError
from forcer.model.friction_fit import fit_breakaway, fit_sweep
from forcer.model.parameters import load_parameters, parameters_toml, preset_path


def test_sweep_fit_separates_gravity_from_the_coulomb_asymmetry(rng):
    q = np.tile(np.linspace(-2.9, -0.2, 40), 8)
    qd = np.repeat([0.05, -0.05, 0.1, -0.1, 0.2, -0.2, 0.4, -0.4], 40)
    tau = (-52 * np.cos(q) + 0.5 * np.sin(q) + np.where(qd > 0, 13.6, -7.7) + 9.5 * qd
           + rng.normal(0, 0.05, q.size))
    fit = fit_sweep(q, qd, tau)
    assert fit.coulomb_positive_Nm == pytest.approx(13.6, abs=4 * fit.standard_errors[
        "coulomb_positive_Nm"])
    assert fit.coulomb_negative_Nm == pytest.approx(-7.7, abs=0.05)
    assert fit.viscous_Nm_s_per_rad == pytest.approx(9.5, abs=0.1)
    assert fit.gravity_Nm(-1.0) == pytest.approx(-52 * np.cos(-1.0) + 0.5 * np.sin(-1.0),
                                                 abs=0.05)
    assert fit.residual_rms_Nm == pytest.approx(0.05, rel=0.2)


def test_fits_refuse_one_sided_data():
    with pytest.raises(ModelInputError, match="each direction"):
        fit_sweep([0.1, 0.2, 0.3, 0.4], [0.1, 0.1, 0.1, 0.1], [1, 1, 1, 1])
    with pytest.raises(ModelInputError, match="both directions"):
        fit_breakaway([1.0, 1.1])
    b = fit_breakaway([1.0, 1.2, -2.0, -2.2])
    assert (b.static_positive_Nm, b.static_negative_Nm) == pytest.approx((1.1, -2.1))


def test_parameter_set_round_trip_with_static_levels(tmp_path):
    import dataclasses

    p = load_parameters(preset_path("corke-1994"))
    drives = list(p.drives)
    drives[1] = dataclasses.replace(drives[1], static_Nm=np.array([0.15, -0.1]))
    p = dataclasses.replace(p, drives=tuple(drives))
    path = tmp_path / "mine.toml"
    path.write_text(parameters_toml(p))
    back = load_parameters(path)
    np.testing.assert_allclose(back.drives[1].static_joint_Nm, 107.815 * np.array([0.15, -0.1]))
    np.testing.assert_allclose(back.drives[0].static_joint_Nm, p.drives[0].static_joint_Nm)
    np.testing.assert_allclose(back.links[1].com_m, p.links[1].com_m)
    path.write_text(parameters_toml(p).replace("static_Nm = [0.15, -0.1]",
                                               "static_Nm = [0.1, -0.1]"))
    with pytest.raises(ConfigError, match=r"drive\[1\].static_Nm"):
        load_parameters(path)


def test_breakaway_peak_is_the_same_both_ways():
    d = load_parameters(preset_path("corke-1994")).drives[5]
    tc, ts = d.coulomb_joint_Nm, d.static_joint_Nm
    assert ts[0] - tc[0] == pytest.approx(tc[1] - ts[1])
    assert ts[0] - ts[1] == pytest.approx(d.static_over_coulomb * (tc[0] - tc[1]))
