"""What ``forcer run`` prints for a closed-loop run against what its summary holds: each design
check that applies, with its criterion and pass or fail, and no comparison where it does not
apply (:func:`forcer.organizer.results.design_checks`, :func:`comparison_applies`)."""

import pytest

from forcer.cli import main
from forcer.organizer.registry import DEFAULT_REGISTRY, judge
from forcer.organizer.results import (
    comparison_applies,
    comparison_tolerance,
    design_checks,
    force_loop_check,
    load_run,
)
from forcer.organizer.scenario import load_run_config


def _run(tmp_path, capsys, name, *overrides):
    out = tmp_path / name
    sets = [a for o in overrides for a in ("--set", o)]
    assert main(["run", name, "--out", str(out), *sets]) == 0
    printed = capsys.readouterr().out.splitlines()
    return load_run(out), printed


def _checks(printed):
    return [line.strip()[len("check "):] for line in printed if line.startswith("  check ")]


def test_a_point_tip_on_a_wall_gets_the_normal_force_loop_and_no_flat_moment(tmp_path, capsys):
    saved, printed = _run(tmp_path, capsys, "six-dof-wall-press")
    contact = saved.summary["contact"]
    assert "moment" not in contact                      # the tip bears no moment
    loop = contact["force_loop"]
    assert loop["directions"] == "normal" and len(loop["eigenvalues"]) == 1
    lines = _checks(printed)
    assert [c.line() for c in design_checks(saved.config(), saved.summary)] == lines
    assert [line.split(":")[0] for line in lines] == ["sampled design", "steady press",
                                                      "contact force loop (normal)"]
    assert (f"spectral radius {loop['spectral_radius']:.3f}; criterion: spectral radius below "
            "1: pass") in lines[2]
    assert comparison_tolerance("steady press", saved.config()) == 0.02
    assert (f"({100 * contact['relative_difference']:+.1f} %); criterion: |difference| below "
            "2 %: pass") in lines[1]
    assert not any("moment" in line or "F_int" in line for line in printed)
    verdict = judge(DEFAULT_REGISTRY.get("six-dof-wall-press"), saved, {})
    assert printed[-1] == f"verdict: {verdict.line()}"
    assert verdict.status == "reproduced" and lines[1].startswith("steady press: "
                                                                   + verdict.text[:40])


def test_a_flat_tool_face_gets_the_moment_checks_against_its_summary(tmp_path, capsys):
    saved, printed = _run(tmp_path, capsys, "six-dof-rotational-press")
    m = saved.summary["contact"]["moment"]
    lines = _checks(printed)
    assert [line.split(":")[0] for line in lines] == [
        "sampled design", "steady press", "flat moment", "moment statics",
        "contact force loop (normal, two tilts)"]
    assert lines[2].startswith(f"flat moment: {m['along_expected_mean_Nm']:.4f} N m on the face")
    assert (f"({100 * m['relative_difference']:+.1f} %); criterion: |difference| below 5 %: "
            f"{'pass' if abs(m['relative_difference']) < 0.05 else 'fail'}") in lines[2]
    # below the least tilt there is nothing to compare: the flat moment does not apply
    untilted = {**saved.summary, "contact": {**saved.summary["contact"],
                                             "moment": {**m, "flat_angle_deg": 0.005}}}
    assert comparison_applies("flat moment", saved.config(), saved.summary)
    assert not comparison_applies("flat moment", saved.config(), untilted)
    assert "flat moment" not in [c.name for c in design_checks(saved.config(), untilted)]


def test_a_free_space_run_prints_tracking_and_the_broken_sampled_design_rule(tmp_path, capsys):
    saved, printed = _run(tmp_path, capsys, "linear", "duration_s=1")
    assert not any("interface force" in line or "contact" in line or "press" in line
                   for line in printed)
    s = saved.summary
    assert f"  tracking error in Z, RMS = {1000 * s['tracking_z_rms_m']:.4g} mm" in printed
    (design,) = _checks(printed)
    # Table 5.5's design (wn 10, zeta 1.15) at 14 ms: a pole at -17.18 1/s, left of -7.14 1/s
    assert design.startswith("sampled design: leftmost s-plane pole of the target dynamics at "
                             "sigma = -17.18 1/s (axes x, z; 14 ms servo); criterion: sigma "
                             "right of -0.1/Ts = -7.14 1/s (section 5.2.2): fail, ")
    assert "controller.allow_unstable_design" in design
    # the verdict says what it was judged against
    assert printed[-1].startswith("verdict: ") and "(criterion: Z within 0.3-3 x 6.8 cm)" in \
        printed[-1]


def test_a_free_space_step_prints_the_step_check_only(tmp_path, capsys):
    saved, printed = _run(tmp_path, capsys, "six-dof-step", "duration_s=1")
    lines = _checks(printed)
    assert [line.split(":")[0] for line in lines] == ["sampled design", "step response"]
    position = saved.summary["step"]["position"]
    assert (f"RMS deviation from the designed response "
            f"{100 * position['rms_deviation_fraction']:.2f} % of the step") in lines[1]
    assert not any("tracking" in line or "interface force" in line for line in printed)


def test_a_force_loop_outside_the_unit_circle_fails_and_says_what_it_means():
    check = force_loop_check({"directions": "normal, two tilts", "spectral_radius": 3.805,
                              "eigenvalues": [-3.805, 0.962, 0.782],
                              "safe_mass": [5.12, 1.08, 0.0545]})
    assert not check.passed
    assert check.line().startswith("contact force loop (normal, two tilts): eigenvalues of "
                                   "I - Lambda_c N^T M^-1 N -3.805, 0.962, 0.782, spectral "
                                   "radius 3.805; criterion: spectral radius below 1: fail, ")
    assert "would grow each period" in check.line() and "5.12, 1.08, 0.0545" in check.line()


@pytest.mark.parametrize("scenario, law, tolerance", [
    ("plate-press", "simplified", 0.05), ("six-dof-press", "six-dof", 0.02)])
def test_one_tolerance_per_comparison_and_law(scenario, law, tolerance):
    config = load_run_config(scenario)
    assert config.controller.law == law
    assert comparison_tolerance("steady press", config) == tolerance
    assert comparison_tolerance("flat moment", config) == 0.05
