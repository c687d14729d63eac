"""The refuelling task's phases and law strategies against a kinematic fake of the arm at the
port (tests/unit/refuel_fake.py: the port's contact as a function of the tool's pose), no
MuJoCo: the guards that end each phase and the phase they hand on to, the timeouts, the safe
abort, the search's steps, LATCH's stop rule and the choice of strategy."""

import dataclasses
import re
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from forcer.control.impedance6 import rotation_matrix
from forcer.errors import SafetyStop
from forcer.task.laws import AcrossSearch, PlanarLaw, SixDofLaw, strategy_for
from forcer.task.phases import ABORT, DONE, PHASE_TABLE, PHASES, Abort, Guard
from forcer.task.refuel import RefuelTask
from forcer.task.settings import load_settings
from tests.unit.refuel_fake import (CLEARANCE_M, ESTIMATE, NOZZLE_RADIUS_M, FakePortArm,
                                    port_off_by, tool_along)

TWO_DOF, SIX_DOF = "simplified", "six-dof"


def _task(arm, **settings) -> RefuelTask:
    return RefuelTask(arm, ESTIMATE, load_settings(settings), nozzle_radius_m=NOZZLE_RADIUS_M)


def _run_to(task, phase: str) -> None:
    """Run the phases from APPROACH up to (not into) ``phase``."""
    name = PHASES[0]
    while name != phase:
        name = task.run_phase(name)


# -- the table and the strategy choice ----------------------------------------------------
def test_the_guards_hand_on_from_approach_to_retract_in_order():
    handed_on = {name: {g.then for g in phase.after_chunk
                        if isinstance(g, Guard) and g.then != ABORT}
                 for name, phase in PHASE_TABLE.items()}
    for phase, following in zip(PHASES, (*PHASES[1:], DONE)):
        assert handed_on[phase] == {following}
    assert handed_on[ABORT] == {DONE}
    assert {f.name for f in dataclasses.fields(load_settings().timeouts_s)} == set(PHASE_TABLE)


def test_the_strategy_is_the_arm_law_s_chosen_once():
    assert isinstance(strategy_for(FakePortArm(law=SIX_DOF), load_settings()), SixDofLaw)
    for law in ("simplified", "full"):
        assert isinstance(strategy_for(FakePortArm(law=law), load_settings()), PlanarLaw)
    task = _task(FakePortArm(law=SIX_DOF))
    chosen = task.law
    task.run()
    assert task.law is chosen and task.result.completed


@pytest.mark.parametrize("law", [TWO_DOF, SIX_DOF])
def test_a_whole_run_goes_through_every_phase_and_back_to_the_start(law):
    arm = FakePortArm(law=law)
    task = _task(arm)
    result = task.run()
    assert result.completed and result.abort is None
    assert [e["phase"] for e in result.timeline] == list(PHASES)
    assert all(e["outcome"] == "done" for e in result.timeline)
    assert {"contact", "lip_found", "entered", "poppet_open", "latched",
            "disconnected"} <= set(result.events)
    assert np.linalg.norm(arm.x - task.start) < load_settings().retreat_tolerance_m
    assert ("orientation_trim" in result.events) == (law == SIX_DOF)


def test_each_phase_s_time_counts_from_its_start():
    result = _task(FakePortArm()).run()
    for before, after in zip(result.timeline, result.timeline[1:]):
        assert after["start_s"] == before["end_s"]
    limits = load_settings().timeouts_s
    assert all(e["end_s"] - e["start_s"] <= limits.limit_s(e["phase"]) for e in result.timeline)


# -- APPROACH -----------------------------------------------------------------------------
def test_approach_ends_at_the_approach_point():
    arm = FakePortArm(law=TWO_DOF)
    task = _task(arm)
    assert task.run_phase("APPROACH") == "CONTACT"
    assert np.allclose(task.x0, task.approach)
    assert np.linalg.norm(arm.x - task.approach) < load_settings().approach_tolerance_m


def test_a_force_in_free_space_aborts_the_approach():
    arm = FakePortArm()
    arm.disturbance = lambda arm: [0.0, 0.0, 20.0, 0.0, 0.0, 0.0]
    with pytest.raises(Abort, match=r"unexpected contact in free space \(20.0 N\)"):
        _task(arm).run_phase("APPROACH")


def test_the_six_dof_trim_turns_a_drooping_nozzle_onto_the_estimated_axis():
    droop = np.array([0.0, np.radians(2.0), 0.0])
    arm = FakePortArm(law=SIX_DOF, R_start=rotation_matrix(droop) @ tool_along(ESTIMATE.u))
    task = _task(arm)
    task.run_phase("APPROACH")
    trim = task.result.events["orientation_trim"]
    assert trim["error_before_deg"] == pytest.approx(2.0, abs=1e-6)
    assert trim["error_at_last_trim_deg"] < 1e-6
    assert task.law.hold_W[:3, 2] == pytest.approx(ESTIMATE.u, abs=1e-9)


def test_the_2dof_law_arrives_in_the_arm_s_plane():
    """The 2-DOF law does not command y (joint 1 held stiff): a tip 5 mm out of the port's
    plane arrives within 2 mm, in x and z."""
    arm = FakePortArm(law=TWO_DOF)
    arm.x[1] = arm.y_plane = ESTIMATE.mouth[1] + 0.005
    task = _task(arm, approach_tolerance_m=0.002)
    assert task.run_phase("APPROACH") == "CONTACT"
    assert abs(arm.x[1] - task.approach[1]) == pytest.approx(0.005)


def test_the_2dof_law_holds_no_pose_and_does_not_trim():
    arm = FakePortArm(law=TWO_DOF, R_start=tool_along(ESTIMATE.u + [0.0, 0.0, 0.05]))
    task = _task(arm)
    task.run_phase("APPROACH")
    assert task.law.held_pose(task.x0) is None
    assert "orientation_trim" not in task.result.events
    assert arm.R == pytest.approx(arm.start_hold_W[:3, :3])


# -- CONTACT ------------------------------------------------------------------------------
def test_contact_ends_at_the_set_normal_force_on_the_ramp():
    task = _task(FakePortArm())
    _run_to(task, "CONTACT")
    assert task.run_phase("CONTACT") == "SLIDE"
    contact = task.result.events["contact"]
    s = load_settings()
    step_N = 1000.0 * s.contact_speed_m_s * s.chunk_cycles * 0.002     # K x one chunk's move
    assert s.contact_force_N <= contact["normal_force_N"] < s.contact_force_N + step_N
    assert abs(contact["ramp_h_m"]) < 1e-9


def test_no_slipway_within_reach_aborts_contact():
    task = _task(FakePortArm(true=port_off_by((0.0, 0.0, -0.2))))
    _run_to(task, "CONTACT")
    with pytest.raises(Abort, match="no slipway within 70 mm of the approach point"):
        task.run_phase("CONTACT")


def test_a_contact_off_the_expected_surface_aborts():
    task = _task(FakePortArm(true=port_off_by(0.02 * ESTIMATE.ramp_normal)))
    _run_to(task, "CONTACT")
    with pytest.raises(Abort, match="contact 20 mm off the expected slipway surface"):
        task.run_phase("CONTACT")


# -- SLIDE --------------------------------------------------------------------------------
@pytest.mark.parametrize("law", [TWO_DOF, SIX_DOF])
def test_the_slide_finds_the_lip_by_the_drop_and_moves_the_estimate_there(law):
    move = np.array([0.006, 0.0, 0.0])                 # the mock-up 6 mm off along x
    task = _task(FakePortArm(true=port_off_by(move), law=law))
    _run_to(task, "SLIDE")
    assert task.run_phase("SLIDE") == "INSERT"
    lip = task.result.events["lip_found"]
    assert lip["how"] == "drop"
    assert task.port.lip == pytest.approx(ESTIMATE.lip + move, abs=2e-4)


def test_the_slide_stops_at_a_rim_beside_a_bore_off_across():
    task = _task(FakePortArm(true=port_off_by((0.0, 0.005, 0.0)), law=SIX_DOF))
    _run_to(task, "SLIDE")
    assert task.run_phase("SLIDE") == "INSERT"
    lip = task.result.events["lip_found"]
    assert lip["how"] == "stop"
    assert abs(lip["shift_W_m"][0]) < 0.002 and lip["shift_W_m"][1] == 0.0


def test_a_stalled_slide_aborts_after_its_stall_time():
    arm = FakePortArm(law=SIX_DOF)
    task = _task(arm)
    _run_to(task, "SLIDE")
    arm.stuck = lambda: True
    start = task.t
    with pytest.raises(Abort, match="stalled on the slipway 15[0-9] mm from the lip"):
        task.run_phase("SLIDE")
    assert task.t - start == pytest.approx(load_settings().slide_stall_s, abs=0.011)


@pytest.mark.parametrize("law, lead_N", [(SIX_DOF, 12.0), (TWO_DOF, 60.0)])
def test_only_the_six_dof_slide_caps_how_far_x0_leads_a_stuck_nozzle(law, lead_N):
    """A nozzle that does not move down the ramp: under the six-DOF law x0 leads it by what
    asks for the insert force at most; under the 2-DOF law it runs on (30 mm/s for the
    2 s to the stall: 60 N), the lead that pushes joints 2-3 through their friction."""
    arm = FakePortArm(law=law)
    task = _task(arm)
    _run_to(task, "SLIDE")
    arm.stuck = lambda: True
    with pytest.raises(Abort, match="stalled"):
        task.run_phase("SLIDE")
    assert float(-task.F @ ESTIMATE.up_ramp) == pytest.approx(lead_N, rel=0.02)


def test_a_phase_past_its_time_limit_aborts_naming_it():
    task = _task(FakePortArm(), **{"timeouts_s.SLIDE": 0.5})
    _run_to(task, "SLIDE")
    with pytest.raises(Abort, match=r"^SLIDE timed out after 0.5 s$"):
        task.run_phase("SLIDE")
    assert task.elapsed_s() == pytest.approx(0.51)       # the first check past the limit


# -- INSERT -------------------------------------------------------------------------------
def test_insert_enters_the_bore_without_a_search_when_the_estimate_is_right():
    task = _task(FakePortArm())
    _run_to(task, "INSERT")
    assert task.run_phase("INSERT") == "PUSH"
    entered = task.result.events["entered"]
    assert entered["depth_m"] >= load_settings().entry_depth_m
    assert entered["search_steps"] == 0


def test_the_six_dof_search_moves_across_onto_a_bore_off_the_estimate():
    task = _task(FakePortArm(true=port_off_by((0.0, 0.004, 0.0)), law=SIX_DOF))
    _run_to(task, "INSERT")
    assert task.run_phase("INSERT") == "PUSH"
    entered = task.result.events["entered"]
    assert entered["search_steps"] >= 2
    assert entered["search_shift_W_m"][1] == pytest.approx(0.004, abs=CLEARANCE_M)


def test_the_2dof_search_tries_its_offsets_in_order_until_one_enters():
    # the bore 1.5 mm above the ramp's lip: the face meets its lower rim; the offsets +1 mm
    # (further off) then -1 mm (within the clearance) along the estimate's down
    arm = FakePortArm(true=port_off_by((0.0, 0.0, 0.0), bore_W_m=-0.0015 * ESTIMATE.down),
                      law=TWO_DOF)
    task = _task(arm)
    _run_to(task, "INSERT")
    assert task.run_phase("INSERT") == "PUSH"
    entered = task.result.events["entered"]
    assert entered["search_steps"] == 2 and entered["across_offset_m"] == -0.001


def test_the_2dof_search_used_up_aborts_with_its_steps():
    arm = FakePortArm(true=port_off_by((0.0, 0.0, 0.0), bore_W_m=-0.005 * ESTIMATE.down),
                      law=TWO_DOF)
    task = _task(arm)
    _run_to(task, "INSERT")
    with pytest.raises(Abort, match=r"jammed at the mouth after 4 search steps: depth"):
        task.run_phase("INSERT")


@pytest.mark.parametrize("settings, said", [
    ({"search_steps": 1}, "jammed at the mouth after 1 search steps"),
    ({"search_range_m": 0.003}, "the search across used up its 3 mm after 1 steps"),
])
def test_the_six_dof_search_aborts_past_its_steps_or_its_range(settings, said):
    task = _task(FakePortArm(true=port_off_by((0.0, 0.008, 0.0)), law=SIX_DOF), **settings)
    _run_to(task, "INSERT")
    with pytest.raises(Abort, match=said):
        task.run_phase("INSERT")


def test_a_face_chattering_at_the_mouth_aborts_insert():
    arm = FakePortArm(true=port_off_by((0.0, 0.005, 0.0)), law=SIX_DOF)
    task = _task(arm)
    _run_to(task, "INSERT")
    arm.disturbance = lambda arm: 30.0 * (arm.chunks % 2) * np.r_[ESTIMATE.u, 0.0, 0.0, 0.0]
    with pytest.raises(Abort, match="the nozzle chatters on the port: the axial force jumped "
                                    "by more than 12 N between 10 ms checks 3 times in 100 ms"):
        task.run_phase("INSERT")


def test_in_the_bore_the_six_dof_estimate_follows_the_tip_and_the_2dof_one_stays():
    port = ESTIMATE
    tip = port.mouth + 0.02 * port.u + 0.001 * port.side - 0.0005 * port.down
    task = SimpleNamespace(port=port, x_law=tip)
    move = SixDofLaw(FakePortArm(), load_settings()).follow_bore(task)
    rel = tip - task.port.mouth
    assert rel - (rel @ port.u) * port.u == pytest.approx(np.zeros(3), abs=1e-12)
    assert move @ port.u == pytest.approx(0.0, abs=1e-12)       # across the axis only
    task = SimpleNamespace(port=port, x_law=tip)
    assert not PlanarLaw(load_settings()).follow_bore(task).any() and task.port is port


def test_the_six_dof_feed_is_slow_until_past_the_mouth():
    s = load_settings()
    six, two = SixDofLaw(FakePortArm(), s), PlanarLaw(s)
    assert six.feed_speed_m_s(0.0) == s.mouth_speed_m_s < s.insert_speed_m_s
    assert six.feed_speed_m_s(s.entered_depth_m) == s.insert_speed_m_s
    assert two.feed_speed_m_s(0.0) == s.insert_speed_m_s


def test_a_jam_counts_only_at_the_force_cap_under_the_six_dof_law():
    s = load_settings()
    assert SixDofLaw(FakePortArm(), s).jam_counts(True)
    assert not SixDofLaw(FakePortArm(), s).jam_counts(False)
    assert PlanarLaw(s).jam_counts(False)


# -- PUSH and LATCH -----------------------------------------------------------------------
def test_push_opens_the_poppet_past_its_preload():
    task = _task(FakePortArm())
    _run_to(task, "PUSH")
    assert task.run_phase("PUSH") == "LATCH"
    opened = task.result.events["poppet_open"]
    s = load_settings()
    assert opened["depth_m"] >= ESTIMATE.poppet_depth_m + s.poppet_open_past_m
    assert opened["axial_force_N"] > 40.0


def test_a_poppet_that_does_not_open_is_a_jam_only_short_of_its_face():
    arm = FakePortArm(true=dataclasses.replace(ESTIMATE, poppet_depth_m=0.065))
    arm.poppet_preload_N = 1000.0
    task = _task(arm)
    _run_to(task, "PUSH")
    with pytest.raises(Abort, match=r"jammed in the bore at depth 65.0 mm \(axial force 60.0"):
        task.run_phase("PUSH")
    at_its_face = FakePortArm()
    at_its_face.poppet_preload_N = 1000.0
    task = _task(at_its_face, **{"timeouts_s.PUSH": 4.0})
    _run_to(task, "PUSH")
    with pytest.raises(Abort, match="PUSH timed out after 4 s"):     # no jam at the face
        task.run_phase("PUSH")


def test_latch_needs_the_depth_and_the_push_for_its_hold_time():
    task = _task(FakePortArm())
    _run_to(task, "LATCH")
    assert task.run_phase("LATCH") == "DISCONNECT"
    s, latched = load_settings(), task.result.events["latched"]
    assert latched["depth_m"] >= (ESTIMATE.poppet_depth_m + ESTIMATE.poppet_stroke_m
                                  - s.latch_tolerance_m)
    assert latched["axial_force_N"] >= s.latch_force_fraction * s.push_force_N
    assert task.elapsed_s() >= s.latch_hold_s


@pytest.mark.parametrize("law", [TWO_DOF, SIX_DOF])
def test_latch_s_stop_rule_counts_a_nozzle_on_its_stop_short_by_the_estimate(law):
    """The poppet's stop 3 mm short of where the estimate puts it: the six-DOF law's rule
    takes the still nozzle under the full push as latched; the 2-DOF law times out."""
    short = dataclasses.replace(ESTIMATE, poppet_stroke_m=0.006)
    task = _task(FakePortArm(true=short, law=law))
    _run_to(task, "LATCH")
    if law == SIX_DOF:
        assert task.run_phase("LATCH") == "DISCONNECT"
        assert task.result.events["latched"]["depth_m"] == pytest.approx(0.0793 + 0.006)
    else:
        with pytest.raises(Abort, match=r"LATCH timed out after 4 s: depth 85.30 mm \(latched "
                                        r"from 86.80 mm\), axial force 60.0 N \(at least "
                                        r"51.0 N\)"):
            task.run_phase("LATCH")


@pytest.mark.parametrize("depth_mm, gained_mm, stopped", [
    (86.0, 0.1, True), (80.0, 0.1, False), (86.0, 0.5, False), (86.0, None, False)])
def test_the_six_dof_stop_rule_needs_a_still_nozzle_within_the_slack(depth_mm, gained_mm,
                                                                     stopped):
    law = SixDofLaw(FakePortArm(), load_settings())
    gained = None if gained_mm is None else gained_mm / 1000
    assert law.on_stop(depth_mm / 1000, 0.0868, gained) is stopped
    assert PlanarLaw(load_settings()).on_stop(depth_mm / 1000, 0.0868, gained) is False


# -- DISCONNECT and RETRACT ---------------------------------------------------------------
def test_disconnect_pulls_out_along_the_axis_and_records_the_tension():
    arm = FakePortArm()
    task = _task(arm)
    _run_to(task, "DISCONNECT")
    assert task.run_phase("DISCONNECT") == "RETRACT"
    assert task.depth() <= -load_settings().out_of_port_m
    assert task.result.events["disconnected"]["peak_tension_N"] < 1.0
    assert np.linalg.norm(arm.radial(arm.x)) <= CLEARANCE_M        # straight out


def test_a_latch_that_holds_aborts_the_disconnect_on_its_tension():
    task = _task(FakePortArm(latch_holds=True), tension_limit_N=50.0)
    _run_to(task, "DISCONNECT")
    with pytest.raises(Abort, match=r"disconnect tension 5[0-9].[0-9] N over the limit 50 N"):
        task.run_phase("DISCONNECT")


# -- the limits and the safe abort --------------------------------------------------------
@pytest.mark.parametrize("wrench, said", [
    ([0.0, 0.0, -200.0, 0.0, 0.0, 0.0], r"interface force 20\d.\d N over the task limit 150 N"),
    ([0.0, 0.0, 0.0, 0.0, -8.0, 0.0], r"moment at the sensor 9.\d\d N m over the task limit 7 N m"),
])
def test_a_force_or_moment_over_its_limit_aborts_and_retreats(wrench, said):
    arm = FakePortArm()
    task = _task(arm)
    arm.disturbance = lambda arm: wrench if task.phase == "SLIDE" else np.zeros(6)
    result = task.run()
    assert result.abort["phase"] == "SLIDE"
    assert re.fullmatch(said, result.abort["reason"])
    assert result.abort["safe_retreat"] and result.timeline[-1]["phase"] == "ABORT"


def test_an_abort_outside_the_port_relaxes_in_place_and_retreats_to_the_start():
    arm = FakePortArm()
    task = _task(arm, **{"timeouts_s.SLIDE": 0.5})
    result = task.run()
    assert result.abort["phase"] == "SLIDE" and result.abort["safe_retreat"]
    assert [e["outcome"] for e in result.timeline[-2:]] == ["aborted", "done"]
    assert arm.moves == []                                   # no joint-space back-out
    assert np.linalg.norm(arm.x - task.start) < load_settings().retreat_tolerance_m


def test_an_abort_in_the_port_backs_out_along_the_tool_axis_under_joint_pd():
    arm = FakePortArm(true=dataclasses.replace(ESTIMATE, poppet_depth_m=0.065))
    arm.poppet_preload_N = 1000.0
    task = _task(arm)
    result = task.run()
    s = load_settings()
    assert result.abort["phase"] == "PUSH" and result.abort["safe_retreat"]
    (X_out, duration_s, settle_s), = arm.moves
    distance = result.abort["depth_m"] + s.pull_out_to_m
    assert duration_s == pytest.approx(distance / s.pull_speed_m_s)
    assert settle_s == s.back_out_settle_s
    assert X_out[:3, 2] == pytest.approx(ESTIMATE.u, abs=1e-6)     # along the tool's axis
    assert arm.depth(X_out[:3, 3]) == pytest.approx(-s.pull_out_to_m, abs=1e-4)
    assert np.linalg.norm(arm.x - task.start) < s.retreat_tolerance_m


def test_a_retreat_that_does_not_reach_its_target_is_recorded_as_failed():
    arm = FakePortArm()
    task = _task(arm, **{"timeouts_s.SLIDE": 0.5, "timeouts_s.ABORT": 1.0})
    arm.stuck = lambda: task.phase == "ABORT"
    result = task.run()
    assert not result.abort["safe_retreat"]
    assert result.abort["retreat_failure"] == "the retreat did not reach its target in 1 s"
    assert result.timeline[-1]["phase"] == "ABORT"
    assert result.timeline[-1]["outcome"] == "failed"


def test_a_coordinator_stop_is_the_abort_and_goes_on_up():
    arm = FakePortArm()
    arm.stop_after_s = 3.0
    task = _task(arm)
    with pytest.raises(SafetyStop, match="MAXFOR"):
        task.run()
    abort = task.result.abort
    assert abort["reason"] == "SafetyStop: MAXFOR: over-force (fake)"
    assert not abort["safe_retreat"] and task.result.timeline[-1]["outcome"] == "stopped"
    assert abort["phase"] == task.result.timeline[-1]["phase"] != "ABORT"


# -- the six-DOF search against a model of the touch -------------------------------------
SIDE, DOWN = np.array([0.0, 1.0, 0.0]), np.array([0.5, 0.0, -0.866])


def _search_until_in(offset_m, first_touches=(), height_range_m=0.002, tries=16):
    """Search from a nozzle ``offset_m`` (side, down; m) off the bore's axis, the face
    touching the rim where it overhangs it (at its edge, in the direction of the offset),
    after ``first_touches`` misleading ones (a tilted face's low edge); the number of moves
    until the nozzle is within the clearance, and the moves along down in all."""
    search = AcrossSearch(load_settings({"search_height_m": height_range_m}))
    at = np.asarray(offset_m, dtype=float)
    down_m = 0.0
    for n in range(tries):
        if np.hypot(*at) < CLEARANCE_M:
            return n, down_m
        if n < len(first_touches):
            touch = np.asarray(first_touches[n], dtype=float)
        else:
            touch = NOZZLE_RADIUS_M * at / np.hypot(*at)
        point = touch[0] * SIDE + touch[1] * DOWN
        search.touched(SimpleNamespace(contact_point=lambda: point), True)
        move = search.next_move(SIDE, DOWN)
        at = at + np.array([move @ SIDE, move @ DOWN])
        down_m += float(move @ DOWN)
    return None, down_m


@pytest.mark.parametrize("offset_m, most", [((0.0097, 0.0008), 5), ((-0.006, 0.0), 3),
                                            ((0.003, -0.0015), 4), ((0.0, 0.002), 1)])
def test_the_search_moves_away_from_the_touch_onto_the_bore(offset_m, most):
    moves, _ = _search_until_in(offset_m)
    assert moves is not None and moves <= most


def test_after_a_misleading_first_touch_the_step_grows_back():
    """A tilted face touches first at its low edge, a little to the wrong side, and the
    search steps 2 mm away from the bore; halved on turning back, the step doubles again
    while the touch stays on one side, so the 11.7 mm back take 6 moves after the first (at
    a halved 1 mm step: 11)."""
    moves, _ = _search_until_in((0.0097, 0.0008), first_touches=[(-0.0031, 0.032)])
    assert moves is not None and moves <= 8


def test_the_search_along_down_keeps_to_its_height_range():
    """Touches at the face's low edge again and again (a tilt, not an offset) move the
    estimate along down at most the height range, then across by the touch's side."""
    low_edge = [(0.0005, 0.032)] * 6
    moves, down_m = _search_until_in((0.0097, 0.0008), first_touches=low_edge)
    assert abs(down_m) <= 0.002 + 1e-12
    assert moves is not None


def test_the_search_ignores_touches_while_not_pressing_and_gives_up_without_any():
    search = AcrossSearch(load_settings())
    point = 0.03 * SIDE
    search.touched(SimpleNamespace(contact_point=lambda: point), False)
    assert search.next_move(SIDE, DOWN) is None


# -- no MuJoCo ----------------------------------------------------------------------------
def test_the_task_runs_on_the_fake_without_mujoco_or_the_hardware_level():
    code = ("import sys; from tests.unit.refuel_fake import ESTIMATE, FakePortArm;"
            "from forcer.task.refuel import RefuelTask;"
            "r = RefuelTask(FakePortArm(), ESTIMATE, nozzle_radius_m=0.0324).run();"
            "assert r.completed;"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'mujoco'"
            " or m.startswith('forcer.hardware.sim')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
