"""The scenes, with the tool driven kinematically by the rig (no coordinator yet): the sprung
platform through the F/T path, sliding on the aluminium plate, and the UARRSI mock-up."""

import math

import numpy as np
import pytest

from forcer import ConfigError
from forcer.hardware.sim.arm import SimulatedArm
from forcer.hardware.sim.geometry import NOZZLE_CLEARANCE_M, NOZZLE_HEAD_RADIUS_M
from forcer.hardware.sim.render import render_png
from forcer.hardware.sim.rig import ToolRig
from forcer.hardware.sim.scenes import (SCENES, Scene, latch_engaged,
                                        port_clearance_range_m, port_geometry)
from forcer.sensing import JR3Sensor, JR3Spec

SPEC = JR3Spec()


def _tared_force_W(rig, sensor, tare_counts):
    """F_int from JR3 counts, world axes: tared out of contact at the same orientation (so the
    tool's weight cancels) and rotated with the rig's sensor orientation."""
    counts, _ = sensor.convert(rig.ft_wrench_So_S())
    F_totext_S = (counts - tare_counts) * SPEC.count_size
    return -(rig.R_WS @ F_totext_S[:3])


def test_pressing_the_sprung_platform_gives_k_times_compression():
    scene = Scene.make("foam-platform")
    k = scene.params.stiffness_N_per_m
    rig = ToolRig(scene)
    rig.place((-0.9, scene.params.height_m + 0.02), math.pi)   # tool straight down, clear
    sensor = JR3Sensor()
    for _ in range(300):
        rig.drive((0.0, 0.0))
    tare = np.mean([sensor.convert(rig.ft_wrench_So_S())[0] for _ in range(10)], axis=0)
    rest = rig.joint_position("foam_slide")      # the platform's own weight
    for push in (10.0, 20.0, 40.0):
        for _ in range(2500):
            rig.drive((0.0, -push))
        measured = -_tared_force_W(rig, sensor, tare)[2]      # the tool pushes down: F_int_z < 0
        expected = k * (rest - rig.joint_position("foam_slide"))
        print(f"\npush {push:.0f} N: F/T {measured:.3f} N, k x compression {expected:.3f} N")
        assert measured == pytest.approx(expected, rel=0.02)


def test_sliding_on_the_aluminium_keeps_contact_and_friction_ratio():
    scene = Scene.make("aluminium-platform")
    mu = scene.params.friction
    rig = ToolRig(scene)
    rig.place((-0.75, scene.params.height_m + 0.002), math.pi)
    x0 = rig.tip[0]
    in_contact, steps, forces = 0, 0, []
    for k in range(4000):
        t = k * 1e-3
        x_ref = x0 - 0.05 * max(0.0, t - 0.5)                 # drag at 50 mm/s
        fx = 3000.0 * (x_ref - rig.tip[0]) - 300.0 * rig.tip_velocity[0]
        rig.drive((fx, -20.0))
        if t > 1.0:
            force, n = rig.tool_contact_force_W("platform")
            steps += 1
            if n:
                in_contact += 1
                forces.append(force)
    forces = np.array(forces)
    ratio = np.mean(np.hypot(forces[:, 0], forces[:, 1])) / np.mean(forces[:, 2])
    print(f"\ncontact {in_contact / steps:.1%} of steps, normal {forces[:, 2].mean():.2f} N, "
          f"Ft/Fn {ratio:.4f} (mu {mu})")
    assert in_contact / steps >= 0.95
    assert forces[:, 2].mean() == pytest.approx(20.0, rel=0.02)
    assert ratio == pytest.approx(mu, rel=0.05)


def _insert(misalignment_deg, seconds=8.0):
    """Slide the nozzle down the slipway and push it along the port axis with a force that
    ramps from 8 N to 80 N after 3 s. Returns a per-step log."""
    scene = Scene.make("uarrsi-mockup")
    geo = port_geometry(scene.params)
    u, down = geo["u"], geo["down"]
    rig = ToolRig(scene)
    pitch = math.atan2(u[0], u[2]) + math.radians(misalignment_deg)
    start = geo["lip"] + 0.12 * geo["up_ramp"] + np.array([0.0, 0.0, 0.01])
    rig.place((start[0], start[2]), pitch)
    sensor = JR3Sensor()
    log = []
    for k in range(round(seconds * 1000)):
        t = k * 1e-3
        depth = float(np.dot(rig.tip - geo["mouth"], u))
        axial = 8.0 if t < 3.0 else min(80.0, 8.0 + 20.0 * (t - 3.0))
        press = 4.0 if depth < 0.01 else 0.0          # ride the ramp until inside the bore
        force = axial * u + press * down
        rig.drive((force[0], force[2]))
        counts, _ = sensor.convert(rig.ft_wrench_So_S())
        F_S = counts * SPEC.count_size
        weight_S = rig.R_WS.T @ np.array([0, 0, -rig.payload.sensed_mass_kg * 9.81])
        contact_S = F_S[:3] - weight_S        # the scene's force on the tool, sensor axes
        log.append({"t": t, "depth": depth, "speed": float(np.dot(rig.tip_velocity, u)),
                    "poppet": rig.joint_position("poppet_slide"), "axial_N": -contact_S[2],
                    "lateral_N": float(np.hypot(*contact_S[:2])),
                    "moment_Nm": float(np.linalg.norm(F_S[3:])),
                    "on_ramp": rig.tool_contact_force_W("ramp")[1] > 0})
    return scene, log


def test_aligned_nozzle_slides_in_opens_the_poppet_and_latches():
    scene, log = _insert(0.0)
    p = scene.params
    depths = np.array([e["depth"] for e in log])
    before_port = [e for e in log if e["depth"] < 0]
    assert sum(e["on_ramp"] for e in before_port) > 100   # it slides down the slipway first ...
    assert depths.max() > p.port_depth_m               # ... and into the port
    rest = log[2900]["poppet"]
    # (the nozzle's arrival knocks the poppet briefly; the opening is during the force ramp)
    opening = next(e for e in log if e["t"] > 3.0 and e["poppet"] > rest + 0.0003)
    print(f"\npoppet opened at {opening['axial_N']:.2f} N axial (configured "
          f"{p.poppet_opening_force_N} N), t = {opening['t']:.2f} s")
    assert opening["axial_N"] == pytest.approx(p.poppet_opening_force_N, rel=0.05)
    assert latch_engaged(p, log[-1]["poppet"])
    assert not latch_engaged(p, rest)


def test_misaligned_nozzle_jams():
    """8 deg off the port axis (the faceted bore with 0.05 in of clearance and a 79 mm head
    admits about 1.8 deg): axial progress under 1 mm/s for 0.5 s while the moment at the
    sensor exceeds 1 N m or the lateral force 5 N (the documented jam thresholds)."""
    scene, log = _insert(8.0)
    window = [e for e in log if 6.0 <= e["t"] < 6.5]
    assert all(abs(e["speed"]) < 1e-3 for e in window)
    assert all(e["moment_Nm"] > 1.0 or e["lateral_N"] > 5.0 for e in window)
    assert max(e["depth"] for e in log) < scene.params.port_depth_m / 2
    assert not latch_engaged(scene.params, log[-1]["poppet"])


def test_faceted_port_clearance_is_within_10_percent_of_nominal():
    params = Scene.make("uarrsi-mockup").params
    nozzle_radius = NOZZLE_HEAD_RADIUS_M
    low, high = port_clearance_range_m(params, nozzle_radius)
    assert low == pytest.approx(NOZZLE_CLEARANCE_M)
    assert high <= 1.10 * NOZZLE_CLEARANCE_M
    coarse = Scene.make("uarrsi-mockup", port_segments=12).params
    assert port_clearance_range_m(coarse, nozzle_radius)[1] > 1.10 * NOZZLE_CLEARANCE_M


@pytest.mark.parametrize("name", sorted(SCENES))
def test_each_scene_renders_to_png(name, tmp_path):
    import matplotlib.image

    arm = SimulatedArm.build(scene=name, q0=np.deg2rad([0, -115, 0, 0, 0, 0]))
    path = render_png(arm.plant.model, arm.plant.data, tmp_path / f"{name}.png", 320, 240)
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (240, 320)
    assert image[..., :3].std() > 0.02          # a picture, not a blank frame


def test_scene_parameters_are_checked():
    assert Scene.make("aluminium-platform", height_m=-0.2).params.height_m == -0.2
    with pytest.raises(ConfigError, match="unknown parameter 'colour'.*allowed: centre_x_m"):
        Scene.make("aluminium-platform", colour="red")


@pytest.mark.parametrize("azimuth, elevation", [(180.0, 0.0), (-90.0, 0.0), (0.0, 90.0),
                                                (30.0, 86.0), (-120.0, -20.0)])
def test_flat_face_lies_where_its_parameters_say(azimuth, elevation):
    import mujoco

    from forcer.hardware.sim.scenes import face_frame, scene_xml

    scene = Scene.make("flat-face", centre_x_m=0.7, centre_y_m=0.1, centre_z_m=-0.5,
                       normal_azimuth_deg=azimuth, normal_elevation_deg=elevation, size_m=0.1)
    model = mujoco.MjModel.from_xml_string(
        f"<mujoco><worldbody>{scene_xml(scene)}</worldbody></mujoco>")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    a, e = math.radians(azimuth), math.radians(elevation)
    n = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    R = face_frame(scene.params)
    np.testing.assert_allclose(R[:, 2], n, atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    centre = np.array([0.7, 0.1, -0.5])       # above the floor (z -0.75)
    geomid = np.zeros(1, dtype=np.int32)
    for in_plane, hits in ((0.0, True), (0.045, True), (0.055, False)):
        for axis in (0, 1):
            start = centre + 0.05 * n + in_plane * R[:, axis]
            distance = mujoco.mj_ray(model, data, start, -n, None, 1, -1, geomid)
            if hits:        # the ray from 5 cm out along the normal meets the face there
                assert geomid[0] == model.geom("face").id
                assert distance == pytest.approx(0.05, abs=1e-9)
            else:           # past the edge: the floor or nothing
                assert geomid[0] != model.geom("face").id


def test_tool_face_is_a_massless_pad_at_the_tip_touching_at_its_corners():
    """plant.tool_face_half_width_m: a square pad whose outer face is centred on the tool
    tip, the only tool geom at the tip; pressed 0.5 mm into a horizontal face at the
    six-DOF press pose it touches at its four corners; the mass properties do not change."""
    import mujoco

    from forcer.hardware.sim.mjcf import TOOL_FACE_THICKNESS_M

    q = np.radians([0.0, 0.0, 150.0, 0.0, 30.0, 0.0])
    scene = Scene.make("flat-face", centre_x_m=0.665933, centre_y_m=0.14909,
                       centre_z_m=-0.77039 + 0.0005, normal_elevation_deg=90.0, size_m=0.2)
    arms = [SimulatedArm.build(plant_set="thesis", scene=scene, friction="none", q0=q,
                               tool_face_half_width_m=a) for a in (0.0, 0.04)]
    plain, padded = (arm.plant for arm in arms)
    for plant in (plain, padded):
        mujoco.mj_forward(plant.model, plant.data)
    np.testing.assert_array_equal(plain.model.body_mass, padded.model.body_mass)
    np.testing.assert_array_equal(plain.model.body_inertia, padded.model.body_inertia)
    m, d = padded.model, padded.data
    tip = d.site("tool_tip").xpos
    pad = d.geom("tool_face")
    np.testing.assert_allclose(pad.xpos + pad.xmat.reshape(3, 3)[:, 2] * TOOL_FACE_THICKNESS_M / 2,
                               tip, atol=1e-9)
    touching = [(m.geom(c.geom1).name, m.geom(c.geom2).name, c.pos.copy())
                for c in d.contact[:d.ncon]]
    assert len(touching) == 4 and all({a, b} == {"tool_face", "face"} for a, b, _ in touching)
    corners = np.sort(np.abs(np.array([p for _, _, p in touching])[:, :2] - tip[:2]), axis=0)
    np.testing.assert_allclose(corners, 0.04, atol=1e-6)
    with pytest.raises(ConfigError, match="tool_face_half_width_m"):
        SimulatedArm.build(plant_set="thesis", tool_face_half_width_m=0.001)
