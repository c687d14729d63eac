"""The refuelling task judged from the simulation, not from the task's own flags: the history's
joint angles are put through the plant's MuJoCo model (the scene as it ran) to find where the
nozzle tip went, and the simulation's latch (poppet) joint record says whether it engaged."""

import json

import numpy as np
import pytest

from forcer.hardware.sim.geometry import NOZZLE_CLEARANCE_M   # first: it picks OSMesa
from forcer.hardware.sim.scenes import latch_engaged, port_geometry
from forcer.experiments.refuel import refuel
from forcer.organizer.results import load_run
from forcer.organizer.runner import plant_of

import mujoco  # noqa: E402  (after forcer.hardware.sim, which chose the GL backend)


def _deepest_seat(folder):
    """(depth, radial offset, scene params, poppet position) at the history's deepest sample,
    all from the simulation: history q -> plant kinematics; poppet from plant_truth.npz."""
    run = load_run(folder)
    config = run.config()
    plant = plant_of(config)
    geo = port_geometry(plant.scene.params)
    site = plant.model.site("tool_tip").id
    t, q = run.history.array("t"), run.history.array("q")
    depths, radials = [], []
    for row in q[::5]:
        plant.data.qpos[:6] = row
        mujoco.mj_kinematics(plant.model, plant.data)
        rel = plant.data.site_xpos[site] - geo["mouth"]
        depth = float(rel @ geo["u"])
        depths.append(depth)
        radials.append(float(np.linalg.norm(rel - depth * geo["u"])))
    k = int(np.argmax(depths))
    truth = np.load(folder / "plant_truth.npz")
    j = min(int(np.searchsorted(truth["t"], t[::5][k])), len(truth["t"]) - 1)
    return depths[k], radials[k], plant.scene.params, float(truth["poppet_m"][j])



def _assert_seated(depth, radial, params, poppet) -> None:
    """The simulation's seat: the deepest sample at the seated depth (1 mm allowed), inside
    the bore's clearance (0.5 mm for contact penetration and the faceted staves), the latch
    joint engaged."""
    seated = params.port_depth_m + params.poppet_stroke_m - params.latch_margin_m
    assert depth >= seated - 0.001 and radial <= NOZZLE_CLEARANCE_M + 0.0005
    assert latch_engaged(params, poppet)

@pytest.mark.slow
def test_two_dof_refuel_seats_the_nozzle_and_engages_the_latch(tmp_path):
    summary = refuel(tmp_path, [], video_frames=0)
    depth, radial, params, poppet = _deepest_seat(tmp_path)
    seated = params.port_depth_m + params.poppet_stroke_m - params.latch_margin_m
    print(f"\nrefuel 0 deg: deepest {1000 * depth:.2f} mm (seated {1000 * seated:.2f} mm), "
          f"radial {1000 * radial:.2f} mm, poppet {1000 * poppet:.2f} mm, phases "
          f"{json.dumps({k: round(v, 2) for k, v in summary['phase_time_s'].items()})}")
    assert depth >= seated - 0.001                       # at the seated depth ...
    assert radial <= NOZZLE_CLEARANCE_M + 0.0005         # ... inside the bore
    assert latch_engaged(params, poppet)                 # the latch joint engaged
    assert summary["success"] and summary["task_completed"]
    assert summary["criteria"]["within_jr3_limits"]
    assert [e["phase"] for e in summary["timeline"]] == [
        "APPROACH", "CONTACT", "SLIDE", "INSERT", "PUSH", "LATCH", "DISCONNECT", "RETRACT"]
    # the poppet opened near its 40 N (the axial force the task measured when it passed)
    assert 35.0 < summary["criteria"]["poppet_opened_at_axial_force_N"] < 60.0
    # the video of the run renders offscreen (shortened: 4 frames)
    from PIL import Image

    from forcer.experiments.refuel import write_video

    with Image.open(write_video(tmp_path, max_frames=4)) as gif:
        assert gif.n_frames == 4 and gif.size == (480, 360)


@pytest.mark.slow
def test_a_misaligned_port_aborts_safely_with_its_phase_and_reason(tmp_path):
    """4 deg of elevation error is past the rigid nozzle's 1.8 deg: the task must abort, say
    where and why, and leave: the nozzle ends outside the port, the latch not engaged."""
    summary = refuel(tmp_path, ["task.elevation_error_deg=4"], video_frames=0)
    abort = summary["abort"]
    print(f"\nrefuel 4 deg: abort in {abort['phase']}: {abort['reason']}")
    assert not summary["success"]
    assert abort["phase"] in ("INSERT", "PUSH") and "jammed" in abort["reason"]
    # the joint-PD back-out: before it, the wedged rigid nozzle chattered on the staves as
    # x0 walked back and the coordinator's force-step check stopped the arm
    assert abort["safe_retreat"] and summary["stop"] is None
    depth, radial, params, poppet = _deepest_seat(tmp_path)
    assert depth < params.port_depth_m                   # never reached the poppet
    truth = np.load(tmp_path / "plant_truth.npz")
    assert not latch_engaged(params, float(truth["poppet_m"][-1]))


@pytest.mark.slow
def test_the_slide_finds_the_lip_of_a_port_off_along_the_slipway(tmp_path):
    """The port 8 mm off the estimate in x (7 mm along its axis): SLIDE finds the lip by touch
    (the rim dropping off the ramp) and the task measures its depths from there, so PUSH and
    LATCH judge the poppet and the latch where they are; judged from the simulation."""
    summary = refuel(tmp_path, ["task.port_dx_m=0.008"], video_frames=0)
    depth, radial, params, poppet = _deepest_seat(tmp_path)
    lip = summary["events"]["lip_found"]
    print(f"\nrefuel dx 8 mm: lip found by {lip['how']}, shifted "
          f"{np.round(1000 * np.array(lip['shift_W_m']), 2)} mm")
    assert lip["how"] == "drop"
    # the shift is the port's 8 mm, less the controller model's tip error against the plant's
    # (about 1.3 mm in x at the lip: the thesis kinematics against corke-1994)
    assert abs(lip["shift_W_m"][0] - 0.008) < 0.002 and abs(lip["shift_W_m"][1]) < 1e-9
    assert summary["success"] and summary["criteria"]["simulation"]["seated"]
    _assert_seated(depth, radial, params, poppet)


@pytest.mark.slow
def test_six_dof_refuel_seats_the_nozzle_with_the_wrist_off_the_singularity(tmp_path):
    """The same task under the six-DOF law (task.law=six-dof, refuel-6dof.toml: realised by
    admittance): judged from the simulation as the 2-DOF run, and the wrist stays far from
    q5 = 0 all the way."""
    summary = refuel(tmp_path, ["task.law=six-dof"], video_frames=0)
    depth, radial, params, poppet = _deepest_seat(tmp_path)
    q5 = np.degrees(load_run(tmp_path).history.array("q")[:, 4])
    print(f"\nrefuel six-dof 0 deg: deepest {1000 * depth:.2f} mm, radial {1000 * radial:.2f} "
          f"mm, poppet {1000 * poppet:.2f} mm, q5 {q5.min():.1f}..{q5.max():.1f} deg, axis "
          f"{summary['criteria']['simulation']['axis_misalignment_deg']:.2f} deg off the bore")
    assert summary["law"] == "six-dof"
    _assert_seated(depth, radial, params, poppet)
    assert summary["success"] and summary["criteria"]["simulation"]["seated"]
    assert summary["criteria"]["within_jr3_limits"]
    assert [e["phase"] for e in summary["timeline"]] == [
        "APPROACH", "CONTACT", "SLIDE", "INSERT", "PUSH", "LATCH", "DISCONNECT", "RETRACT"]
    assert q5.max() < -10.0       # 10 deg or more from q5 = 0: effective mass 103 kg at most
    # at the approach point the tool holds its orientation (the joint integral takes out the
    # model's gravity error, which made the torque form droop 1.7 deg there), and seated the
    # nozzle lies within 1 deg of the bore
    trim = summary["events"]["orientation_trim"]
    assert abs(trim["error_before_deg"]) < 0.2
    assert summary["criteria"]["simulation"]["axis_misalignment_deg"] < 1.0


@pytest.mark.slow
def test_six_dof_refuel_turns_the_nozzle_onto_a_port_4_deg_off(tmp_path):
    """What the six-DOF law buys: at 4 deg of elevation error, past the rigid nozzle's
    1.8 deg, the task turns the held orientation the way the contact turns the nozzle and
    seats it; judged from the simulation as above."""
    summary = refuel(tmp_path, ["task.law=six-dof", "task.elevation_error_deg=4"],
                     video_frames=0)
    depth, radial, params, poppet = _deepest_seat(tmp_path)
    simulation = summary["criteria"]["simulation"]
    print(f"\nrefuel six-dof 4 deg: deepest {1000 * depth:.2f} mm, radial {1000 * radial:.2f} "
          f"mm, turned {summary['events']['alignment_deg']:.1f} deg, seated "
          f"{simulation['axis_misalignment_deg']:.2f} deg off the bore")
    assert summary["success"] and simulation["seated"]
    _assert_seated(depth, radial, params, poppet)
    # the held orientation turned by degrees, and the nozzle sits closer to the bore's axis
    # than the 4 deg it came in at
    assert summary["events"]["alignment_deg"] > 2.0
    assert simulation["axis_misalignment_deg"] < 2.5


@pytest.mark.slow
def test_six_dof_refuel_finds_a_port_9_mm_off_across_the_slipway_by_touch(tmp_path):
    """The port 9 mm off across the slipway, 5 mm along it, 1.7 deg in azimuth and -0.6 deg
    in elevation (one of the sweep's draws): the face lands on the stave ring; the search
    moves the estimate away from where the face touches, halving its step at each change
    of side, the admittance carries the nozzle across through joint 1's friction, and the
    nozzle seats, judged from the simulation."""
    summary = refuel(tmp_path, ["task.law=six-dof", "task.port_dx_m=-0.005",
                                "task.port_dy_m=-0.009", "task.azimuth_error_deg=1.7",
                                "task.elevation_error_deg=-0.6"], video_frames=0)
    depth, radial, params, poppet = _deepest_seat(tmp_path)
    entered = summary["events"]["entered"]
    print(f"\nrefuel six-dof dy -9 mm: {entered['search_steps']} search steps, estimate moved "
          f"{1000 * np.array(entered['search_shift_W_m'])} mm; deepest {1000 * depth:.2f} mm, "
          f"radial {1000 * radial:.2f} mm")
    assert entered["search_steps"] >= 3
    assert abs(entered["search_shift_W_m"][1] + 0.009) < 0.002     # onto the true port
    assert summary["success"] and summary["criteria"]["simulation"]["seated"]
    _assert_seated(depth, radial, params, poppet)
    assert summary["criteria"]["within_jr3_limits"]


@pytest.mark.slow
def test_a_face_chattering_on_the_rim_is_a_safe_abort_not_a_coordinator_stop(tmp_path):
    """The port 4 mm off across the slipway (the face lands on the stave ring) on the
    frictionless plant, the six-DOF law's torque realisation (task.law=six-dof-torque): the
    face chatters on the rigid ring (Hogan's force feedback along the port axis) before any
    search; before the task's chatter guard the coordinator's force-step check stopped the
    arm (Fz +153 N between two samples); now the task aborts on it, backs out and retreats,
    and nothing ever reached the JR3's limits."""
    summary = refuel(tmp_path, ["task.law=six-dof-torque", "plant.friction=none",
                                "task.port_dy_m=0.004"], video_frames=0)
    abort = summary["abort"]
    print(f"\nrefuel six-dof dy 4 mm frictionless: abort in {abort['phase']}: {abort['reason']}")
    assert abort["phase"] == "INSERT" and "chatters" in abort["reason"]
    assert abort["safe_retreat"] and summary["stop"] is None
    assert summary["criteria"]["within_jr3_limits"]


@pytest.mark.slow
def test_a_six_dof_abort_in_the_bore_backs_out_under_joint_pd_and_retreats_safely(tmp_path):
    """2 deg of azimuth error wedges the nozzle in PUSH under the six-DOF law's torque
    realisation (task.law=six-dof-torque: joint 1's friction holds the yaw): the task's moment limit aborts, and the arm leaves the port
    under joint PD along the tool's own axis (the law's force feedback would turn the wrist
    into the wedge until the coordinator's MAXFOR stop, as it did before), then retreats."""
    summary = refuel(tmp_path, ["task.law=six-dof-torque", "task.azimuth_error_deg=-2"],
                     video_frames=0)
    abort = summary["abort"]
    print(f"\nrefuel six-dof azimuth -2 deg: abort in {abort['phase']}: {abort['reason']}")
    assert not summary["success"]
    assert "over the task limit" in abort["reason"]
    assert abort["safe_retreat"] and summary["stop"] is None
    assert summary["criteria"]["within_jr3_limits"]
    truth = np.load(tmp_path / "plant_truth.npz")
    params = plant_of(load_run(tmp_path).config()).scene.params
    geo = port_geometry(params)
    assert float((truth["tip_W"][-1] - geo["mouth"]) @ geo["u"]) < -0.02   # out of the port


@pytest.mark.parametrize("item, said", [
    ("task.law=rigid", "task.law: 'rigid' is not allowed; allowed: two-dof, six-dof, "
                       "six-dof-torque"),
    ("task.push_force_N=-1", "task.push_force_N: -1 is out of range; allowed [1, 200]"),
    ("task.elevation_error_deg=12", "task.elevation_error_deg: 12 is out of range; allowed "
                                    "[-10, 10]"),
    ("controller.K_N_per_m=-1", "controller.K_N_per_m")])
def test_forcer_run_refuel_refuses_bad_settings_and_leaves_no_folder(tmp_path, capsys, item, said):
    from forcer.cli import main

    out = tmp_path / "refused"
    assert main(["run", "refuel", "--out", str(out), "--set", item]) == 2
    assert said in capsys.readouterr().err
    assert not out.exists()
