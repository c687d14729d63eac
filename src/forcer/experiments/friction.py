"""Friction and gravity identification on the arm (thesis section 6.2, recommendation 2: "a
statistical study of the PUMA arm ... the stiction forces acting at the joints should be
estimated"), through the arm interface only: encoders in, currents out, one interrupt at a
time, as on a real arm. The fitting maths is :mod:`forcer.model.friction_fit`.

Per joint, the others held by joint PD:
  1. constant-velocity sweeps over ``sweep_deg`` at each of ``speeds_rad_s``, both ways (joint
     PD around a ramp of q): per stretch of the sweep the mean angle, the mean velocity (encoder
     difference over the stretch) and the mean torque (current x torque constant x gear
     ratio), fitted to gravity + Coulomb per direction + viscous;
  2. breakaway ramps: from rest at three places in the sweep, the torque rises slowly from the
     fitted gravity torque until the encoder moves; the torque where motion began, less
     gravity, is the breakaway level.
Then a quasi-static pose sweep: at a grid of (q2, q3) poses joints 2 and 3 each crawl a few
degrees both ways, and the mean torque less the fitted friction is the gravity torque there;
those fit the first moments of links 2 and 3 (Pinocchio's joint-torque regressor).

The result is a complete parameter set (the controller's set with identified drives' friction
and links' centres of mass) in the format of ``forcer/data/puma560``, which a scenario names
with ``controller.parameter_set = "path/to/identified.toml"``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from forcer.errors import ConfigError
from forcer.model.friction_fit import (
    BreakawayFit,
    SweepFit,
    fit_breakaway,
    fit_first_moments,
    fit_sweep,
)
from forcer.model.parameters import Puma560Parameters, parameters_toml
from forcer.model.puma560 import Puma560

__all__ = [
    "FrictionIdSettings",
    "IdentifiedFriction",
    "friction_compensation",
    "friction_compensation_headline",
    "friction_compensation_verdict",
    "friction_id",
    "friction_id_headline",
    "friction_id_verdict",
    "identification_folder",
    "identify",
    "identified_parameters",
]

_READY_DEG = (0.0, -90.0, 90.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FrictionIdSettings:
    """How the identification runs (angles in deg, FGL joint angles).

    Attributes:
        speeds_rad_s: sweep speeds.
        sweep_deg: per joint, the (start, end) of its sweep; the others sit at ``base_q_deg``.
        base_q_deg: per joint, the pose of the other joints during its sweep.
        stretches_per_pass: stretches (fit points) each constant-velocity pass is cut into.
        pd_wn_rad_s: bandwidth of the joint PD that holds and drives the joints.
        ramps_per_direction: breakaway ramps per direction and joint (at distinct angles).
        ramp_time_s: a ramp reaches twice the fitted Coulomb level in this time.
        breakaway_velocity_rad_s, velocity_window_cycles: the joint has broken free when its
            encoder velocity over the last window of interface cycles exceeds this.
        gravity_q2_deg, gravity_q3_deg: the quasi-static pose grid (joints 1, 4-6 at 0).
        crawl_deg, crawl_rad_s: each joint's excursion either side of the pose, and its
            speed: one pass up through the pose and one down.
    """

    speeds_rad_s: tuple = (0.05, 0.1, 0.2, 0.4)
    sweep_deg: tuple = ((-80, 80), (-170, -10), (10, 170), (-80, 80), (-80, 80), (-80, 80))
    base_q_deg: tuple = (_READY_DEG,) * 6
    stretches_per_pass: int = 16
    pd_wn_rad_s: float = 25.0
    ramps_per_direction: int = 3
    ramp_time_s: float = 8.0
    breakaway_velocity_rad_s: float = 0.005
    velocity_window_cycles: int = 10
    gravity_q2_deg: tuple = (-160.0, -135.0, -110.0, -85.0, -60.0)
    gravity_q3_deg: tuple = (-20.0, 20.0, 60.0, 100.0, 135.0)
    crawl_deg: float = 3.0
    crawl_rad_s: float = 0.1

    def __post_init__(self) -> None:
        if not self.speeds_rad_s or min(self.speeds_rad_s) <= 0 or max(self.speeds_rad_s) > 2:
            raise ConfigError(
                f"friction-id speeds_rad_s {self.speeds_rad_s}: allowed values "
                "in (0, 2] rad/s, at least one"
            )
        if len(self.sweep_deg) != 6 or any(b - a < 90 for a, b in self.sweep_deg):
            raise ConfigError(
                f"friction-id sweep_deg {self.sweep_deg}: six (start, end) "
                "pairs, each at least 90 deg wide (the width separates the "
                "Coulomb asymmetry from gravity)"
            )
        if not 2 <= self.ramps_per_direction <= 10:
            raise ConfigError(
                f"friction-id ramps_per_direction {self.ramps_per_direction}: allowed 2..10"
            )


@dataclass
class IdentifiedFriction:
    """What the identification found (joint side, arrays of 6 where per joint)."""

    sweeps: list  # SweepFit per joint
    breakaway: list  # BreakawayFit per joint
    points: list  # per joint: (q, qd, tau) arrays of the sweep stretches
    ramps: list  # per joint: list of (q_rad, breakaway_Nm)
    gravity_poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    gravity_joint: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    gravity_Nm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    simulated_s: float = 0.0


class _Driver:
    """Joint PD on the arm, one interrupt per cycle, every command logged; a stop asked for
    (``stop_request``, a :class:`~forcer.coordinator.safety.StopRequest`) raises Interrupted at
    the next cycle."""

    def __init__(self, arm, model: Puma560, wn_rad_s: float, stop_request=None) -> None:
        from forcer.control.joint_pd import JMIN_KG_M2

        self.arm, self.motors = arm, model.motors
        self.stop_request = stop_request
        self.dt = arm.interrupt_period_us * 1e-6
        self.kp = JMIN_KG_M2 * wn_rad_s**2
        self.kv = 2.0 * JMIN_KG_M2 * wn_rad_s
        self.q_prev = arm.read_encoders()
        self.qd = np.zeros(6)
        self.cycles = 0
        self._recent = [self.q_prev]

    def cycle(self, q_ref, qd_ref, torque_override=None):
        """One cycle: measure, PD towards (q_ref, qd_ref), override joints given as
        {joint: torque}, send. Returns (q measured, torque sent)."""
        if self.stop_request is not None:
            self.stop_request.check()
        q = self.arm.read_encoders()
        self.qd += 0.5 * ((q - self.q_prev) / self.dt - self.qd)
        self.q_prev = q
        self._recent = self._recent[-63:] + [q]
        tau = self.kp * (q_ref - q) + self.kv * (qd_ref - self.qd)
        for j, torque in (torque_override or {}).items():
            tau[j] = torque
        current = np.clip(
            self.motors.torque_to_current(tau),
            -self.motors.current_limit_A,
            self.motors.current_limit_A,
        )
        self.arm.write_currents(current)
        self.arm.wait_for_interrupt()
        self.cycles += 1
        return q, self.motors.current_to_torque(current)

    def q_history(self, cycles: int):
        """How far each joint moved over the last ``cycles`` cycles (None: not that many yet)."""
        if len(self._recent) <= cycles:
            return None
        return self._recent[-1] - self._recent[-1 - cycles]

    def move(self, q_target, speed_rad_s: float = 0.5, settle_s: float = 0.5) -> None:
        """A smooth joint-space move to q_target, then hold."""
        start = self.arm.read_encoders()
        span = float(np.max(np.abs(q_target - start)))
        n = max(1, int(math.ceil(1.5 * span / speed_rad_s / self.dt)))
        for i in range(n + int(settle_s / self.dt)):
            s = min(1.0, (i + 1) / n)
            self.cycle(start + s * s * (3 - 2 * s) * (q_target - start), np.zeros(6))

    def ramp(self, j: int, q_from: float, q_to: float, speed: float):
        """Joint j at constant speed from q_from to q_to (already there at rest), others held.
        Returns the log rows (t, q_j, tau_j) of the pass."""
        base = self.arm.read_encoders().copy()
        base[j] = q_from
        direction = 1.0 if q_to > q_from else -1.0
        duration = abs(q_to - q_from) / speed
        rows = []
        for i in range(int(duration / self.dt) + int(0.3 / self.dt)):
            t = i * self.dt
            ref, vel = base.copy(), np.zeros(6)
            ref[j] = q_from + direction * speed * min(t, duration)
            vel[j] = direction * speed if t < duration else 0.0
            q, tau = self.cycle(ref, vel)
            rows.append((t, q[j], tau[j]))
        return np.array(rows), duration


def _stretches(rows: np.ndarray, duration: float, n: int, speed: float):
    """(mean q, mean velocity, mean torque) of n equal stretches of a pass's constant-velocity
    part (the first 0.5 s and ten cycles at the end dropped: the acceleration)."""
    t = rows[:, 0]
    dt = t[1] - t[0]
    settle = min(0.5, 0.2 * duration)
    keep = (t > settle) & (t < duration - 10 * dt)
    q, tau, t = rows[keep, 1], rows[keep, 2], t[keep]
    edges = np.linspace(0, len(q), n + 1).astype(int)
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        if b - a < 3:
            continue
        out.append((q[a:b].mean(), (q[b - 1] - q[a]) / (t[b - 1] - t[a]), tau[a:b].mean()))
    return out


def _sweep_joint(drv: _Driver, j: int, settings: FrictionIdSettings):
    lo, hi = np.deg2rad(settings.sweep_deg[j])
    target = np.deg2rad(settings.base_q_deg[j])
    target[j] = lo
    drv.move(target)
    points = []
    for speed in settings.speeds_rad_s:
        for a, b in ((lo, hi), (hi, lo)):
            rows, duration = drv.ramp(j, a, b, speed)
            points += _stretches(rows, duration, settings.stretches_per_pass, speed)
    q, qd, tau = np.array(points).T
    return fit_sweep(q, qd, tau), (q, qd, tau)


def _breakaway_ramps(drv: _Driver, j: int, fit: SweepFit, settings: FrictionIdSettings):
    lo, hi = np.deg2rad(settings.sweep_deg[j])
    places = np.linspace(lo, hi, settings.ramps_per_direction + 2)[1:-1]
    found = []
    for place in places:
        for direction in (+1, -1):
            target = drv.arm.read_encoders().copy()
            target[j] = place
            drv.move(target)
            hold = drv.arm.read_encoders().copy()
            q_start = hold[j]
            coulomb = fit.coulomb_positive_Nm if direction > 0 else fit.coulomb_negative_Nm
            rate = 2.0 * abs(coulomb) / settings.ramp_time_s
            gravity = float(fit.gravity_Nm(q_start))
            window = settings.velocity_window_cycles
            # release the joint to the fitted gravity torque first: its bristles spring back
            # from the friction the PD hold left in them, then the ramp starts from rest
            for _ in range(int(0.3 / drv.dt)):
                drv.cycle(hold, np.zeros(6), {j: gravity})
            log = []
            for i in range(int(2.5 * settings.ramp_time_s / drv.dt)):
                torque = gravity + direction * rate * i * drv.dt
                q, _ = drv.cycle(hold, np.zeros(6), {j: torque})
                log.append(torque)
                moved = drv.q_history(window)
                if (
                    i >= window
                    and abs(moved[j]) / (window * drv.dt) > settings.breakaway_velocity_rad_s
                ):
                    break
            else:
                found.append((q_start, math.nan))
                continue
            # the velocity is the mean over the window: it crossed the threshold mid-window
            found.append((q_start, log[max(0, len(log) - 1 - window // 2)] - gravity))
    return found


def _gravity_sweep(drv: _Driver, sweeps, settings: FrictionIdSettings):
    poses, joints, torques = [], [], []
    amplitude = math.radians(settings.crawl_deg)
    speed = settings.crawl_rad_s
    for q2 in settings.gravity_q2_deg:
        for q3 in settings.gravity_q3_deg:
            pose = np.deg2rad([0.0, q2, q3, 0.0, 0.0, 0.0])
            drv.move(pose)
            for j in (1, 2):
                start = pose.copy()
                start[j] -= amplitude
                drv.move(start, settle_s=0.2)
                # where the arm really is: the PD holds every joint a little off its reference
                measured = drv.arm.read_encoders().copy()
                means, angles = [], []
                for a, b in ((start[j], pose[j] + amplitude), (pose[j] + amplitude, start[j])):
                    rows, duration = drv.ramp(j, a, b, speed)
                    stretches = _stretches(rows, duration, 4, speed)
                    means.append(
                        np.mean(
                            [tau - float(sweeps[j].friction_Nm(qd)) for _, qd, tau in stretches]
                        )
                    )
                    angles.append(np.mean([q for q, _, _ in stretches]))
                measured[j] = np.mean(angles)
                poses.append(measured)
                joints.append(j)
                torques.append(0.5 * (means[0] + means[1]))  # each direction weighs the same
    return np.array(poses), np.array(joints), np.array(torques)


def identify(
    arm,
    model: Puma560,
    settings: FrictionIdSettings | None = None,
    gravity: bool = True,
    joints=range(6),
    progress=None,
    stop_request=None,
) -> IdentifiedFriction:
    """Run the identification on ``arm`` (any ArmInterface) with ``model`` (the controller's:
    its motor constants turn currents into torques, its gravity is the fit's prior).
    ``progress(done, total)`` counts the steps (one per joint, one for the gravity sweep);
    ``stop_request``: Interrupted at the next cycle once a stop is asked for."""
    settings = settings or FrictionIdSettings()
    drv = _Driver(arm, model, settings.pd_wn_rad_s, stop_request)
    joints = list(joints)
    total = len(joints) + (1 if gravity else 0)
    sweeps: list[SweepFit | None] = [None] * 6
    breakaway: list[BreakawayFit | None] = [None] * 6
    points: list = [None] * 6
    ramps: list = [None] * 6
    for k, j in enumerate(joints):
        sweep, points[j] = _sweep_joint(drv, j, settings)
        sweeps[j] = sweep
        ramps[j] = _breakaway_ramps(drv, j, sweep, settings)
        breakaway[j] = fit_breakaway([b for _, b in ramps[j]])
        drv.move(np.deg2rad(_READY_DEG))
        if progress is not None:
            progress(k + 1, total)
    result = IdentifiedFriction(sweeps, breakaway, points, ramps)
    if gravity:
        result.gravity_poses, result.gravity_joint, result.gravity_Nm = _gravity_sweep(
            drv, sweeps, settings
        )
        if progress is not None:
            progress(total, total)
    result.simulated_s = drv.cycles * drv.dt
    return result


def identified_parameters(
    prior: Puma560, found: IdentifiedFriction, name: str = "identified", fit_gravity: bool = True
) -> tuple[Puma560Parameters, dict]:
    """The prior's parameter set with the identified friction on every identified joint and,
    if a gravity sweep ran and ``fit_gravity``, the links' centres of mass refitted (masses and
    inertias kept). Each measured joint's ``gravity_error_Nm`` is the largest gap between the
    set's gravity and the sweep's gravity readings (the stiction compensation's band). Returns
    the set and the gravity fit's RMS residuals before and after (N m)."""
    p = prior.parameters
    drives = list(p.drives)
    for j, (sweep, brk) in enumerate(zip(found.sweeps, found.breakaway)):
        if sweep is None:
            continue
        G = abs(drives[j].gear_ratio)
        drives[j] = dataclasses.replace(
            drives[j],
            viscous_Nm_s_per_rad=max(sweep.viscous_Nm_s_per_rad, 0.0) / G**2,
            coulomb_Nm=np.array(
                [max(sweep.coulomb_positive_Nm, 0.0), min(sweep.coulomb_negative_Nm, 0.0)]
            )
            / G,
            static_Nm=np.array(
                [
                    max(brk.static_positive_Nm, sweep.coulomb_positive_Nm),
                    min(brk.static_negative_Nm, sweep.coulomb_negative_Nm),
                ]
            )
            / G,
        )
    links = list(p.links)
    residuals = {}
    if len(found.gravity_Nm) and fit_gravity:
        bodies = (2, 3)  # joints 2-3 are measured: links 2 and 3 take the correction
        moments, before, after = fit_first_moments(
            prior.dynamics.model, found.gravity_poses, found.gravity_joint, found.gravity_Nm, bodies
        )
        residuals = {"gravity_rms_before_Nm": before, "gravity_rms_after_Nm": after}
        for body, mc in zip(bodies, moments):
            links[body - 1] = _link_with_first_moment(prior, body, mc)
    params = dataclasses.replace(
        p,
        name=name,
        drives=tuple(drives),
        links=tuple(links),
        description=f"{p.name} with friction identified on the "
        "simulated arm (forcer run friction-id)",
        source="<identified>",
    )
    if len(found.gravity_Nm):
        model = Puma560(params, prior.payload)
        gap = np.abs(
            [
                tau - model.gravity(q)[j]
                for q, j, tau in zip(found.gravity_poses, found.gravity_joint, found.gravity_Nm)
            ]
        )
        for j in np.unique(found.gravity_joint):
            drives[j] = dataclasses.replace(
                drives[j], gravity_error_Nm=float(gap[found.gravity_joint == j].max())
            )
        params = dataclasses.replace(params, drives=tuple(drives))
    return params, residuals


def _link_with_first_moment(prior: Puma560, body: int, mc_joint: np.ndarray):
    """Link ``body`` (1-based) with its centre of mass moved so that the body's first moment
    in its Pinocchio joint frame is ``mc_joint`` (the payload, which Pinocchio merges into
    body 6, stays where it is; the link takes the change)."""
    from forcer.spatial import dh_fixed_part

    p = prior.parameters
    i = body - 1
    link = p.links[i]
    X = dh_fixed_part(p.d_m[i], p.a_m[i], p.alpha_rad[i])  # joint frame <- link frame
    model_mc = prior.dynamics.model.inertias[body].mass * prior.dynamics.model.inertias[body].lever
    link_mc_joint = link.mass_kg * (X[:3, :3] @ link.com_m + X[:3, 3])
    new_link_mc_joint = link_mc_joint + (np.asarray(mc_joint) - model_mc)
    com_joint = new_link_mc_joint / link.mass_kg
    com_link = X[:3, :3].T @ (com_joint - X[:3, 3])
    com_link.setflags(write=False)
    return dataclasses.replace(link, com_m=com_link)


def write_parameters(params: Puma560Parameters, path: Path, header: str = "") -> Path:
    """Write a parameter set as TOML (loadable by ``load_parameters``)."""
    path = Path(path)
    path.write_text(parameters_toml(params, header))
    return path


# -- the experiments ----------------------------------------------------------------------------
PLANT_SET, CONTROLLER_SET = "corke-1994", "thesis"
_NAMES = ("Tc+", "Tc-", "B", "Ts+", "Ts-")


def _compare(found: IdentifiedFriction, configured) -> list:
    """Per joint and quantity: (joint, name, identified, uncertainty, configured, relative)."""
    rows = []
    for j in range(6):
        s, b = found.sweeps[j], found.breakaway[j]
        se = s.standard_errors
        values = (
            (s.coulomb_positive_Nm, se["coulomb_positive_Nm"], configured.coulomb_positive_Nm[j]),
            (s.coulomb_negative_Nm, se["coulomb_negative_Nm"], configured.coulomb_negative_Nm[j]),
            (
                s.viscous_Nm_s_per_rad,
                se["viscous_Nm_s_per_rad"],
                configured.viscous_Nm_s_per_rad[j],
            ),
            (b.static_positive_Nm, b.static_positive_sd_Nm, configured.static_positive_Nm[j]),
            (b.static_negative_Nm, b.static_negative_sd_Nm, configured.static_negative_Nm[j]),
        )
        for name, (value, spread, truth) in zip(_NAMES, values):
            rows.append((j + 1, name, value, spread, truth, value / truth - 1.0))
    return rows


def run_identification(out: Path, progress=None, stop_request=None):
    """Identify on the corke-1994 stiction plant with the thesis controller set; write
    ``identified.toml`` (friction and gravity) and ``identified-friction.toml`` (friction
    only) into ``out``. Returns (found, residuals, wall seconds); Interrupted once
    ``stop_request`` asks for a stop."""
    import time

    from forcer.hardware.sim.arm import SimulatedArm

    start = time.perf_counter()
    prior = Puma560.from_preset(CONTROLLER_SET)
    arm = SimulatedArm.build(
        plant_set=PLANT_SET,
        payload="thesis",
        friction="stiction",
        q0=np.deg2rad(_READY_DEG),
        with_sensor=False,
    )  # encoders only
    found = identify(arm, prior, progress=progress, stop_request=stop_request)
    out.mkdir(parents=True, exist_ok=True)
    params, residuals = identified_parameters(prior, found)
    write_parameters(
        params,
        out / "identified.toml",
        "Written by forcer run friction-id: the thesis set with the friction and the\n"
        "links 2-3 centres of mass identified on the corke-1994 stiction plant.",
    )
    friction_only, _ = identified_parameters(
        prior, found, name="identified-friction", fit_gravity=False
    )
    write_parameters(
        friction_only,
        out / "identified-friction.toml",
        "Written by forcer run friction-id: the thesis set with the friction\n"
        "identified on the corke-1994 stiction plant (gravity: the thesis's).",
    )
    return found, residuals, time.perf_counter() - start


def friction_id(out: Path, overrides, progress=None) -> dict:
    """``forcer run friction-id``: identify, compare with the plant's parameter set, write the
    parameter files, the tables and the torque-velocity figure."""
    from forcer.coordinator.safety import StopRequest
    from forcer.coordinator.sequence import Stop
    from forcer.errors import Interrupted
    from forcer.model.friction import FrictionModel
    from forcer.model.parameters import load_parameters, preset_path
    from forcer.organizer.runner import handle_signals, write_experiment
    from forcer.organizer.tables import Table

    stop_request = StopRequest()  # Ctrl-C / SIGTERM: stop at the next cycle
    try:
        with handle_signals(stop_request):
            found, residuals, wall = run_identification(out, progress, stop_request)
    except Interrupted as exc:
        return write_experiment(
            out, {"name": "friction-id"}, [], stop=Stop("interrupted", str(exc), exc.signal)
        )
    configured = FrictionModel.from_parameters(load_parameters(preset_path(PLANT_SET)))
    rows = _compare(found, configured)
    table = Table(
        "Identified friction (joint side; +- the fit's standard error, breakaway: "
        "sd over 3 ramps) against the plant's parameter set (corke-1994)",
        ["joint", "quantity", "identified", "+-", "configured", "difference"],
    )
    for j, name, value, spread, truth, rel in rows:
        table.add(
            j, name, round(value, 4), round(spread, 4), round(truth, 4), f"{100 * rel:+.1f} %"
        )
    table.notes.append(
        "units: N m (Tc, Ts), N m s/rad (B). Stribeck velocity: not identified. "
        "The plant has a Stribeck curve (MuJoCo's LuGre element, vs = 0.01 rad/s "
        "at every joint), but the slowest sweep, 0.05 rad/s, is 5 vs, where the "
        "curve is down to exp(-25) of its height; the identified sets keep the "
        "prior's 0.01 rad/s"
    )
    gravity = Table(
        "Gravity fit (quasi-static pose sweep, joints 2-3)",
        [
            "poses x joints",
            "RMS before (thesis model)",
            "RMS after",
            "largest gap j2 / j3, thesis model",
            "largest gap j2 / j3, fitted",
        ],
    )
    gaps = [
        Puma560.from_file(out / name).gravity_error_Nm[1:3]
        for name in ("identified-friction.toml", "identified.toml")
    ]
    gravity.add(
        len(found.gravity_Nm),
        round(residuals["gravity_rms_before_Nm"], 3),
        round(residuals["gravity_rms_after_Nm"], 3),
        *(f"{a:.2f} / {b:.2f}" for a, b in gaps),
    )
    gravity.notes.append(
        "units: N m. The largest gap is each file's gravity_error_Nm: the "
        "stiction compensation pushes a joint at rest only on a demand beyond it"
    )
    worst = max(abs(r[5]) for r in rows)
    summary = {
        "name": "friction-id",
        "simulated_s": found.simulated_s,
        "wall_s": wall,
        "largest_relative_difference": worst,
        "identified": [
            dict(
                zip(("joint", "quantity", "identified", "uncertainty", "configured", "relative"), r)
            )
            for r in rows
        ],
        **residuals,
        "parameter_file": str(out / "identified.toml"),
    }
    torque_velocity_figure(found, out / "friction_id.png")
    return write_experiment(out, summary, [table, gravity])


def friction_id_verdict(run, others):
    from forcer.organizer.registry import NOT, REPRODUCED, Verdict

    worst = run.summary["largest_relative_difference"]
    return Verdict(
        REPRODUCED if worst < 0.10 else NOT,
        f"every identified Coulomb, viscous and breakaway level within "
        f"{100 * worst:.1f} % of the plant's configured value (target 10 %)",
    )


def friction_id_headline(run, others) -> str:
    return f"within {100 * run.summary['largest_relative_difference']:.1f} % of the plant's values"


def torque_velocity_figure(found: IdentifiedFriction, path: Path) -> Path:
    """Torque less the fitted gravity against velocity, per joint, with the fit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for j, ax in enumerate(axes.ravel()):
        q, qd, tau = found.points[j]
        fit = found.sweeps[j]
        ax.plot(qd, tau - fit.gravity_Nm(q), ".", ms=3, label="sweep stretches")
        v = np.linspace(qd.min(), qd.max(), 400)
        ax.plot(v, fit.friction_Nm(v), "-", lw=1, label="fit: Coulomb + viscous")
        b = found.breakaway[j]
        ax.plot([0, 0], [b.static_negative_Nm, b.static_positive_Nm], "rx", label="breakaway")
        ax.set_title(f"joint {j + 1}")
        ax.set_xlabel("q_d (rad/s)")
        ax.set_ylabel("tau - gravity (N m)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def tracking_series(config, history, min_pause_s: float = 0.04):
    """Over the impedance phase: time (s from its start), tracking error x0 - x (m, (x, z),
    controller kinematics) and the stick-slip pauses as a boolean per row: intervals of at
    least ``min_pause_s`` where the encoders of joints 2 and 3 both stand still while x0
    moves."""
    from forcer.organizer.results import impedance_rows

    rows = impedance_rows(history)
    dt = config.clock().servo_period_s
    x0 = history.array("x0", rows)
    e = x0 - history.array("x_2dof", rows)
    q = history.array("q", rows)[:, 1:3]
    still = np.append(
        np.all(np.diff(q, axis=0) == 0, axis=1) & np.any(np.diff(x0, axis=0) != 0, axis=1), False
    )
    paused = np.zeros(len(still), bool)
    start = None
    for i, s in enumerate(still):
        if s and start is None:
            start = i
        elif not s and start is not None:
            if (i - start) * dt >= min_pause_s:
                paused[start:i] = True
            start = None
    return np.arange(len(e)) * dt, e, paused


def tracking_and_pauses(config, history, min_pause_s: float = 0.04) -> dict:
    """Tracking error (x0 - x, controller kinematics) over the impedance phase: largest and
    final (mean over the last second) per axis; the count and total time of the stick-slip
    pauses (:func:`tracking_series`)."""
    t, e, paused = tracking_series(config, history, min_pause_s)
    dt = config.clock().servo_period_s
    last = max(1, int(round(1.0 / dt)))
    starts = int(np.sum(paused[1:] & ~paused[:-1]) + (paused[0] if len(paused) else 0))
    return {
        "x_max_mm": 1000 * float(np.abs(e[:, 0]).max()),
        "z_max_mm": 1000 * float(np.abs(e[:, 1]).max()),
        "x_final_mm": 1000 * float(np.abs(e[-last:, 0].mean())),
        "z_final_mm": 1000 * float(np.abs(e[-last:, 1].mean())),
        "pauses": starts,
        "pause_s": float(paused.sum() * dt),
    }


COMPENSATION_CASES = {
    "before (no compensation)": (),
    "plant friction off": ("plant.friction=none",),
    "identified friction": (
        "controller.friction_compensation=stiction",
        "controller.parameter_set={dir}/identified-friction.toml",
    ),
    "identified friction + gravity": (
        "controller.friction_compensation=stiction",
        "controller.parameter_set={dir}/identified.toml",
    ),
    # the thesis model as it is: the observer estimates what it leaves out, friction and all
    "friction observer (thesis model)": ("controller.friction_compensation=observer",),
}
COMPENSATION_SCENARIOS = ("stationary", "linear", "circular")


def compensation_case(scenario: str, case: str, folder: Path):
    """The run config of one case of the friction-compensation experiment (``folder``: where
    the identification wrote its parameter files)."""
    from forcer.organizer.scenario import load_run_config

    folder = Path(folder).resolve()
    return load_run_config(scenario, [i.format(dir=folder) for i in COMPENSATION_CASES[case]])


IDENTIFICATION_KEY = "identification"


def identification_folder(overrides) -> Path | None:
    """The ``identification=DIR`` override of friction-compensation: a friction-id run folder
    whose identified parameter files it uses instead of identifying again (None: not given).
    ConfigError for any other override, or a folder without those files."""
    folder = None
    for item in overrides:
        key, sep, value = item.partition("=")
        if key.strip() != IDENTIFICATION_KEY or not sep or not value.strip():
            raise ConfigError(
                f"--set {item!r}: friction-compensation takes only "
                f"{IDENTIFICATION_KEY}=DIR (a 'forcer run friction-id' folder)"
            )
        folder = Path(value.strip().strip("'\""))
    if folder is not None:
        missing = [
            n
            for n in ("identified.toml", "identified-friction.toml", "summary.json")
            if not (folder / n).is_file()
        ]
        if missing:
            raise ConfigError(
                f"--set {IDENTIFICATION_KEY}={folder}: not a friction-id run "
                f"folder (no {', '.join(missing)}); run 'forcer run friction-id "
                f"--out {folder}' first"
            )
    return folder


def friction_compensation(out: Path, overrides, progress=None) -> dict:
    """``forcer run friction-compensation``: identify (or take the identification of a
    friction-id run, ``--set identification=DIR``), then run the stationary, linear and
    circular tests without compensation, with plant friction off, and with the identified
    friction (stiction included) and gravity; the before/after table and figure."""
    import json

    from forcer.coordinator.safety import StopRequest
    from forcer.coordinator.sequence import Stop
    from forcer.errors import Interrupted
    from forcer.organizer.runner import handle_signals, run, write_experiment
    from forcer.organizer.tables import Table

    source = identification_folder(overrides)
    if source is None:
        stop_request = StopRequest()  # Ctrl-C / SIGTERM: stop at the next cycle
        try:
            with handle_signals(stop_request):
                found, residuals, wall = run_identification(
                    out / "identification", None, stop_request
                )
        except Interrupted as exc:
            return write_experiment(
                out,
                {"name": "friction-compensation"},
                [],
                stop=Stop("interrupted", str(exc), exc.signal),
            )
        identified = out / "identification"
    else:
        found_summary = json.loads((source / "summary.json").read_text())
        residuals = {k: found_summary[k] for k in ("gravity_rms_before_Nm", "gravity_rms_after_Nm")}
        wall, identified = 0.0, source
    table = Table(
        "Tracking error and stick-slip pauses before and after friction compensation: "
        "the identified friction model, the friction observer (corke-1994 stiction "
        "plant, thesis controller)",
        [
            "scenario",
            "case",
            "X max (mm)",
            "Z max (mm)",
            "X final (mm)",
            "Z final (mm)",
            "pauses",
            "paused (s)",
            "stopped",
        ],
    )
    results: dict[str, dict] = {}
    series: dict = {}
    total = len(COMPENSATION_SCENARIOS) * len(COMPENSATION_CASES)
    done = 0
    for scenario in COMPENSATION_SCENARIOS:
        for case in COMPENSATION_CASES:
            config = compensation_case(scenario, case, identified)
            result = run(config, None)
            if result.stop is not None and result.stop.kind == "interrupted":
                return write_experiment(
                    out,
                    {"name": "friction-compensation", "cases": results},
                    [table],
                    stop=result.stop,
                )
            m = tracking_and_pauses(config, result.history)
            m["stopped"] = result.stop_reason
            results[f"{scenario}: {case}"] = m
            series[scenario, case] = tracking_series(config, result.history)
            table.add(
                scenario,
                case,
                round(m["x_max_mm"], 1),
                round(m["z_max_mm"], 1),
                round(m["x_final_mm"], 1),
                round(m["z_final_mm"], 1),
                m["pauses"],
                round(m["pause_s"], 2),
                m["stopped"] or "no",
            )
            done += 1
            if progress is not None:
                progress(done, total)
    table.notes.append(
        "final: |mean x0 - x| over the last second; a pause: joints 2 and 3 "
        "both still for at least 40 ms while the set point moves"
    )
    off = results["stationary: plant friction off"]["x_final_mm"]
    comp = results["stationary: identified friction"]["x_final_mm"]
    table.notes.append(
        f"stationary final X: {comp:.2f} mm with identified friction against "
        f"{off:.2f} mm with plant friction off ({comp - off:+.2f} mm; target "
        "within 1 mm)"
    )
    summary = {
        "name": "friction-compensation",
        "cases": results,
        "identification_wall_s": wall,
        "identification": str(identified),
        **residuals,
    }
    compensation_figure(series, results, out / "friction_compensation.png")
    return write_experiment(out, summary, [table])


def compensation_figure(series: dict, results: dict, path: Path) -> Path:
    """Per scenario, the tracking error |x0 - x| against time for every case, the stick-slip
    pauses of each case marked on its curve, their count and total time in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(COMPENSATION_SCENARIOS), 1, figsize=(11, 9))
    for ax, scenario in zip(axes, COMPENSATION_SCENARIOS):
        for case in COMPENSATION_CASES:
            t, e, paused = series[scenario, case]
            error_mm = 1000 * np.hypot(e[:, 0], e[:, 1])
            m = results[f"{scenario}: {case}"]
            (line,) = ax.plot(
                t, error_mm, lw=1, label=f"{case}: {m['pauses']} pauses, {m['pause_s']:.2f} s"
            )
            ax.plot(t[paused], error_mm[paused], ".", ms=2, color=line.get_color())
        ax.set_title(f"{scenario}: tracking error (dots: stick-slip pauses)", fontsize=10)
        ax.set_ylabel("|x0 - x| (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time in impedance control (s)")
    fig.suptitle(
        "friction-compensation: before and after friction compensation (corke-1994 stiction plant)",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def friction_compensation_headline(run, others) -> str:
    c = run.summary["cases"]
    return (
        f"stationary final X error {c['stationary: identified friction']['x_final_mm']:.1f} "
        f"mm, {c['stationary: plant friction off']['x_final_mm']:.1f} mm without friction"
    )


def friction_compensation_verdict(run, others):
    from forcer.organizer.registry import NOT, PARTLY, REPRODUCED, Verdict

    c = run.summary["cases"]
    off = c["stationary: plant friction off"]["x_final_mm"]
    comp = c["stationary: identified friction"]["x_final_mm"]
    full = c["stationary: identified friction + gravity"]["x_final_mm"]
    linear = [c[f"linear: identified friction{g}"] for g in ("", " + gravity")]
    checks = [
        abs(comp - off) <= 1.0,
        full < 3.0,
        all(m["x_max_mm"] < 27 and m["z_max_mm"] < 68 for m in linear),
    ]
    status = REPRODUCED if all(checks) else PARTLY if any(checks) else NOT
    return Verdict(
        status,
        f"stationary final X error {comp:.1f} mm with identified friction "
        f"(friction off {off:.1f} mm; target within 1 mm), {full:.1f} mm "
        "with identified gravity too (target 3 mm); linear largest "
        + ", ".join(f"{m['x_max_mm']:.1f} / {m['z_max_mm']:.1f}" for m in linear)
        + " mm (X / Z; without / with identified gravity; thesis 27 / 68)"
        + "; the friction observer on the thesis model: stationary final "
        f"{c['stationary: friction observer (thesis model)']['x_final_mm']:.1f}"
        " mm, linear largest "
        f"{c['linear: friction observer (thesis model)']['x_max_mm']:.1f} / "
        f"{c['linear: friction observer (thesis model)']['z_max_mm']:.1f} mm",
    )
