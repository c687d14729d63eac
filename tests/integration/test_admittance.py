"""The six-DOF law's two realisations on the simulated arm (forcer.control.admittance6 against
impedance6's torque form): the same step of the target, in free space, on the frictionless
plant and through the corke-1994 plant's joint stiction."""

import numpy as np
import pytest

from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

STEP_Y = ["trajectory.step_W_m=[0, 0.003, 0]", "duration_s=3.0"]
FRICTION = ["plant.parameter_set=corke-1994", "plant.friction=stiction"]


def _final_y_error_m(overrides) -> tuple[float, dict]:
    result = run(load_run_config("six-dof-step", overrides))
    assert result.stop is None
    return float(result.history.array("pose_error_W")[-200:, 1].mean()), result.summary


@pytest.mark.slow
def test_the_admittance_follows_the_designed_step_in_free_space():
    """Frictionless plant: a 3 mm step in y follows the designed free response (M, B, K of
    six-dof-step) as closely as the torque form does: the joint loop (60 rad/s) lags the
    commanded pose by little against the 1.5 s settling."""
    admittance = _final_y_error_m([*STEP_Y, "controller.six_dof.realisation=admittance",
                                   "controller.wrist_wn_rad_s=60"])[1]["step"]["position"]
    torque = _final_y_error_m(STEP_Y)[1]["step"]["position"]
    print(f"\nstep 3 mm in y, frictionless: RMS deviation from the design "
          f"{100 * admittance['rms_deviation_fraction']:.2f} % (admittance), "
          f"{100 * torque['rms_deviation_fraction']:.2f} % (torque)")
    assert admittance["rms_deviation_fraction"] < 0.05
    assert torque["rms_deviation_fraction"] < 0.05


@pytest.mark.slow
def test_through_joint_stiction_only_the_admittance_moves_the_tool_across():
    """The corke-1994 plant with stiction (joint 1: about 34 N of breakaway at the tip): the
    torque form's 300 N/m asks 0.9 N for the 3 mm and the tool stays where it was; the
    admittance's joint integral takes the tool to the target within its stick-slip step."""
    e_admittance, _ = _final_y_error_m([*STEP_Y, *FRICTION, "controller.wrist_wn_rad_s=60",
                                        "controller.six_dof.realisation=admittance"])
    e_torque, _ = _final_y_error_m([*STEP_Y, *FRICTION])
    print(f"\nstep 3 mm in y through stiction: left {1000 * e_admittance:.2f} mm (admittance), "
          f"{1000 * e_torque:.2f} mm (torque)")
    assert abs(e_admittance) < 0.0003
    assert abs(e_torque) > 0.002
