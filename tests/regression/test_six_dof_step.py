"""Free-space steps under the six-DOF law at a 1 ms servo (the target): with the
frictionless thesis plant under the thesis controller model, each axis follows e0 times the
designed free response of M e'' + B e' + K e = 0; the RMS deviation must be below 2 % of the
step, in position and in orientation (the six-dof-step scenario and its orientation run)."""

from types import SimpleNamespace

import numpy as np
import pytest

from forcer.organizer.registry import DEFAULT_REGISTRY, REPRODUCED
from forcer.organizer.results import impedance_rows, step_response
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

ORIENTATION = ["trajectory.step_W_m=[0, 0, 0]", "trajectory.rotation_step_W_deg=[6, -8, 4]"]


def _step(overrides=()):
    result = run(load_run_config("six-dof-step", list(overrides)))
    assert result.stop is None
    return result


def _verdict(result):
    run = SimpleNamespace(summary=result.summary, config=lambda: result.config)
    return DEFAULT_REGISTRY.get("six-dof-step").verdict(run, {})


@pytest.mark.slow
def test_position_step_follows_the_design():
    result = _step()
    step = result.summary["step"]
    position = step["position"]
    print(f"\nposition step {100 * position['step_m']:.2f} cm: RMS deviation "
          f"{100 * position['rms_deviation_fraction']:.2f} % over {position['window_s']:.2f} s, "
          f"largest {1000 * position['largest_deviation_m']:.2f} mm; orientation moved "
          f"{np.degrees(step['orientation']['largest_excursion_rad']):.3f} deg")
    assert position["step_m"] == pytest.approx(np.linalg.norm([0.05, 0.03, 0.04]), abs=1e-4)
    assert position["rms_deviation_fraction"] < 0.02
    assert step["orientation"]["largest_excursion_rad"] < np.radians(0.5)
    assert _verdict(result).status == REPRODUCED
    # the measure tells a different design apart: the same run against B 30 % higher is off
    # by 5.2 % (it is less sensitive to M: 30 % more mass shows as 2.0 %)
    B = [float(b) for b in result.config.six_dof.gains.B * 1.3]
    damper = load_run_config("six-dof-step", [f"controller.six_dof.B={B}"])
    wrong = step_response(damper, result.history, impedance_rows(result.history))
    assert wrong["position"]["rms_deviation_fraction"] > 0.04


@pytest.mark.slow
def test_orientation_step_follows_the_design():
    result = _step(ORIENTATION)
    step = result.summary["step"]
    orientation = step["orientation"]
    print(f"\norientation step {np.degrees(orientation['step_rad']):.2f} deg: RMS deviation "
          f"{100 * orientation['rms_deviation_fraction']:.2f} % over "
          f"{orientation['window_s']:.2f} s; the tip moved "
          f"{1000 * step['position']['largest_excursion_m']:.2f} mm")
    assert orientation["step_rad"] == pytest.approx(np.radians(np.linalg.norm([6, 8, 4])))
    assert orientation["rms_deviation_fraction"] < 0.02
    assert step["position"]["largest_excursion_m"] < 0.003
    assert _verdict(result).status == REPRODUCED


@pytest.mark.slow
def test_the_deviation_is_the_sensed_tool_inertia_fed_back():
    """Without force feedback (the passive term: in free space the same law, F_int = 0) only
    the 50 Hz velocity filter is left; Hogan's term feeds the tool's inertia, which the JR3
    reads as a contact force, back through (1 - Lambda M^-1)."""
    passive = _step(["controller.force_term=passive"]).summary["step"]["position"]
    hogan = _step().summary["step"]["position"]
    print(f"\nposition step RMS deviation: passive {100 * passive['rms_deviation_fraction']:.2f} "
          f"%, hogan {100 * hogan['rms_deviation_fraction']:.2f} %")
    assert passive["rms_deviation_fraction"] < 0.003
    assert hogan["rms_deviation_fraction"] > 2 * passive["rms_deviation_fraction"]
