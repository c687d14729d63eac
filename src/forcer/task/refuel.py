"""The refuelling task on the UARRSI mock-up (thesis sections 1.5, 4.3 and Appendix B) as a
phase state machine above the coordinator:

    APPROACH -> CONTACT -> SLIDE -> INSERT -> PUSH -> LATCH -> DISCONNECT -> RETRACT

Each phase makes set points for the tool tip (world x, y, z), drives the coordinator in short
chunks of servo cycles (``ServoProcessor.run_impedance`` with a two-point interpolator of
(x, z) per chunk, the servo's state kept between chunks) and checks its guards after every
chunk. Under the 2-DOF law the set point's y is not commanded (joint 1 is held stiff: the
arm's plane); under the six-DOF law y and the tool's orientation are the held pose
(``hold_pose_W``), which the task moves: y with the set point, the orientation by the trim at
the approach point and by the alignment in the bore. Guards read only what a real arm knows: the tool tip from the encoders and the
interface force F_int from the wrist sensor. Every phase has a timeout; a failed guard or a
timeout aborts safely: relax to zero force where the tool is, pull out along the port axis if
the nozzle is in the port, lift off the slipway along its normal and retreat along the
approach. The timeline of phases and the reason of any abort are recorded.

Forces are set through the virtual trajectory: with Hogan's law the steady interface force is
K (x0 - x), so a force F along a unit vector n is asked for by putting x0 at x + K^-1 F n.
Directions (port axis u, across the bore ``down``, across the slipway ``side``, up the ramp,
the ramp's normal) come from the port pose estimate, not from the scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from forcer.control.impedance6 import rotation_matrix
from forcer.control.trajectory import Interpolator, SetPointTable
from forcer.errors import ForcerError, ModelInputError
from forcer.sensing.pipeline import rotate_to_world, shift_to_tool_tip
from forcer.task.port import PortEstimate
from forcer.task.settings import RefuelSettings, load_settings

__all__ = ["PHASES", "RefuelResult", "RefuelTask"]

PHASES = ("APPROACH", "CONTACT", "SLIDE", "INSERT", "PUSH", "LATCH", "DISCONNECT", "RETRACT")


@dataclass
class RefuelResult:
    """What the task did: the phase timeline (each phase's start, end and outcome), whether
    it ran every phase, the abort (phase and reason) if one happened, and what the guards
    measured at the key moments (depths along the estimated axis, forces)."""

    timeline: list = field(default_factory=list)
    completed: bool = False
    abort: dict | None = None
    events: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"timeline": self.timeline, "completed": self.completed, "abort": self.abort,
                "events": self.events}


def _depth_gained(samples: list, t: float, depth: float, window_s: float) -> float | None:
    """Append (t, depth) to ``samples`` (kept to the last two windows, in place) and return
    the depth gained since the newest sample at least ``window_s`` old; None until there is
    one."""
    samples.append((t, depth))
    old = [d for s, d in samples if s <= t - window_s]
    if not old:
        return None
    samples[:] = [(s, d) for s, d in samples if s > t - 2 * window_s]
    return depth - old[-1]


class _Abort(Exception):
    """A guard failed or a phase timed out (internal to the state machine)."""


class _AcrossSearch:
    """The six-DOF law's search across the port axis at the mouth: the touch points of the
    present try (across the axis, from the tip), and per search direction (the estimate's
    ``side``, across the slipway, then its ``down``) the step, halved when the move turns
    back along it and doubled, up to the first step, when it goes on the same way (a wrong
    first move or an early halving costs a try, not the search). Along ``down`` the estimate
    moves at most ``height_range_m`` in all: the slide has put the nozzle on the ramp, which
    fixes its height at the mouth."""

    def __init__(self, step_m: float, height_range_m: float, off_axis_m: float) -> None:
        self.shift = np.zeros(3)           # the estimate's move so far (m, world)
        self.centred = False               # the estimate moved onto the tip past the mouth
        self._touches: list = []
        self._first = step_m
        self._step = [step_m, step_m]      # side, down
        self._last = [0.0, 0.0]            # the last move's sign along each
        self._down_m = 0.0                 # the search's moves along down so far
        self._height_range_m = height_range_m
        self._off_axis_m = off_axis_m

    def touched(self, point_W_m) -> None:
        if point_W_m is not None:
            self._touches.append(point_W_m)

    def next_move(self, side, down) -> np.ndarray | None:
        """The estimate's next move, away from the mean touch point of this try: along
        ``side`` where the touch is 2 mm or more off the axis that way (the port off across
        the slipway: the face rests on the rim beside the bore), else along ``down`` (a face
        low or high on the bore, or tilted to it by the elevation error: its edge on the
        rim) while the height range allows, else along ``side`` by the touch's side however
        small; None when the touches average to the axis."""
        mean = np.mean(self._touches, axis=0) if self._touches else np.zeros(3)
        self._touches = []
        along = [float(mean @ side), float(mean @ down)]
        moves = [self._move(k, along[k]) for k in (0, 1)]
        if abs(along[0]) >= self._off_axis_m:
            k = 0
        elif abs(along[1]) >= self._off_axis_m and \
                abs(self._down_m + moves[1]) <= self._height_range_m + 1e-12:
            k = 1
        elif along[0] != 0.0:
            k = 0
        else:
            return None
        self._step[k], self._last[k] = abs(moves[k]), math.copysign(1.0, moves[k])
        if k == 1:
            self._down_m += moves[1]
        return moves[k] * np.asarray((side, down)[k], dtype=float)

    def _move(self, k: int, touch_m: float) -> float:
        """The signed move along direction ``k`` away from a touch ``touch_m`` along it."""
        away, step = -math.copysign(1.0, touch_m), self._step[k]
        if self._last[k]:
            step = step / 2 if away != self._last[k] else min(2 * step, self._first)
        return away * step


class RefuelTask:
    """Runs the refuelling phases on a Servo processor (any object with ``run_impedance``,
    ``tool_xz``, ``F_int``, ``tick``, ``model``, ``hw.read_encoders`` and
    ``config.clock``/``config.gains`` and ``move_to`` (the abort's joint-PD back-out), plus
    ``config.six_dof`` under the six-DOF law).

    Args:
        servo: the coordinator's Servo processor, at the start pose, impedance law ready.
        port: the port pose estimate.
        settings: the task's settings (default: the settings file's).
        nozzle_radius_m: the nozzle head's radius (its lowest rim point slides on the ramp).
        start_W_m: where RETRACT ends (default: where the tip is at the start).
        q_hold_rad: the start pose: the set points of the PD joints (1, 4, 5, 6) under the
            2-DOF law; under the six-DOF law the pose whose y and orientation are held first.
        observer: called with the simulated time after every chunk (the organizer records
            the simulation's truth there; the task never reads it).
    """

    def __init__(self, servo, port: PortEstimate, settings: RefuelSettings | None = None, *,
                 nozzle_radius_m: float, start_W_m=None, q_hold_rad=None,
                 observer=None) -> None:
        self.servo, self.port = servo, port
        self.config = settings or load_settings()
        self.nozzle_radius_m = nozzle_radius_m
        self.clock = servo.config.clock
        self.six_dof = getattr(servo.config, "law", None) == "six-dof"
        q_start = servo.hw.read_encoders() if q_hold_rad is None else q_hold_rad
        self.q_hold = np.asarray(q_start, dtype=float).copy()
        # the six-DOF law's held target: y and orientation (x, z come with the set points)
        self.hold_W = servo.model.fkine(self.q_hold) if self.six_dof else None
        if self.six_dof:
            R = servo.model.fkine(self.q_hold)[:3, :3]
            K = servo.config.six_dof.gains.in_world(R)[0][:3, :3]
        else:
            Kx, Kz = np.asarray(servo.config.gains.K, dtype=float)
            K = np.diag([Kx, Kx, Kz])         # y is not commanded under the 2-DOF law
        self.K_inv = np.linalg.inv(K)
        self.observer = observer
        self._read()
        self.x0 = self.x_law.copy()
        self.start = self.x_law.copy() if start_W_m is None else np.asarray(start_W_m, float)
        p, c = port, self.config
        # the approach target: above the ramp, the nozzle's lowest rim point standing off
        self.approach = (p.lip + c.contact_up_ramp_m * p.up_ramp + c.standoff_m * p.ramp_normal
                         - nozzle_radius_m * p.down)
        self.result = RefuelResult()
        self.phase = None
        self._phase_start = 0.0
        self._depths: list = []            # (time, depth) for jam detection
        self._axial: list = []             # the axial force of the last chunks (chatter)
        self._aligned_from = None          # the held orientation before the first alignment
        self._swing = np.zeros(3)          # x0's shift across the axis from the alignment

    # -- measurements ---------------------------------------------------------------------
    def _read(self) -> None:
        # the guards' tip and tool frame: all six encoders through the full kinematics; the
        # set points' reference: the tip as the law sees it (the 2-DOF law: links 2-3 with
        # the wrist at zero, in the arm's plane; the six-DOF law: the full kinematics)
        q = self.servo.hw.read_encoders()
        X = self.servo.model.fkine(q)
        self.x = np.asarray(X[:3, 3], dtype=float)
        self.R_tool = np.asarray(X[:3, :3], dtype=float)
        x_law = np.asarray(self.servo.tool_xz(), dtype=float)
        self.x_law = np.array([x_law[0], self.x[1], x_law[1]])
        F = np.asarray(self.servo.F_int, dtype=float)
        self.F, self.M = F[:3], F[3:]
        self.t = self.clock.time_s(self.servo.tick)

    def depth(self) -> float:
        """Tip depth along the estimated port axis from the mouth (negative: outside)."""
        return float((self.x - self.port.mouth) @ self.port.u)

    def rim(self) -> np.ndarray:
        """The nozzle's lowest rim point (the one that slides on the ramp)."""
        return self.x + self.nozzle_radius_m * self.port.down

    def ramp_s(self) -> float:
        """The rim point's distance up the ramp from the lip."""
        return float((self.rim() - self.port.lip) @ self.port.up_ramp)

    def ramp_h(self) -> float:
        """The rim point's height above the ramp plane."""
        return float((self.rim() - self.port.lip) @ self.port.ramp_normal)

    def normal_force(self) -> float:
        """The force the nozzle presses into the ramp with (N)."""
        return float(-self.F @ self.port.ramp_normal)

    def axial_force(self) -> float:
        """The force the nozzle pushes into the port with, along the axis (N; < 0: tension)."""
        return float(self.F @ self.port.u)

    def sensor_moment(self) -> float:
        """The largest moment component at the sensor centre, in the sensor's axes (the
        frame of the JR3's limits): F_int in the tool's axes, carried from the tip back to
        the sensor (the force pipeline's eq. 3.51 and 3.42-3.46 run backwards)."""
        F_Tt_S = rotate_to_world(np.concatenate([self.F, self.M]), self.R_tool.T)
        F_So_S = shift_to_tool_tip(F_Tt_S, -self.servo.model.payload.sensor_to_tip_m)
        return float(np.abs(F_So_S[3:]).max())

    def force_offset(self, force_N: float, direction) -> np.ndarray:
        """x0 - x that asks for ``force_N`` along ``direction`` under K(x0 - x)."""
        return self.K_inv @ (force_N * np.asarray(direction, float))

    # -- driving the coordinator ----------------------------------------------------------
    def _drive(self, x0_end) -> None:
        """One chunk: x0 (x, z) ramps from the last set point to ``x0_end``; under the
        six-DOF law the held pose takes ``x0_end``'s y."""
        n = self.config.chunk_cycles
        x0_end = np.asarray(x0_end, dtype=float)
        table = SetPointTable([self.x0[[0, 2]], x0_end[[0, 2]]])
        if self.six_dof:
            self.hold_W[1, 3] = x0_end[1]
            self.servo.run_impedance(Interpolator(table, max(0, n - 1)), n,
                                     hold_pose_W=self.hold_W)
        else:
            self.servo.run_impedance(Interpolator(table, max(0, n - 1)), n, self.q_hold)
        self.x0 = x0_end
        self._read()
        if self.observer is not None:
            self.observer(self.t)

    def _step_towards(self, target, speed_m_s: float) -> np.ndarray:
        """The next set point on the straight line from x0 to ``target`` at ``speed_m_s``."""
        step = speed_m_s * self.config.chunk_cycles * self.clock.servo_period_s
        gap = np.asarray(target, float) - self.x0
        dist = float(np.linalg.norm(gap))
        return np.asarray(target, float).copy() if dist <= step else self.x0 + gap * step / dist

    def _arrived(self, target, tolerance_m: float) -> bool:
        """x0 is at ``target`` and the tip within ``tolerance_m`` of it (under the 2-DOF law,
        in the arm's plane: y is not commanded)."""
        gap = self.x - np.asarray(target, float)
        if not self.six_dof:
            gap = gap[[0, 2]]
        return bool(np.allclose(self.x0, target) and np.linalg.norm(gap) < tolerance_m)

    def _check_limits(self) -> None:
        c = self.config
        force = float(np.linalg.norm(self.F))
        if force > c.force_limit_N:
            raise _Abort(f"interface force {force:.1f} N over the task limit {c.force_limit_N:g} N")
        moment = self.sensor_moment()
        if moment > c.moment_limit_Nm:
            raise _Abort(f"moment at the sensor {moment:.2f} N m over the task limit "
                         f"{c.moment_limit_Nm:g} N m")

    def _enter(self, phase: str) -> None:
        self.phase = phase
        self._phase_start = self.t
        self._depths = []
        self._axial = []
        self.result.timeline.append({"phase": phase, "start_s": self.t, "end_s": None,
                                     "outcome": None})

    def _leave(self, outcome: str) -> None:
        entry = self.result.timeline[-1]
        entry["end_s"], entry["outcome"] = self.t, outcome

    def _elapsed(self) -> float:
        return self.t - self._phase_start

    def _timed_out(self, detail: str = "") -> None:
        limit = self.config.timeouts_s[self.phase]
        if self._elapsed() > limit:
            raise _Abort(f"{self.phase} timed out after {limit:g} s"
                         + (f": {detail}" if detail else ""))

    def _pressing(self, at_cap: bool) -> bool:
        """Whether a lack of progress now counts towards a jam. Under the six-DOF law only
        with x0 at its force cap: the law meets a wedge by turning the nozzle
        (:meth:`_align`), which needs the force. Under the 2-DOF law (which cannot turn it)
        always: pushing harder into a wedge only makes it chatter."""
        return at_cap if self.six_dof else True

    def _jammed(self, pressing: bool) -> bool:
        """Less than ``jam_progress_m`` of depth gained over the last ``jam_window_s`` while
        ``pressing`` (x0 at its force cap: the force asked for is being applied); the window
        starts again whenever the set point is still building the force."""
        c = self.config
        if not pressing:
            self._depths = []
            return False
        gained = _depth_gained(self._depths, self.t, self.depth(), c.jam_window_s)
        return gained is not None and gained < c.jam_progress_m

    # -- the phases ---------------------------------------------------------------------
    def run(self) -> RefuelResult:
        """Run every phase; a failed guard or timeout aborts safely. A safety stop of the
        coordinator (a ForcerError) is recorded as the abort and re-raised."""
        try:
            for phase in PHASES:
                self._enter(phase)
                getattr(self, "_" + phase.lower())()
                self._leave("done")
            self.result.completed = True
        except _Abort as exc:
            self._abort(str(exc))
        except ForcerError as exc:
            self._leave("stopped")
            self.result.abort = {"phase": self.phase, "reason": f"{type(exc).__name__}: {exc}",
                                 "time_s": self.t, "safe_retreat": False}
            raise
        return self.result

    def _approach(self) -> None:
        c = self.config
        while True:
            self._timed_out()
            self._drive(self._step_towards(self.approach, c.free_speed_m_s))
            if np.linalg.norm(self.F) > c.approach_force_limit_N:
                raise _Abort(f"unexpected contact in free space ({np.linalg.norm(self.F):.1f} N)")
            if self._arrived(self.approach, c.approach_tolerance_m):
                self._trim_orientation()
                return

    def _turn_hold(self, w_W) -> None:
        """Turn the six-DOF law's held orientation by the rotation vector ``w_W`` (world)."""
        self.hold_W[:3, :3] = rotation_matrix(w_W) @ self.hold_W[:3, :3]

    def _trim_orientation(self) -> None:
        """Six-DOF law only: in free space at the approach point, bring the measured tool axis
        onto the estimated port axis. The law's orientation is soft (K_rot), so the model's
        errors (gravity, through the tool's lever) leave it drooping by degrees; the task
        turns the held orientation by the rotation that takes the measured axis onto the
        estimate's, ``trim_rounds`` times, the arm settling ``trim_settle_s`` between. Recorded in
        the events."""
        if not self.six_dof:
            return
        chunk_s = self.config.chunk_cycles * self.clock.servo_period_s
        first = error = None
        for _ in range(self.config.trim_rounds):
            for _ in range(max(1, round(self.config.trim_settle_s / chunk_s))):
                self._drive(self.x0)
            axis = self.R_tool[:, 2]
            cross = np.cross(axis, self.port.u)
            error = math.atan2(float(np.linalg.norm(cross)), float(axis @ self.port.u))
            first = error if first is None else first
            if error > 0:
                self._turn_hold(cross / np.linalg.norm(cross) * error)
        self.result.events["orientation_trim"] = {
            "time_s": self.t, "error_before_deg": math.degrees(first),
            "error_at_last_trim_deg": math.degrees(error)}

    def _align(self) -> None:
        """Six-DOF law, nozzle in the bore: turn the held orientation the way the contact
        turns the nozzle about the pivot where it enters the bore (the mouth, ``depth`` back
        along the tool axis a): about -M_perp, M_perp being the moment across the nozzle of
        F_int (the wrench on the environment) about the pivot, M + depth a x F; by gain
        |M_perp| dt per chunk (capped at the rate), never more than ``align_limit_deg`` from
        the orientation held when it first turned. The tip's set point swings with it about
        the pivot (``_swing``, across the axis). A bore off the estimate's axis pushes the
        nozzle onto its axis; the law's soft orientation alone leaves it wedged (the joints'
        friction holds it against K_rot). About the tip alone a contact at the tip's rim
        would not count (its normal force passes through the axis) and its friction would
        turn the nozzle the wrong way."""
        c = self.config
        if not self.six_dof or c.align_gain_rad_per_Nm_s <= 0:
            return
        axis = self.R_tool[:, 2]
        depth = max(0.0, self.depth())
        M = self.M + depth * np.cross(axis, self.F)       # about the pivot at the mouth
        M_perp = M - (M @ axis) * axis
        dt = c.chunk_cycles * self.clock.servo_period_s
        w = -c.align_gain_rad_per_Nm_s * M_perp * dt
        cap = math.radians(c.align_rate_deg_s) * dt
        if np.linalg.norm(w) > cap:
            w *= cap / np.linalg.norm(w)
        if self._aligned_from is None:
            self._aligned_from = self.hold_W[:3, :3].copy()
        R_new = rotation_matrix(w) @ self.hold_W[:3, :3]
        cos = (np.trace(self._aligned_from.T @ R_new) - 1) / 2
        turned = math.degrees(math.acos(min(1.0, max(-1.0, cos))))
        if turned <= c.align_limit_deg:
            self.hold_W[:3, :3] = R_new
            swing = np.cross(w, depth * axis)             # the tip swings about the pivot
            self._swing += swing - (swing @ self.port.u) * self.port.u
            self.result.events["alignment_deg"] = turned

    def _contact(self) -> None:
        """A guarded move along the ramp's inward normal until the normal force reaches its
        set value; a contact more than ``contact_band_m`` from the expected surface is not the
        ramp (a wall's top edge, the platform) and aborts."""
        c, p = self.config, self.port
        start = self.x0.copy()
        limit = c.standoff_m + c.contact_search_m
        while True:
            self._timed_out()
            travelled = float((start - self.x0) @ p.ramp_normal)
            if travelled > limit:
                raise _Abort(f"no slipway within {1000 * limit:.0f} mm of the approach point")
            self._drive(self.x0 - c.contact_speed_m_s * c.chunk_cycles
                        * self.clock.servo_period_s * p.ramp_normal)
            self._check_limits()
            if self.normal_force() >= c.contact_force_N:
                if abs(self.ramp_h()) > c.contact_band_m:
                    raise _Abort(f"contact {1000 * self.ramp_h():.0f} mm off the expected "
                                 "slipway surface (a wall's edge or the platform?)")
                self.result.events["contact"] = {"time_s": self.t, "ramp_s_m": self.ramp_s(),
                                                 "ramp_h_m": self.ramp_h(),
                                                 "normal_force_N": self.normal_force()}
                return

    def _slide(self) -> None:
        """Down the ramp under a set normal force to the port's lower lip, found by touch:
        the rim point dropping below the surface it slid on (it has passed the lip and slides
        down the bore's lower wall, which falls away from the ramp by the axis's elevation
        less the ramp's slope), or the nozzle stopping near the estimated lip (its face on
        the port's rim beside a bore off the estimate across the slipway). Where the lip was
        found corrects the port estimate along the slipway and across the ramp
        (:meth:`_locate_lip`): the depths of INSERT, PUSH and LATCH are measured from it."""
        c, p = self.config, self.port
        surface_h = self.ramp_h()          # the surface under the rim point, while on the ramp
        s_set = self.ramp_s()
        last_s, last_t = self.ramp_s(), self.t
        press = float(self.force_offset(c.slide_force_N, p.ramp_normal) @ p.ramp_normal)
        # six-DOF law: x0 never leads the rim point down the ramp by more than asks for the
        # insert force (a face that met the port's rim beside the bore pressed on it with
        # 20-25 N while the stop was being timed, and the wrist wound up until the sensor
        # saturated); the 2-DOF law needs the lead to push joints 2-3 through friction
        lead = float(self.force_offset(c.insert_force_N, p.up_ramp) @ p.up_ramp)
        dt = c.chunk_cycles * self.clock.servo_period_s
        wall = math.tan(math.radians(p.axis_elevation_deg - p.ramp_deg))
        while True:
            self._timed_out()
            near_lip = self.ramp_s() <= c.lip_zone_m
            speed = c.lip_speed_m_s if near_lip else c.slide_speed_m_s
            s_set = max(s_set - speed * dt, -c.lip_search_m)
            if self.six_dof:
                s_set = max(s_set, self.ramp_s() - lead)
            # the normal force is held by the task too: x0's depth below the surface grows
            # while the measured force is short of the set value (integral action, bounded),
            # which takes out the law's steady errors (gravity model, friction)
            press += dt * (c.slide_force_N - self.normal_force()) * float(
                self.force_offset(1.0, p.ramp_normal) @ p.ramp_normal)
            press = min(max(press, 0.0), c.slide_press_limit_m)
            rim0 = p.lip + s_set * p.up_ramp + (surface_h - press) * p.ramp_normal
            self._drive(rim0 - self.nozzle_radius_m * p.down)
            self._check_limits()
            if not near_lip:
                surface_h = self.ramp_h()
            drop = surface_h - self.ramp_h()
            if near_lip and drop > c.lip_drop_m:
                self._locate_lip(self.ramp_s() + drop / wall, surface_h, "drop")
                return
            if self.ramp_s() < last_s - c.slide_progress_m:
                last_s, last_t = self.ramp_s(), self.t
            elif near_lip and self.t - last_t > c.lip_stop_s:
                self._locate_lip(self.ramp_s(), surface_h, "stop")
                return
            elif self.t - last_t > c.slide_stall_s:
                raise _Abort(f"stalled on the slipway {1000 * self.ramp_s():.0f} mm from the lip")
            if self.ramp_s() < -c.lip_search_m:
                raise _Abort(f"no lip found within {1000 * c.lip_search_m:.0f} mm past the "
                             "estimated one")

    def _locate_lip(self, lip_s_m: float, surface_h_m: float, how: str) -> None:
        """Move the port estimate to the lip found: ``lip_s_m`` up the ramp from the estimated
        lip, the ramp's surface ``surface_h_m`` above the estimated one."""
        p = self.port
        shift = lip_s_m * p.up_ramp + surface_h_m * p.ramp_normal
        self.port = p.shifted(shift)
        self.result.events["lip_found"] = {"time_s": self.t, "how": how,
                                           "shift_W_m": [float(v) for v in shift],
                                           "depth_m": self.depth()}

    def _feed(self, force_N: float, speed_m_s: float, across_m: float = 0.0) -> bool:
        """One chunk along the estimated axis: x0 advances at ``speed_m_s`` but never leads
        the tip by more than asks for ``force_N``; across the axis x0 is on the estimated
        axis shifted by ``across_m`` (towards ``down``), held there by the law's compliance.
        True when x0 is at that cap (the whole force is asked for)."""
        p = self.port
        step = speed_m_s * self.config.chunk_cycles * self.clock.servo_period_s
        along_x0 = float((self.x0 - p.mouth) @ p.u)
        cap = float((self.x_law - p.mouth) @ p.u) + float(self.force_offset(force_N, p.u) @ p.u)
        along = min(along_x0 + step, cap)
        self._drive(p.mouth + along * p.u + across_m * p.down + self._swing)
        return along >= cap

    def _check_chatter(self) -> None:
        """INSERT, at the mouth (less than 5 mm deep): abort when the axial force has jumped
        by more than ``chatter_step_N`` between chunks ``chatter_steps`` times in the last
        10 chunks. Measured: a face pressed on the port's rigid rim can chatter (the axial
        force between 0 and 30-80 N at about 30 Hz): under the six-DOF law Hogan's force
        feedback (Lambda M^-1 - 1) F_int is about 13 along the port axis (Lambda about 35 kg
        there against M = 2.5 kg), and the chatter ended on the coordinator's force-step or
        frozen-encoder stop in 4 of the 8 stops of the 50-trial sweep; the abort backs out
        in joint space, which is stable. Not deeper: a wedged nozzle worked free at the
        poppet jumps so too, and goes in (the elevation table: 3 and 4 deg fell from 10/10
        to 3/10 and 2/10 under the six-DOF law with the guard in PUSH and LATCH)."""
        c = self.config
        self._axial.append(self.axial_force())
        del self._axial[:-(c.chatter_window_chunks + 1)]
        jumps = int(np.sum(np.abs(np.diff(self._axial)) > c.chatter_step_N))
        if jumps >= c.chatter_steps:
            chunk_ms = 1000 * c.chunk_cycles * self.clock.servo_period_s
            raise _Abort(f"the nozzle chatters on the port: the axial force jumped by more "
                         f"than {c.chatter_step_N:g} N between {chunk_ms:g} ms checks {jumps} "
                         f"times in {c.chatter_window_chunks * chunk_ms:g} ms (last {self._axial[-1]:.1f} N)")

    def _insert(self) -> None:
        """Enter the bore under a light axial force. The squared-off port has no lead-in: a
        jam at the mouth (no depth gained over the jam window) starts a search, backing off
        4 mm and trying again with the nozzle shifted across the axis: under the 2-DOF law
        in the order of ``search_offsets_m`` (along ``down``: y is not commanded), under the
        six-DOF law away from where the face touches the rim (:meth:`_search_across`). When
        the search is used up, the task aborts."""
        c = self.config
        offsets = list(c.search_offsets_m)
        offset, tries = 0.0, 0
        search = _AcrossSearch(c.search_step_m, c.search_height_m, c.search_off_axis_m)
        while True:
            self._timed_out()
            speed = (min(c.insert_speed_m_s, c.mouth_speed_m_s)
                     if self.six_dof and self.depth() < c.entered_depth_m else c.insert_speed_m_s)
            pressing = self._pressing(self._feed(c.insert_force_N, speed, offset))
            self._check_limits()
            if self.depth() < c.chatter_depth_m:
                self._check_chatter()
            if self.six_dof and self.depth() > c.entered_depth_m:
                move = self._centre_on_tip()
                if not search.centred:
                    search.shift += move
                    search.centred = True
            if self.depth() > c.align_depth_m:
                self._align()
            if self.depth() >= c.entry_depth_m:
                self.result.events["entered"] = {"time_s": self.t, "depth_m": self.depth(),
                                                 "search_steps": tries,
                                                 "across_offset_m": offset,
                                                 "search_shift_W_m": search.shift.tolist()}
                return
            if self.six_dof and pressing:
                search.touched(self.contact_point())
            if self._jammed(pressing):
                where = (f"depth {1000 * self.depth():.1f} mm, axial force "
                         f"{self.axial_force():.1f} N")
                # back off 4 mm along the axis, then across onto the next try (under the
                # six-DOF law a nozzle moved across while still near the rim struck it
                # with its side: the sensor saturated in one sample)
                p, chunk_s = self.port, c.chunk_cycles * self.clock.servo_period_s
                back = p.mouth + (self.depth() - c.search_back_off_m) * p.u + offset * p.down + self._swing
                last_offset = offset
                if self.six_dof:
                    self._search_across(search, tries, where)
                elif offsets:
                    offset = offsets.pop(0)
                else:
                    raise _Abort(f"jammed at the mouth after {tries} search steps: {where}")
                tries += 1
                across = (self.port.mouth - p.mouth) + (offset - last_offset) * p.down
                for target in (back, back + across):
                    for _ in range(max(1, round(c.search_move_s / chunk_s))):
                        self._drive(self._step_towards(target, c.insert_speed_m_s))
                self._depths = []
                self._axial = []

    def contact_point(self):
        """Where the nozzle's face touches, across the estimated axis u from the tip (m,
        world), or None without a clear touch. An axial push F_a at a point c of the face
        has the moment M = F_a c x u about the tip (F_int's moment), so c = u x M / F_a
        across the axis; a push under 1 N says nothing."""
        u, F_a = self.port.u, self.axial_force()
        if F_a < self.config.touch_force_N:
            return None
        c = np.cross(u, self.M) / F_a
        return c - (c @ u) * u

    def _centre_on_tip(self) -> np.ndarray:
        """Six-DOF law, the nozzle in the bore (INSERT past ``entered_depth_m``, PUSH, LATCH), every
        chunk: the bore is where the tip is, so the estimate's axis moves across onto the tip
        and x0 asks for no side force, neither from a search step that went past the bore's
        axis nor from the estimate's error in azimuth or elevation as the nozzle goes deeper
        along the true axis (the bore's walls guide it, the alignment turns it). Returns the
        estimate's move."""
        p = self.port
        rel = self.x_law - p.mouth
        move = rel - (rel @ p.u) * p.u
        self.port = p.shifted(move)
        return move

    def _search_across(self, search: "_AcrossSearch", tries: int, where: str) -> None:
        """The six-DOF law's search after a jam at the mouth: the face rests on the port's
        rim on the side away from the bore, so the port estimate moves away from the mean
        touch point of the jam by the search step, across the slipway or else in height
        (:meth:`_AcrossSearch.next_move`), the step halved whenever the move turns back (a
        bisection onto the bore) and doubled back while it goes on; the law carries the nozzle across (the admittance
        realisation puts it there through the joints' friction; the torque realisation
        moves joint 1 only past its breakaway). Aborts past ``search_steps`` steps or
        ``search_range_m`` across, or without a touch off the axis."""
        c, p = self.config, self.port
        if tries >= c.search_steps:
            raise _Abort(f"jammed at the mouth after {tries} search steps: {where}")
        move = search.next_move(p.side, p.down)
        if move is None:
            raise _Abort(f"jammed at the mouth with no touch off the axis to search away "
                         f"from after {tries} search steps: {where}")
        if np.linalg.norm(search.shift + move) > c.search_range_m:
            raise _Abort(f"jammed at the mouth: the search across used up its "
                         f"{1000 * c.search_range_m:g} mm after {tries} steps: {where}")
        search.shift += move
        self.port = p.shifted(move)

    def _push(self) -> None:
        c, p = self.config, self.port
        open_depth = p.poppet_depth_m + c.poppet_open_past_m
        while True:
            self._timed_out()
            ramp = min(1.0, self._elapsed() / c.push_ramp_s) if c.push_ramp_s > 0 else 1.0
            force = c.insert_force_N + ramp * (c.push_force_N - c.insert_force_N)
            if self.six_dof:
                self._centre_on_tip()
            pressing = self._pressing(self._feed(force, c.insert_speed_m_s) and ramp >= 1.0)
            self._check_limits()
            self._align()
            if self.depth() >= open_depth:
                self.result.events["poppet_open"] = {"time_s": self.t, "depth_m": self.depth(),
                                                     "axial_force_N": self.axial_force()}
                return
            if self._jammed(pressing) and self.depth() < p.poppet_depth_m - c.jam_short_of_poppet_m:
                raise _Abort(f"jammed in the bore at depth {1000 * self.depth():.1f} mm "
                             f"(axial force {self.axial_force():.1f} N)")

    def _latch(self) -> None:
        c, p = self.config, self.port
        latched = p.poppet_depth_m + p.poppet_stroke_m - c.latch_tolerance_m
        since, depths = None, []
        while True:
            self._timed_out(f"depth {1000 * self.depth():.2f} mm (latched from "
                            f"{1000 * latched:.2f} mm), axial force {self.axial_force():.1f} N "
                            f"(at least {c.latch_force_fraction * c.push_force_N:.1f} N)")
            if self.six_dof:
                self._centre_on_tip()
            self._feed(c.push_force_N, c.insert_speed_m_s)
            self._check_limits()
            # seated: deep enough by the estimate, and pressing with nearly the full push
            # (more than the poppet's spring at full stroke), so the poppet is on its stop.
            # Under the six-DOF law the estimate's depth carries the port's errors in azimuth
            # and elevation (the lip found on a slope that is not the estimate's): there the
            # nozzle stopped for the hold with the full push, within ``latch_slack_m`` of it, is
            # on the stop too (measured: 2.5 and 5.3 mm short by the estimate with the poppet
            # at full stroke, at -2.4 deg elevation and -4 deg azimuth)
            gained = _depth_gained(depths, self.t, self.depth(), c.latch_hold_s)
            stopped = (self.six_dof and gained is not None
                       and self.depth() >= latched - c.latch_slack_m and gained < c.latch_still_m)
            if (self.depth() >= latched or stopped) and \
                    self.axial_force() >= c.latch_force_fraction * c.push_force_N:
                since = self.t if since is None else since
                if self.t - since >= c.latch_hold_s:
                    self.result.events["latched"] = {"time_s": self.t, "depth_m": self.depth(),
                                                     "axial_force_N": self.axial_force()}
                    return
            else:
                since = None

    def _disconnect(self) -> None:
        c, p = self.config, self.port
        peak = 0.0
        if self.six_dof:
            # the nozzle has turned towards the true bore: hold that orientation (and y) on
            # the way out rather than turning back to the estimate's against the bore
            self.hold_W = self.servo.model.fkine(self.servo.hw.read_encoders())
        self._relax(c.release_s)                   # release: no force asked for
        while True:
            self._timed_out()
            self._drive(self._step_towards(self._outside_mouth(), c.pull_speed_m_s))
            tension = -self.axial_force()
            peak = max(peak, tension)
            if tension > c.tension_limit_N:
                raise _Abort(f"disconnect tension {tension:.1f} N over the limit "
                             f"{c.tension_limit_N:g} N")
            self._check_limits()
            if self.depth() <= -c.out_of_port_m:
                self.result.events["disconnected"] = {"time_s": self.t,
                                                      "peak_tension_N": peak}
                return

    def _outside_mouth(self) -> np.ndarray:
        """20 mm outside the mouth on the line of the tip along the estimated axis (the way
        out of the port, not across it)."""
        p = self.port
        rel = self.x_law - p.mouth
        return p.mouth - self.config.pull_out_to_m * p.u + float(rel @ p.down) * p.down + float(rel @ p.side) * p.side

    def _retract(self) -> None:
        self._retreat(check_time=True)

    def _retreat(self, check_time: bool) -> None:
        """Back along the approach: lift off the ramp, to the approach point, to the start."""
        c, p = self.config, self.port
        lift = self.x_law + c.retreat_lift_m * p.ramp_normal
        for target in (lift, self.approach, self.start):
            while True:
                if check_time:
                    self._timed_out()
                self._drive(self._step_towards(target, c.free_speed_m_s))
                if self._arrived(target, c.retreat_tolerance_m):
                    break
                if not check_time and self._elapsed() > c.timeouts_s["ABORT"]:
                    raise _Abort(f"the retreat did not reach its target in "
                                 f"{c.timeouts_s['ABORT']:g} s")

    def _back_out_in_joint_space(self) -> None:
        """Abort in the port: the arm leaves the impedance law and joint PD (the coordinator's
        move) takes the tool straight back along its own axis, orientation kept, to 20 mm
        outside the mouth; the law then takes over there for the retreat. Under the six-DOF
        law, with a wedged nozzle and joint 1 held by its friction, Hogan's force feedback
        turned the wrist into the wedge until the coordinator's MAXFOR stop; under the 2-DOF
        law the wedged rigid nozzle chattered on the staves as x0 walked back, into the
        force-step stop (docs/refuel.md)."""
        servo, c = self.servo, self.config
        model = servo.model
        q = servo.hw.read_encoders()
        X_out = model.fkine(q)
        distance = max(0.0, self.depth()) + c.pull_out_to_m
        X_out[:3, 3] -= distance * X_out[:3, 2]            # back along the tool's axis
        try:
            q_out = model.inverse_pose(X_out, q)
        except ModelInputError as exc:
            raise _Abort(f"no joints for the back-out pose: {exc}") from None
        servo.move_to(q_out, distance / c.pull_speed_m_s, settle_s=c.back_out_settle_s)
        self._read()
        self.x0 = self.x_law.copy()
        if self.six_dof:
            self.hold_W = model.fkine(servo.hw.read_encoders())
        self._swing[:] = 0.0

    def _relax(self, duration_s: float) -> None:
        """Let the force go gradually: x0 slides from where it is onto the tip over
        ``duration_s`` (a nozzle let go at once springs back and chatters on the staves)."""
        chunk_s = self.config.chunk_cycles * self.clock.servo_period_s
        n = max(1, round(duration_s / chunk_s))
        start = self.x0.copy()
        for i in range(n):
            s = (i + 1) / n
            self._drive(start + s * s * (3 - 2 * s) * (self.x_law - start))

    # -- the safe abort -----------------------------------------------------------------
    def _abort(self, reason: str) -> None:
        """Leave contact compliantly and retreat along the approach; record why."""
        c, p = self.config, self.port
        self._leave("aborted")
        abort = {"phase": self.phase, "reason": reason, "time_s": self.t,
                 "depth_m": self.depth(), "safe_retreat": False}
        self.result.abort = abort
        self._enter("ABORT")
        try:
            if self.depth() <= -c.out_of_port_m:        # outside the port: relax in place
                self._relax(c.release_s)
            else:                                       # in it: back out under joint PD,
                self._back_out_in_joint_space()         # then x0 walks on out along the axis
                while self.depth() > -c.out_of_port_m:
                    self._drive(self._step_towards(self._outside_mouth(), c.pull_speed_m_s))
                    if self._elapsed() > c.abort_pull_out_s:
                        raise _Abort(f"could not pull out of the port in "
                                     f"{c.abort_pull_out_s:g} s")
            self._phase_start = self.t
            self._retreat(check_time=False)
            abort["safe_retreat"] = True
            self._leave("done")
        except _Abort as exc:
            abort["retreat_failure"] = str(exc)
            self._leave("failed")
