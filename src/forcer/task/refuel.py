"""The refuelling task on the UARRSI mock-up (thesis sections 1.5, 4.3 and Appendix B), run
above the coordinator as the table of phases in :mod:`forcer.task.phases`:

    APPROACH -> CONTACT -> SLIDE -> INSERT -> PUSH -> LATCH -> DISCONNECT -> RETRACT

Each phase commands the impedance law's set point x0 for the tool tip (world x, y, z) one
chunk of servo cycles at a time and checks its guards after every chunk; a guard hands on to
the next phase or aborts. Guards read only what a real arm knows: the tool pose from the
encoders and the interface force F_int from the wrist sensor (:class:`~forcer.task.arm.
Reading`). Every phase has a time limit; a failed guard or a timeout aborts safely: relax to
zero force where the tool is or back out of the port, lift off the slipway and retreat along
the approach. The timeline of phases, the events the guards record and the reason of any
abort are the result.

Forces are set through the virtual trajectory: with Hogan's law the steady interface force is
K (x0 - x), so a force F along a unit vector n is asked for by putting x0 at x + K^-1 F n.
Directions (port axis u, across the bore ``down``, across the slipway ``side``, up the ramp,
the ramp's normal) come from the port pose estimate, not from the scene. What differs
between the 2-DOF and the six-DOF law is the law's strategy (:mod:`forcer.task.laws`),
chosen once from the arm's law.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from forcer.errors import ForcerError, ModelInputError
from forcer.sensing.pipeline import rotate_to_world, shift_to_tool_tip
from forcer.task.laws import strategy_for
from forcer.task.phases import ABORT, DONE, PHASE_TABLE, PHASES, Abort, Update, depth_gained
from forcer.task.port import PortEstimate
from forcer.task.settings import RefuelSettings, load_settings

__all__ = ["RefuelResult", "RefuelTask"]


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
        return {
            "timeline": self.timeline,
            "completed": self.completed,
            "abort": self.abort,
            "events": self.events,
        }


class RefuelTask:
    """Runs the refuelling phases on an arm (:class:`~forcer.task.arm.ServoArm`, or a fake
    with the same calls).

    Args:
        arm: the arm, at the start pose, its law ready.
        port: the port pose estimate.
        settings: the task's settings (default: their defaults).
        nozzle_radius_m: the nozzle head's radius (its lowest rim point slides on the ramp).
        start_W_m: where RETRACT ends (default: where the tip is at the start).
        observer: called with the simulated time after every chunk (the organizer records
            the simulation's truth there; the task never reads it).
    """

    def __init__(
        self,
        arm,
        port: PortEstimate,
        settings: RefuelSettings | None = None,
        *,
        nozzle_radius_m: float,
        start_W_m=None,
        observer=None,
    ) -> None:
        self.arm, self.port = arm, port
        self.settings = settings or load_settings()
        self.nozzle_radius_m = nozzle_radius_m
        self.servo_period_s = arm.servo_period_s
        self.law = strategy_for(arm, self.settings)
        self.K_inv = np.linalg.inv(arm.stiffness_W_N_per_m)
        self.observer = observer
        self._read()
        self.x0 = self.x_law.copy()
        self.start = self.x_law.copy() if start_W_m is None else np.asarray(start_W_m, float)
        p, s = port, self.settings
        # the approach target: above the ramp, the nozzle's lowest rim point standing off
        self.approach = (
            p.lip
            + s.contact_up_ramp_m * p.up_ramp
            + s.standoff_m * p.ramp_normal
            - nozzle_radius_m * p.down
        )
        self.result = RefuelResult()
        self.phase: str | None = None
        self.phase_start_s = 0.0

    # -- measurements ---------------------------------------------------------------------
    def _read(self) -> None:
        # the guards' tip and tool frame: all six encoders through the full kinematics; the
        # set points' reference: the tip as the law sees it
        reading = self.arm.read()
        self.X_WT = reading.X_WT
        self.x = np.asarray(reading.X_WT[:3, 3], dtype=float)
        self.R_tool = np.asarray(reading.X_WT[:3, :3], dtype=float)
        self.x_law = reading.x_law_W_m
        self.F, self.M = reading.F_int[:3], reading.F_int[3:]
        self.t = reading.t_s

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
        F_So_S = shift_to_tool_tip(F_Tt_S, -self.arm.sensor_to_tip_m)
        return float(np.abs(F_So_S[3:]).max())

    def force_offset(self, force_N: float, direction) -> np.ndarray:
        """x0 - x that asks for ``force_N`` along ``direction`` under K(x0 - x)."""
        return self.K_inv @ (force_N * np.asarray(direction, float))

    def contact_point(self):
        """Where the nozzle's face touches, across the estimated axis u from the tip (m,
        world), or None without a clear touch. An axial push F_a at a point c of the face
        has the moment M = F_a c x u about the tip (F_int's moment), so c = u x M / F_a
        across the axis; a push under ``touch_force_N`` says nothing."""
        u, F_a = self.port.u, self.axial_force()
        if F_a < self.settings.touch_force_N:
            return None
        c = np.cross(u, self.M) / F_a
        return c - (c @ u) * u

    def elapsed_s(self) -> float:
        """The time in the present phase."""
        return self.t - self.phase_start_s

    def arrived(self, target, tolerance_m: float) -> bool:
        """x0 is at ``target`` and the tip within ``tolerance_m`` of it (as the law commands
        the tip: under the 2-DOF law in the arm's plane)."""
        return bool(
            np.allclose(self.x0, target)
            and self.law.arrival_gap_m(self.x - np.asarray(target, float)) < tolerance_m
        )

    def jammed(self, depths: list, pressing: bool) -> bool:
        """Less than ``jam_progress_m`` of depth gained over the last ``jam_window_s`` while
        ``pressing`` (``depths``: the phase's record of them); the window starts again
        whenever it is not."""
        s = self.settings
        if not pressing:
            depths.clear()
            return False
        gained = depth_gained(depths, self.t, self.depth(), s.jam_window_s)
        return gained is not None and gained < s.jam_progress_m

    # -- set points and moves ---------------------------------------------------------------
    def drive(self, x0_end) -> None:
        """One chunk: x0 ramps from the last set point to ``x0_end`` (the law's held pose
        with it), then the arm is read."""
        x0_end = np.asarray(x0_end, dtype=float)
        self.arm.run_chunk(self.x0, x0_end, self.settings.chunk_cycles, self.law.held_pose(x0_end))
        self.x0 = x0_end
        self._read()
        if self.observer is not None:
            self.observer(self.t)

    def step_towards(self, target, speed_m_s: float) -> np.ndarray:
        """The next set point on the straight line from x0 to ``target`` at ``speed_m_s``."""
        step = speed_m_s * self.settings.chunk_cycles * self.servo_period_s
        gap = np.asarray(target, float) - self.x0
        dist = float(np.linalg.norm(gap))
        return np.asarray(target, float).copy() if dist <= step else self.x0 + gap * step / dist

    def feed(self, force_N: float, speed_m_s: float, across_m: float = 0.0):
        """The next set point along the estimated axis: x0 advances at ``speed_m_s`` but never
        leads the tip by more than asks for ``force_N``; across the axis x0 is on the
        estimated axis shifted by ``across_m`` (towards ``down``) and by the law's swing.
        Returns (x0, whether x0 is at that cap: the whole force asked for)."""
        p = self.port
        step = speed_m_s * self.settings.chunk_cycles * self.servo_period_s
        along_x0 = float((self.x0 - p.mouth) @ p.u)
        cap = float((self.x_law - p.mouth) @ p.u) + float(self.force_offset(force_N, p.u) @ p.u)
        along = min(along_x0 + step, cap)
        return p.mouth + along * p.u + across_m * p.down + self.law.swing_W_m, along >= cap

    def locate_lip(self, lip_s_m: float, surface_h_m: float, how: str) -> None:
        """Move the port estimate to the lip SLIDE found: ``lip_s_m`` up the ramp from the
        estimated lip, the ramp's surface ``surface_h_m`` above the estimated one; the depths
        of INSERT, PUSH and LATCH are measured from it. Recorded as ``lip_found``."""
        p = self.port
        shift = lip_s_m * p.up_ramp + surface_h_m * p.ramp_normal
        self.port = p.shifted(shift)
        self.result.events["lip_found"] = {
            "time_s": self.t,
            "how": how,
            "shift_W_m": [float(v) for v in shift],
            "depth_m": self.depth(),
        }

    def outside_mouth(self) -> np.ndarray:
        """``pull_out_to_m`` outside the mouth on the line of the tip along the estimated
        axis (the way out of the port, not across it)."""
        p = self.port
        rel = self.x_law - p.mouth
        return (
            p.mouth
            - self.settings.pull_out_to_m * p.u
            + float(rel @ p.down) * p.down
            + float(rel @ p.side) * p.side
        )

    def retreat_targets(self) -> list:
        """Back along the approach: lifted ``retreat_lift_m`` off the ramp, the approach
        point, the start."""
        lift = self.x_law + self.settings.retreat_lift_m * self.port.ramp_normal
        return [lift, self.approach, self.start]

    def relax(self, duration_s: float) -> None:
        """Let the force go gradually: x0 slides from where it is onto the tip over
        ``duration_s`` (a nozzle let go at once springs back and chatters on the staves)."""
        chunk_s = self.settings.chunk_cycles * self.servo_period_s
        n = max(1, round(duration_s / chunk_s))
        start = self.x0.copy()
        for i in range(n):
            s = (i + 1) / n
            self.drive(start + s * s * (3 - 2 * s) * (self.x_law - start))

    def back_out_in_joint_space(self) -> None:
        """The abort in the port: the arm leaves the impedance law and joint PD (the
        coordinator's move) takes the tool straight back along its own axis, orientation
        kept, to ``pull_out_to_m`` outside the mouth at ``pull_speed_m_s``; the law then takes
        over there, holding that pose. Under the six-DOF law, with a wedged nozzle and joint 1
        held by its friction, Hogan's force feedback turned the wrist into the wedge until the
        coordinator's MAXFOR stop; under the 2-DOF law the wedged rigid nozzle chattered on
        the staves as x0 walked back, into the force-step stop (docs/refuel.md)."""
        s = self.settings
        X_out = np.array(self.X_WT, dtype=float)
        distance = max(0.0, self.depth()) + s.pull_out_to_m
        X_out[:3, 3] -= distance * X_out[:3, 2]  # back along the tool's axis
        try:
            self.arm.move_to_pose(X_out, distance / s.pull_speed_m_s, s.back_out_settle_s)
        except ModelInputError as exc:
            raise Abort(f"no joints for the back-out pose: {exc}") from None
        self._read()
        self.x0 = self.x_law.copy()
        self.law.hold(self.X_WT)

    # -- running the phases ---------------------------------------------------------------
    def run(self) -> RefuelResult:
        """Run the phases from APPROACH; a failed guard or timeout aborts safely. A safety
        stop of the coordinator (a ForcerError) is recorded as the abort and re-raised."""
        try:
            self._run_from(PHASES[0])
            self.result.completed = True
        except Abort as exc:
            self._abort(str(exc))
        except ForcerError as exc:
            self._leave("stopped")
            self.result.abort = {
                "phase": self.phase,
                "reason": f"{type(exc).__name__}: {exc}",
                "time_s": self.t,
                "safe_retreat": False,
            }
            raise
        return self.result

    def run_phase(self, name: str) -> str:
        """Run the phase ``name`` of the table (recorded in the timeline); returns the phase
        its guard handed on to (DONE after the last); raises Abort when it aborts."""
        self._enter(name)
        following = self._run_phase(PHASE_TABLE[name])
        self._leave("done")
        return following

    def _run_from(self, name: str) -> None:
        """Run phase ``name`` and those its guards hand on to, until one is DONE."""
        while name != DONE:
            name = self.run_phase(name)

    def _run_phase(self, phase) -> str:
        """Chunk after chunk: past the time limit, abort; drive to the phase's set point; run
        its guards and updates in order. Returns the phase that follows."""
        state = phase.start(self)
        limit_s = self.settings.timeouts_s.limit_s(phase.name)
        while True:
            if self.elapsed_s() > limit_s:
                raise Abort(phase.timeout_reason(self, state, limit_s, phase.name))
            self.drive(phase.command(self, state))
            for check in phase.after_chunk:
                if isinstance(check, Update):
                    check.apply(self, state)
                    continue
                outcome = check.test(self, state)
                if not outcome:
                    continue
                if check.then == ABORT:
                    raise Abort(outcome)
                if phase.on_done is not None:
                    phase.on_done(self, state)
                return check.then

    def _abort(self, reason: str) -> None:
        """The safe abort: the ABORT phase (leave the contact, retreat along the approach);
        recorded with the phase it left, why, and whether the retreat succeeded."""
        self._leave("aborted")
        abort = {
            "phase": self.phase,
            "reason": reason,
            "time_s": self.t,
            "depth_m": self.depth(),
            "safe_retreat": False,
        }
        self.result.abort = abort
        try:
            self._run_from(ABORT)
            abort["safe_retreat"] = True
        except Abort as exc:
            abort["retreat_failure"] = str(exc)
            self._leave("failed")

    def _enter(self, phase: str) -> None:
        self.phase = phase
        self.phase_start_s = self.t
        self.result.timeline.append(
            {"phase": phase, "start_s": self.t, "end_s": None, "outcome": None}
        )

    def _leave(self, outcome: str) -> None:
        entry = self.result.timeline[-1]
        entry["end_s"], entry["outcome"] = self.t, outcome
