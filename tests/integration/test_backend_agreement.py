"""Closed-loop agreement of the two backends (the compiled core's target): every shipped scenario,
and the registry's runs of them with another force term, gives the same summary on the
compiled backend (the loop in C++ where it applies) as on the Python reference, within 0.1 %
on the headline quantities, with the same stop.

The headline quantities: the tracking errors (RMS, x and z), the mean normal force in contact,
the steady contact force where the run ends in steady contact, and the six-DOF step's
deviation from its design. Long sliding runs (60 s over a rough surface, stiction in the
joints, a force deadband, encoder and JR3 quantisation) are chaotic: a change of rounding in
the 16th digit, which any two implementations have, moves a mean by up to a few tenths of a
percent after a minute. There the test measures that sensitivity on the Python reference
itself (the same run with the start pose moved by 1e-9 deg, once each way on joint 2) and
asks the backends to agree within the larger of 0.1 % and three times it.
"""

import pytest

from forcer.backend import python_forced
from forcer.organizer.registry import DEFAULT_REGISTRY
from forcer.organizer.runner import build, execute
from forcer.organizer.scenario import builtin_scenarios, load_run_config

TOLERANCE = 1e-3
NUDGE_DEG = 1e-9
# the registry's runs of a shipped scenario with another law or force term
VARIANTS = sorted({(e.scenario, d.overrides) for e in DEFAULT_REGISTRY if e.scenario
                   for d in e.demo if any(o.startswith("controller.") for o in d.overrides)})
# the six-DOF law's admittance realisation (no shipped scenario uses it; the refuelling task
# does): the free-space step of test_admittance.py, and the press with the refuelling task's
# admittance gains
ADMITTANCE = [
    ("six-dof-step", ("controller.six_dof.realisation='admittance'",
                      "controller.wrist_wn_rad_s=60")),
    ("six-dof-press", ("controller.six_dof.realisation='admittance'",
                       "controller.wrist_wn_rad_s=60",
                       "controller.six_dof.M=[25.0, 25.0, 25.0, 1.0, 1.0, 1.0]",
                       "controller.six_dof.B=[1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0]")),
]
RUNS = [(name, ()) for name in builtin_scenarios()] + VARIANTS + ADMITTANCE


def _summary(scenario, overrides, backend):
    config = load_run_config(scenario, list(overrides))
    return execute(config, build(config, backend=backend)).summary


def _headline(summary) -> dict:
    values = {k: summary[k] for k in ("tracking_x_rms_m", "tracking_z_rms_m",
                                      "F_int_Fz_mean_in_contact_N") if k in summary}
    contact = summary.get("contact")
    if contact and contact["in_contact_fraction"] == 1.0:
        values["steady normal force"] = contact["normal_force_mean_N"]
    for part in ("position", "orientation"):
        step = summary.get("step", {}).get(part, {})
        if "rms_deviation_fraction" in step:
            values[f"step {part} deviation"] = step["rms_deviation_fraction"]
    return values


def _nudged(scenario, overrides, sign):
    q = [float(v) for v in load_run_config(scenario, list(overrides)).trajectory.start_q_deg]
    q[1] += sign * NUDGE_DEG
    return _headline(_summary(scenario, [*overrides, f"trajectory.start_q_deg={q}"],
                              "python"))


@pytest.mark.slow
@pytest.mark.skipif(python_forced(), reason="FORCER_BACKEND=python: one backend only")
@pytest.mark.parametrize("scenario, overrides", RUNS,
                         ids=[" ".join([s, *o]) for s, o in RUNS])
def test_both_backends_give_the_same_summary(scenario, overrides):
    python, compiled = (_summary(scenario, overrides, b) for b in ("python", "compiled"))
    assert compiled["stopped"] == python["stopped"]
    assert compiled["simulated_s"] == python["simulated_s"]
    reference, result = _headline(python), _headline(compiled)
    assert reference and result.keys() == reference.keys()
    far = {k for k in reference
           if not abs(result[k] - reference[k]) <= TOLERANCE * abs(reference[k])}
    if not far:
        return
    spread = {k: 0.0 for k in far}       # how far the reference itself moves
    for sign in (1, -1):
        nudged = _nudged(scenario, overrides, sign)
        for k in far:
            spread[k] = max(spread[k], abs(nudged[k] - reference[k]))
    for k in far:
        allowed = max(TOLERANCE * abs(reference[k]), 3.0 * spread[k])
        assert abs(result[k] - reference[k]) <= allowed, (
            f"{k}: compiled {result[k]!r}, Python {reference[k]!r}; the Python path moves "
            f"{spread[k]:.3g} when its start pose moves by {NUDGE_DEG:g} deg")
