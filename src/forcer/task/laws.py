"""What the refuelling task does differently under each control law: one strategy per law,
both with the same interface, chosen once from the servo's law (:func:`strategy_for`).

- :class:`PlanarLaw`, the 2-DOF law (Hogan's law on links 2-3, joints 1, 4, 5, 6 held stiff):
  the set point's y and the tool's orientation are not commanded; after a jam at the mouth
  the search tries the shifts across the axis of ``search_offsets_m`` in turn.
- :class:`SixDofLaw`, the six-DOF law (either realisation): the task holds a tool pose for y
  and the orientation and moves it: the orientation trim at the approach point, the search
  across the slipway away from where the face touches the rim, the estimate centred on the
  tip in the bore, the alignment of the nozzle by the contact moment, LATCH's stop rule, the
  slide's lead cap and the slow feed at the mouth.

The interface both have, where the phases (:mod:`forcer.task.phases`) call it:

    held_pose(x0)            every chunk: the pose the law holds (None: the PD joints')
    hold(X_WT)               DISCONNECT, the abort's back-out: hold the tool where it is
    arrival_gap_m(gap)       APPROACH, RETRACT: the tip's distance from a target
    at_approach_point(task)  APPROACH's end: the orientation trim
    slide_set_point_m(...)   SLIDE: the set point down the ramp, capped or not
    feed_speed_m_s(depth)    INSERT: the feed speed
    jam_counts(at_cap)       INSERT, PUSH: whether no progress now counts towards a jam
    search()                 INSERT: the search after a jam (touched, next_try, across_m)
    follow_bore(task)        INSERT, PUSH, LATCH: the estimate onto the tip in the bore
    align(task), swing_W_m   INSERT, PUSH: the nozzle turned by the contact moment
    on_stop(...)             LATCH: a nozzle on the poppet's stop short of the latched depth

Each method's docstring says what it does under that law.
"""

from __future__ import annotations

import math

import numpy as np

from forcer.control.impedance6 import rotation_matrix
from forcer.task.phases import Abort

__all__ = ["AcrossSearch", "OffsetSearch", "PlanarLaw", "SixDofLaw", "strategy_for"]

ROUNDING_M = 1e-12  # float rounding in the search's height range check (not a setting)


def strategy_for(arm, settings):
    """The strategy of the arm's law: :class:`SixDofLaw` under ``six-dof``, else
    :class:`PlanarLaw`."""
    return SixDofLaw(arm, settings) if arm.law == "six-dof" else PlanarLaw(settings)


class OffsetSearch:
    """The 2-DOF law's search after a jam at the mouth: the next of ``search_offsets_m``
    across the axis (along the estimate's ``down``, in the arm's plane), in order; used up,
    an abort.

    Attributes:
        across_m: the present try's shift of x0 across the axis along ``down``.
        shift_W_m: the estimate's move by the search (none under this law) and by its first
            centring on the tip.
    """

    def __init__(self, settings) -> None:
        self.across_m = 0.0
        self.shift_W_m = np.zeros(3)
        self._offsets = list(settings.search_offsets_m)

    def touched(self, task, pressing: bool) -> None:
        """Nothing: the shifts do not depend on where the face touches."""

    def next_try(self, task, steps: int, where: str) -> None:
        if not self._offsets:
            raise Abort(f"jammed at the mouth after {steps} search steps: {where}")
        self.across_m = self._offsets.pop(0)


class AcrossSearch:
    """The six-DOF law's search after a jam at the mouth: the face rests on the port's rim on
    the side away from the bore, so the port estimate moves away from the mean touch point of
    the try (:meth:`RefuelTask.contact_point`) by the search step, across the slipway or else
    in height; per direction (the estimate's ``side``, then its ``down``) the step halves when
    the move turns back along it (a bisection onto the bore) and doubles, up to the first
    step, while it goes on the same way (a wrong first move or an early halving costs a try,
    not the search). Along ``down`` the estimate moves at most ``search_height_m`` in all:
    the slide put the nozzle on the ramp, which fixes its height at the mouth. The law carries
    the nozzle across (the admittance realisation through the joints' friction; the torque
    realisation moves joint 1 only past its breakaway).

    Attributes:
        across_m: 0: x0 stays on the estimated axis, which the search moves.
        shift_W_m: the estimate's move by the search and by its first centring on the tip.
    """

    def __init__(self, settings) -> None:
        self.across_m = 0.0
        self.shift_W_m = np.zeros(3)
        self._settings = settings
        self._touches: list = []
        self._step = [settings.search_step_m, settings.search_step_m]  # side, down
        self._last = [0.0, 0.0]  # the last move's sign along each
        self._down_m = 0.0  # the search's moves along down so far

    def touched(self, task, pressing: bool) -> None:
        """Keep where the face touches while x0 is at its force cap."""
        if pressing:
            point = task.contact_point()
            if point is not None:
                self._touches.append(point)

    def next_try(self, task, steps: int, where: str) -> None:
        """Move the task's port estimate onto the next try; an abort past ``search_steps``
        steps or ``search_range_m`` across, or without a touch off the axis."""
        s, port = self._settings, task.port
        if steps >= s.search_steps:
            raise Abort(f"jammed at the mouth after {steps} search steps: {where}")
        move = self.next_move(port.side, port.down)
        if move is None:
            raise Abort(
                f"jammed at the mouth with no touch off the axis to search away "
                f"from after {steps} search steps: {where}"
            )
        if np.linalg.norm(self.shift_W_m + move) > s.search_range_m:
            raise Abort(
                f"jammed at the mouth: the search across used up its "
                f"{1000 * s.search_range_m:g} mm after {steps} steps: {where}"
            )
        self.shift_W_m += move
        task.port = port.shifted(move)

    def next_move(self, side, down) -> np.ndarray | None:
        """The estimate's next move, away from the mean touch point of this try: along
        ``side`` where the touch is ``search_off_axis_m`` or more off the axis that way (the
        port off across the slipway: the face rests on the rim beside the bore), else along
        ``down`` (a face low or high on the bore, or tilted to it by the elevation error: its
        edge on the rim) where the touch is that far off along it and the height range
        allows, else along ``side`` by the touch's side however small; None when the touches
        average to the axis."""
        off_axis_m = self._settings.search_off_axis_m
        mean = np.mean(self._touches, axis=0) if self._touches else np.zeros(3)
        self._touches = []
        along = [float(mean @ side), float(mean @ down)]
        moves = [self._move(k, along[k]) for k in (0, 1)]
        if abs(along[0]) >= off_axis_m:
            k = 0
        elif (
            abs(along[1]) >= off_axis_m
            and abs(self._down_m + moves[1]) <= self._settings.search_height_m + ROUNDING_M
        ):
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
            step = (
                step / 2 if away != self._last[k] else min(2 * step, self._settings.search_step_m)
            )
        return away * step


class PlanarLaw:
    """The 2-DOF law: the set point's (x, z) in the arm's plane; y and the orientation are
    the PD joints' (the start pose), so nothing here turns or moves across the plane."""

    name = "two-dof"

    def __init__(self, settings) -> None:
        self._settings = settings
        self.swing_W_m = np.zeros(3)  # no alignment: x0 never swings across the axis

    def held_pose(self, x0_W_m):
        """None: the PD joints hold the start pose."""
        return None

    def hold(self, X_WT) -> None:
        """Nothing to hold."""

    def arrival_gap_m(self, gap_W_m) -> float:
        """The tip's distance from a target in the arm's plane (y is not commanded)."""
        return float(np.linalg.norm(np.asarray(gap_W_m)[[0, 2]]))

    def jam_counts(self, at_cap: bool) -> bool:
        """Always: the law cannot turn the nozzle, and pushing harder into a wedge only makes
        it chatter."""
        return True

    def at_approach_point(self, task) -> None:
        """Nothing: the wrist is held stiff at the start pose's orientation."""

    def slide_set_point_m(self, s_set_m: float, ramp_s_m: float, lead_m: float) -> float:
        """The slide's set point as it is: the lead pushes joints 2-3 through friction."""
        return s_set_m

    def feed_speed_m_s(self, depth_m: float) -> float:
        return self._settings.insert_speed_m_s

    def follow_bore(self, task) -> np.ndarray:
        """Nothing: the estimate stays (returns its move, none)."""
        return np.zeros(3)

    def align(self, task) -> None:
        """Nothing: the wrist cannot turn the nozzle."""

    def search(self) -> OffsetSearch:
        return OffsetSearch(self._settings)

    def on_stop(self, depth_m: float, latched_m: float, gained_m) -> bool:
        """False: LATCH needs the latched depth by the estimate."""
        return False


class SixDofLaw:
    """The six-DOF law: the task holds a tool pose (``hold_W``: y and the orientation; x and
    z come with the set points), starting from the start pose's.

    Args:
        arm: the task's arm (its start pose's tool pose).
        settings: the task's settings.
    """

    name = "six-dof"

    def __init__(self, arm, settings) -> None:
        self._settings = settings
        self.hold_W = np.array(arm.start_hold_W, dtype=float)
        self.swing_W_m = np.zeros(3)  # x0's shift across the axis from the alignment
        # the held orientation before the first alignment
        self._aligned_from: np.ndarray | None = None

    def held_pose(self, x0_W_m) -> np.ndarray:
        """The held pose, its y set to the set point's."""
        self.hold_W[1, 3] = x0_W_m[1]
        return self.hold_W

    def hold(self, X_WT) -> None:
        """Hold the tool's pose as it is now (DISCONNECT: the nozzle has turned towards the
        true bore, so it is not turned back to the estimate's axis against the bore on the
        way out; the abort's back-out), the alignment's swing from zero."""
        self.hold_W = np.array(X_WT, dtype=float)
        self.swing_W_m[:] = 0.0

    def arrival_gap_m(self, gap_W_m) -> float:
        return float(np.linalg.norm(gap_W_m))

    def jam_counts(self, at_cap: bool) -> bool:
        """Only with x0 at its force cap: the law meets a wedge by turning the nozzle
        (:meth:`align`), which needs the force."""
        return at_cap

    def at_approach_point(self, task) -> None:
        """In free space at the approach point, bring the measured tool axis onto the
        estimated port axis: the law's orientation is soft (K_rot), so the model's errors
        (gravity, through the tool's lever) can leave it drooping by degrees; the held
        orientation turns by the rotation that takes the measured axis onto the estimate's,
        ``trim_rounds`` times, the arm settling ``trim_settle_s`` before each. Recorded as the
        ``orientation_trim`` event."""
        s = self._settings
        chunk_s = s.chunk_cycles * task.servo_period_s
        first: float | None = None
        error: float | None = None
        for _ in range(s.trim_rounds):
            for _ in range(max(1, round(s.trim_settle_s / chunk_s))):
                task.drive(task.x0)
            axis = task.R_tool[:, 2]
            cross = np.cross(axis, task.port.u)
            error = math.atan2(float(np.linalg.norm(cross)), float(axis @ task.port.u))
            first = error if first is None else first
            if error > 0:
                self._turn(cross / np.linalg.norm(cross) * error)
        assert first is not None and error is not None  # trim_rounds >= 1 (its range)
        task.result.events["orientation_trim"] = {
            "time_s": task.t,
            "error_before_deg": math.degrees(first),
            "error_at_last_trim_deg": math.degrees(error),
        }

    def slide_set_point_m(self, s_set_m: float, ramp_s_m: float, lead_m: float) -> float:
        """x0 never leads the rim point down the ramp by more than ``lead_m`` (what asks for
        the insert force): a face that met the port's rim beside the bore pressed on it while
        the stop was being timed, and the wrist wound up until the sensor saturated."""
        return max(s_set_m, ramp_s_m - lead_m)

    def feed_speed_m_s(self, depth_m: float) -> float:
        """``mouth_speed_m_s`` until the nozzle is ``entered_depth_m`` deep: the admittance's
        stiff joint loop passes a face's strike on the rim to the sensor."""
        s = self._settings
        return (
            min(s.insert_speed_m_s, s.mouth_speed_m_s)
            if depth_m < s.entered_depth_m
            else s.insert_speed_m_s
        )

    def follow_bore(self, task) -> np.ndarray:
        """The nozzle in the bore: the bore is where the tip is, so the estimate's axis moves
        across onto the tip and x0 asks for no side force, neither from a search step that
        went past the bore's axis nor from the estimate's error in azimuth or elevation as
        the nozzle goes deeper along the true axis (the bore's walls guide it, the alignment
        turns it). Returns the estimate's move."""
        p = task.port
        rel = task.x_law - p.mouth
        move = rel - (rel @ p.u) * p.u
        task.port = p.shifted(move)
        return move

    def align(self, task) -> None:
        """The nozzle in the bore: turn the held orientation the way the contact turns the
        nozzle about the pivot where it enters the bore (the mouth, ``depth`` back along the
        tool axis a): about -M_perp, M_perp being the moment across the nozzle of F_int about
        the pivot, M + depth a x F; by ``align_gain_rad_per_Nm_s`` |M_perp| per second (at
        most ``align_rate_deg_s``), never more than ``align_limit_deg`` from the orientation
        held when it first turned. The tip's set point swings with it about the pivot
        (``swing_W_m``, across the axis). About the tip alone a contact at the tip's rim would
        not count (its normal force passes through the axis) and its friction would turn the
        nozzle the wrong way. Recorded as ``alignment_deg``, the turn so far."""
        s = self._settings
        if s.align_gain_rad_per_Nm_s <= 0:
            return
        axis = task.R_tool[:, 2]
        depth = max(0.0, task.depth())
        M = task.M + depth * np.cross(axis, task.F)  # about the pivot at the mouth
        M_perp = M - (M @ axis) * axis
        dt = s.chunk_cycles * task.servo_period_s
        w = -s.align_gain_rad_per_Nm_s * M_perp * dt
        cap = math.radians(s.align_rate_deg_s) * dt
        if np.linalg.norm(w) > cap:
            w *= cap / np.linalg.norm(w)
        if self._aligned_from is None:
            self._aligned_from = self.hold_W[:3, :3].copy()
        R_new = rotation_matrix(w) @ self.hold_W[:3, :3]
        cos = (np.trace(self._aligned_from.T @ R_new) - 1) / 2
        turned = math.degrees(math.acos(min(1.0, max(-1.0, cos))))
        if turned <= s.align_limit_deg:
            self.hold_W[:3, :3] = R_new
            swing = np.cross(w, depth * axis)  # the tip swings about the pivot
            self.swing_W_m += swing - (swing @ task.port.u) * task.port.u
            task.result.events["alignment_deg"] = turned

    def search(self) -> AcrossSearch:
        return AcrossSearch(self._settings)

    def on_stop(self, depth_m: float, latched_m: float, gained_m) -> bool:
        """A nozzle that gained less than ``latch_still_m`` over the hold with the full push,
        within ``latch_slack_m`` short of the latched depth by the estimate, is on the
        poppet's stop: the estimate's depth carries the port's errors in azimuth and
        elevation (the lip was found on a slope that is not the estimate's)."""
        s = self._settings
        return (
            gained_m is not None
            and depth_m >= latched_m - s.latch_slack_m
            and gained_m < s.latch_still_m
        )

    def _turn(self, w_W) -> None:
        """Turn the held orientation by the rotation vector ``w_W`` (world)."""
        self.hold_W[:3, :3] = rotation_matrix(w_W) @ self.hold_W[:3, :3]
