"""Section 6.2's first recommendation: the commanded-velocity term IJM B v0 removes the
simplified law's lag B v / K (eq. 3.9 at constant velocity) on a frictionless plant."""

import numpy as np
import pytest

from forcer.errors import ConfigError
from forcer.experiments.velocity_term import _path_speed_m_s
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

FRICTIONLESS = ["plant.friction=none", "controller.parameter_set=corke-1994"]


def _z_error_mid_path(term: bool):
    config = load_run_config("velocity-effects", [*FRICTIONLESS,
                                                  f"controller.velocity_term={str(term).lower()}"])
    result = run(config)
    h = result.history
    index, z0, z = h.array("set_point"), h.array("x0")[:, 1], h.array("x_2dof")[:, 1]
    mid = (index > 50) & (index < 150)              # constant speed, start-up settled
    return config, float(np.mean(z0[mid] - z[mid]))


def test_the_velocity_term_removes_the_lag_of_the_simplified_law():
    config, without = _z_error_mid_path(False)
    _, with_term = _z_error_mid_path(True)
    v = -_path_speed_m_s(config)                   # the path runs down (-Z)
    lag = config.controller.gains.B[1] * v / config.controller.gains.K[1]
    assert without == pytest.approx(lag, rel=0.03)         # x0 - x = B v / K, here -5.8 mm
    assert abs(with_term) < 0.02 * abs(lag)


def test_the_velocity_term_is_for_the_simplified_law():
    with pytest.raises(ConfigError, match="velocity_term: is for the simplified law"):
        load_run_config("linear", ["controller.law=full", "controller.velocity_term=true"])
