"""The refuelling task's phases as data: a table of :class:`Phase` entries, each what it
commands every chunk (the set point x0), what it checks after every chunk (guards, which end
the phase and name the phase that follows, and updates of its state, in their order), its
time limit (``timeouts_s`` of the task's settings) and what it records (the events of the
task's result). :class:`~forcer.task.refuel.RefuelTask` runs them; where the 2-DOF and the
six-DOF law differ, a phase asks the task's law strategy (:mod:`forcer.task.laws`).

    APPROACH -> CONTACT -> SLIDE -> INSERT -> PUSH -> LATCH -> DISCONNECT -> RETRACT

and from any of them the safe ABORT:

    phase       set point each chunk          hands on when (it records)    aborts on
    APPROACH    straight to the approach pt.  there (the law's trim)        a force in free space
    CONTACT     along the ramp's normal       normal force (contact)        off the ramp, no ramp
    SLIDE       down the ramp, pressed on it  a drop or stop (lip_found)    stall, no lip
    INSERT      along the axis, force capped  entry depth (entered)         chatter, search used up
    PUSH        the cap ramps to the push     past the poppet (poppet_open) a jam short of it
    LATCH       the push held                 on the stop (latched)
    DISCONNECT  released, out along the axis  out (disconnected)            tension
    RETRACT     lift, approach point, start   at the start
    ABORT       out of contact, then as RETRACT

Every phase also aborts past its time limit, and those in contact on the force and moment
limits. The functions here take the task (its measurements and moves) and the phase's state
(``start``'s value).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

__all__ = ["ABORT", "DONE", "PHASES", "PHASE_TABLE", "Abort", "Guard", "Phase", "Update"]

ABORT = "ABORT"  # a guard's ``then``: the phase aborts, the guard's value is the reason
DONE = "DONE"  # a guard's ``then``: the task (or the abort's retreat) is complete


class Abort(Exception):
    """A guard failed or a phase timed out; the message is the reason."""


@dataclass(frozen=True)
class Guard:
    """Checked after a chunk: ``test(task, state)`` true ends the phase and ``then`` follows
    (``then`` ABORT: the value is the reason). A guard that ends its phase records its event."""

    test: Callable
    then: str


@dataclass(frozen=True)
class Update:
    """Run after a chunk, in its place among the guards: ``apply(task, state)`` keeps the
    phase's state, the port estimate or the held pose up to date (INSERT's search also moves
    the arm and aborts, raising Abort, when it is used up)."""

    apply: Callable


def _no_state(task) -> None:
    return None


def _timed_out(task, state, limit_s: float, name: str) -> str:
    return f"{name} timed out after {limit_s:g} s"


@dataclass(frozen=True)
class Phase:
    """One phase.

    Attributes:
        name: its name (the timeline's and its ``timeouts_s`` key).
        command: ``(task, state) -> x0``, the set point (world, m) the next chunk ramps to.
        after_chunk: the Guards and Updates run after every chunk, in this order.
        start: ``task -> state``, run once on entry (it may drive the arm first: DISCONNECT's
            release, the abort's back-out).
        on_done: run when a guard hands on to the next phase (APPROACH: the law's trim).
        timeout_reason: ``(task, state, limit_s, name) -> str``, the abort's reason past the
            time limit.
    """

    name: str
    command: Callable
    after_chunk: tuple
    start: Callable = _no_state
    on_done: Callable | None = None
    timeout_reason: Callable = _timed_out


# -- guards and updates every phase in contact uses ---------------------------------------
def over_limits(task, state) -> str | None:
    """The interface force past ``force_limit_N`` or the moment at the sensor past
    ``moment_limit_Nm`` (:meth:`RefuelTask.sensor_moment`)."""
    s = task.settings
    force = float(np.linalg.norm(task.F))
    if force > s.force_limit_N:
        return f"interface force {force:.1f} N over the task limit {s.force_limit_N:g} N"
    moment = task.sensor_moment()
    if moment > s.moment_limit_Nm:
        return (
            f"moment at the sensor {moment:.2f} N m over the task limit {s.moment_limit_Nm:g} N m"
        )
    return None


LIMITS = Guard(over_limits, ABORT)


def _retreat_step(task, state) -> np.ndarray:
    return task.step_towards(state.targets[0], task.settings.free_speed_m_s)


def _next_target(task, state) -> None:
    if task.arrived(state.targets[0], task.settings.retreat_tolerance_m):
        state.targets.pop(0)


def _retreated(task, state) -> bool:
    return not state.targets


# -- APPROACH: a straight line to the approach point --------------------------------------
def _to_approach_point(task, state) -> np.ndarray:
    return task.step_towards(task.approach, task.settings.free_speed_m_s)


def _unexpected_contact(task, state) -> str | None:
    force = np.linalg.norm(task.F)
    if force > task.settings.approach_force_limit_N:
        return f"unexpected contact in free space ({force:.1f} N)"
    return None


def _at_approach_point(task, state) -> bool:
    return task.arrived(task.approach, task.settings.approach_tolerance_m)


def _trim(task, state) -> None:
    task.law.at_approach_point(task)


# -- CONTACT: a guarded move along the ramp's inward normal -------------------------------
def _contact_start(task) -> SimpleNamespace:
    s = task.settings
    return SimpleNamespace(start=task.x0.copy(), limit_m=s.standoff_m + s.contact_search_m)


def _towards_ramp(task, state) -> np.ndarray:
    s = task.settings
    return (
        task.x0 - s.contact_speed_m_s * s.chunk_cycles * task.servo_period_s * task.port.ramp_normal
    )


def _off_the_ramp(task, state) -> str | None:
    """A contact more than ``contact_band_m`` from the expected ramp surface is not the ramp
    (a wall's top edge, the platform)."""
    s = task.settings
    if task.normal_force() >= s.contact_force_N and abs(task.ramp_h()) > s.contact_band_m:
        return (
            f"contact {1000 * task.ramp_h():.0f} mm off the expected slipway surface "
            "(a wall's edge or the platform?)"
        )
    return None


def _on_the_ramp(task, state) -> bool:
    if task.normal_force() < task.settings.contact_force_N:
        return False
    task.result.events["contact"] = {
        "time_s": task.t,
        "ramp_s_m": task.ramp_s(),
        "ramp_h_m": task.ramp_h(),
        "normal_force_N": task.normal_force(),
    }
    return True


def _no_slipway(task, state) -> str | None:
    travelled = float((state.start - task.x0) @ task.port.ramp_normal)
    if travelled > state.limit_m:
        return f"no slipway within {1000 * state.limit_m:.0f} mm of the approach point"
    return None


# -- SLIDE: down the ramp to the lip, found by touch --------------------------------------
def _slide_start(task) -> SimpleNamespace:
    """The slide's state: the surface under the rim point while on the ramp, the set point's
    distance up the ramp, the last progress, x0's depth below the surface (``press``, held by
    an integral on the normal force), and the lead that asks for the insert force."""
    s, p = task.settings, task.port
    return SimpleNamespace(
        surface_h=task.ramp_h(),
        s_set=task.ramp_s(),
        last_s=task.ramp_s(),
        last_t=task.t,
        press=float(task.force_offset(s.slide_force_N, p.ramp_normal) @ p.ramp_normal),
        lead=float(task.force_offset(s.insert_force_N, p.up_ramp) @ p.up_ramp),
        dt=s.chunk_cycles * task.servo_period_s,
        near_lip=False,
        # the bore's lower wall falls away from the ramp by the axis's elevation less the
        # ramp's slope
        wall=math.tan(math.radians(p.axis_elevation_deg - p.ramp_deg)),
    )


def _down_the_ramp(task, state) -> np.ndarray:
    """The rim point's set point: down the ramp (slower near the estimated lip, on past it by
    up to ``lip_search_m``), below the surface by ``press``, which grows while the measured
    normal force is short of ``slide_force_N`` (integral action, bounded: it takes out the
    law's steady errors, gravity model and friction)."""
    s, p = task.settings, task.port
    state.near_lip = task.ramp_s() <= s.lip_zone_m
    speed = s.lip_speed_m_s if state.near_lip else s.slide_speed_m_s
    state.s_set = max(state.s_set - speed * state.dt, -s.lip_search_m)
    state.s_set = task.law.slide_set_point_m(state.s_set, task.ramp_s(), state.lead)
    state.press += (
        state.dt
        * (s.slide_force_N - task.normal_force())
        * float(task.force_offset(1.0, p.ramp_normal) @ p.ramp_normal)
    )
    state.press = min(max(state.press, 0.0), s.slide_press_limit_m)
    rim0 = p.lip + state.s_set * p.up_ramp + (state.surface_h - state.press) * p.ramp_normal
    return rim0 - task.nozzle_radius_m * p.down


def _track_surface(task, state) -> None:
    if not state.near_lip:
        state.surface_h = task.ramp_h()


def _lip_dropped(task, state) -> bool:
    """Near the lip, the rim point ``lip_drop_m`` below the surface it slid on: it has passed
    the lip and slides down the bore's lower wall; the lip is where the drop began."""
    drop = state.surface_h - task.ramp_h()
    if state.near_lip and drop > task.settings.lip_drop_m:
        task.locate_lip(task.ramp_s() + drop / state.wall, state.surface_h, "drop")
        return True
    return False


def _note_progress(task, state) -> None:
    if task.ramp_s() < state.last_s - task.settings.slide_progress_m:
        state.last_s, state.last_t = task.ramp_s(), task.t


def _stopped_at_lip(task, state) -> bool:
    """Near the lip, no progress for ``lip_stop_s``: the face on the port's rim beside a bore
    off the estimate across the slipway; the lip is where it stopped."""
    if state.near_lip and task.t - state.last_t > task.settings.lip_stop_s:
        task.locate_lip(task.ramp_s(), state.surface_h, "stop")
        return True
    return False


def _stalled(task, state) -> str | None:
    if task.t - state.last_t > task.settings.slide_stall_s:
        return f"stalled on the slipway {1000 * task.ramp_s():.0f} mm from the lip"
    return None


def _past_the_lip_search(task, state) -> str | None:
    s = task.settings
    if task.ramp_s() < -s.lip_search_m:
        return f"no lip found within {1000 * s.lip_search_m:.0f} mm past the estimated one"
    return None


# -- INSERT: into the bore, searching across after a jam at the mouth ---------------------
def _insert_start(task) -> SimpleNamespace:
    return SimpleNamespace(
        search=task.law.search(), steps=0, centred=False, pressing=False, jam_depths=[], axial=[]
    )


def _feed_in(task, state) -> np.ndarray:
    x0, at_cap = task.feed(
        task.settings.insert_force_N, task.law.feed_speed_m_s(task.depth()), state.search.across_m
    )
    state.pressing = task.law.jam_counts(at_cap)
    return x0


def _chatters(task, state) -> str | None:
    """At the mouth (less than ``chatter_depth_m`` deep): the axial force jumped by more
    than ``chatter_step_N`` between chunks ``chatter_steps`` times in the last
    ``chatter_window_chunks`` chunks, a face chattering on the port's rigid rim (the abort
    backs out in joint space, which is stable). Not deeper: a wedged nozzle worked free at
    the poppet jumps so too, and goes in."""
    s = task.settings
    if task.depth() >= s.chatter_depth_m:
        return None
    state.axial.append(task.axial_force())
    del state.axial[: -(s.chatter_window_chunks + 1)]
    jumps = int(np.sum(np.abs(np.diff(state.axial)) > s.chatter_step_N))
    if jumps >= s.chatter_steps:
        chunk_ms = 1000 * s.chunk_cycles * task.servo_period_s
        return (
            f"the nozzle chatters on the port: the axial force jumped by more than "
            f"{s.chatter_step_N:g} N between {chunk_ms:g} ms checks {jumps} times in "
            f"{s.chatter_window_chunks * chunk_ms:g} ms (last {state.axial[-1]:.1f} N)"
        )
    return None


def _follow_the_bore(task, state) -> None:
    """Past ``entered_depth_m`` the law follows the bore (six-DOF law: the estimate moves
    onto the tip); the first such move counts in the search's shift."""
    if task.depth() > task.settings.entered_depth_m:
        move = task.law.follow_bore(task)
        if not state.centred:
            state.search.shift_W_m += move
            state.centred = True


def _align_past_the_mouth(task, state) -> None:
    if task.depth() > task.settings.align_depth_m:
        task.law.align(task)


def _entered(task, state) -> bool:
    if task.depth() < task.settings.entry_depth_m:
        return False
    task.result.events["entered"] = {
        "time_s": task.t,
        "depth_m": task.depth(),
        "search_steps": state.steps,
        "across_offset_m": state.search.across_m,
        "search_shift_W_m": state.search.shift_W_m.tolist(),
    }
    return True


def _note_touch(task, state) -> None:
    state.search.touched(task, state.pressing)


def _search_after_a_jam(task, state) -> None:
    """A jam at the mouth (the squared-off port has no lead-in): the law's search takes the
    next try (an abort when it is used up); the nozzle backs off ``search_back_off_m`` along
    the axis, then moves across onto the try (moved across while still at the rim, it struck
    the rim with its side: the sensor saturated in one sample), each move over
    ``search_move_s``, and feeds again."""
    s = task.settings
    if not task.jammed(state.jam_depths, state.pressing):
        return
    where = f"depth {1000 * task.depth():.1f} mm, axial force {task.axial_force():.1f} N"
    p, chunk_s, search = task.port, s.chunk_cycles * task.servo_period_s, state.search
    back = (
        p.mouth
        + (task.depth() - s.search_back_off_m) * p.u
        + search.across_m * p.down
        + task.law.swing_W_m
    )
    last_across = search.across_m
    search.next_try(task, state.steps, where)
    state.steps += 1
    across = (task.port.mouth - p.mouth) + (search.across_m - last_across) * p.down
    for target in (back, back + across):
        for _ in range(max(1, round(s.search_move_s / chunk_s))):
            task.drive(task.step_towards(target, s.insert_speed_m_s))
    state.jam_depths.clear()
    state.axial.clear()


# -- PUSH: the axial force ramps up and opens the poppet ----------------------------------
def _push_start(task) -> SimpleNamespace:
    p = task.port
    return SimpleNamespace(
        open_depth=p.poppet_depth_m + task.settings.poppet_open_past_m,
        pressing=False,
        jam_depths=[],
    )


def _push_on(task, state) -> np.ndarray:
    """The force cap ramps from ``insert_force_N`` to ``push_force_N`` over
    ``push_ramp_s``; the law follows the bore first. A jam counts only with the ramp done."""
    s = task.settings
    ramp = min(1.0, task.elapsed_s() / s.push_ramp_s) if s.push_ramp_s > 0 else 1.0
    force = s.insert_force_N + ramp * (s.push_force_N - s.insert_force_N)
    task.law.follow_bore(task)
    x0, at_cap = task.feed(force, s.insert_speed_m_s)
    state.pressing = task.law.jam_counts(at_cap and ramp >= 1.0)
    return x0


def _align(task, state) -> None:
    task.law.align(task)


def _poppet_open(task, state) -> bool:
    if task.depth() < state.open_depth:
        return False
    task.result.events["poppet_open"] = {
        "time_s": task.t,
        "depth_m": task.depth(),
        "axial_force_N": task.axial_force(),
    }
    return True


def _jammed_in_the_bore(task, state) -> str | None:
    """A jam ``jam_short_of_poppet_m`` or more short of the closed poppet's face."""
    if (
        task.jammed(state.jam_depths, state.pressing)
        and task.depth() < task.port.poppet_depth_m - task.settings.jam_short_of_poppet_m
    ):
        return (
            f"jammed in the bore at depth {1000 * task.depth():.1f} mm (axial force "
            f"{task.axial_force():.1f} N)"
        )
    return None


# -- LATCH: the push held until the nozzle sits on the poppet's stop ----------------------
def _latch_start(task) -> SimpleNamespace:
    p, s = task.port, task.settings
    return SimpleNamespace(
        latched=p.poppet_depth_m + p.poppet_stroke_m - s.latch_tolerance_m, since=None, depths=[]
    )


def _hold_the_push(task, state) -> np.ndarray:
    task.law.follow_bore(task)
    return task.feed(task.settings.push_force_N, task.settings.insert_speed_m_s)[0]


def _latched(task, state) -> bool:
    """Seated for ``latch_hold_s``: deep enough by the estimate (or on the poppet's stop by
    the law's rule, :meth:`on_stop`) and pressing with at least ``latch_force_fraction`` of
    the push (more than the poppet's spring at full stroke), so the poppet is on its stop."""
    s = task.settings
    gained = depth_gained(state.depths, task.t, task.depth(), s.latch_hold_s)
    stopped = task.law.on_stop(task.depth(), state.latched, gained)
    if (
        task.depth() >= state.latched or stopped
    ) and task.axial_force() >= s.latch_force_fraction * s.push_force_N:
        state.since = task.t if state.since is None else state.since
        if task.t - state.since >= s.latch_hold_s:
            task.result.events["latched"] = {
                "time_s": task.t,
                "depth_m": task.depth(),
                "axial_force_N": task.axial_force(),
            }
            return True
    else:
        state.since = None
    return False


def _latch_timed_out(task, state, limit_s: float, name: str) -> str:
    s = task.settings
    return (
        f"{name} timed out after {limit_s:g} s: depth {1000 * task.depth():.2f} mm "
        f"(latched from {1000 * state.latched:.2f} mm), axial force "
        f"{task.axial_force():.1f} N (at least "
        f"{s.latch_force_fraction * s.push_force_N:.1f} N)"
    )


# -- DISCONNECT: release, then out along the axis ------------------------------------------
def _disconnect_start(task) -> SimpleNamespace:
    task.law.hold(task.X_WT)
    task.relax(task.settings.release_s)
    return SimpleNamespace(peak=0.0, tension=0.0)


def _out_along_the_axis(task, state) -> np.ndarray:
    return task.step_towards(task.outside_mouth(), task.settings.pull_speed_m_s)


def _track_tension(task, state) -> None:
    state.tension = -task.axial_force()
    state.peak = max(state.peak, state.tension)


def _over_tension(task, state) -> str | None:
    limit = task.settings.tension_limit_N
    if state.tension > limit:
        return f"disconnect tension {state.tension:.1f} N over the limit {limit:g} N"
    return None


def _out_of_the_port(task, state) -> bool:
    if task.depth() > -task.settings.out_of_port_m:
        return False
    task.result.events["disconnected"] = {"time_s": task.t, "peak_tension_N": state.peak}
    return True


# -- RETRACT and the abort ----------------------------------------------------------------
def _retract_start(task) -> SimpleNamespace:
    return SimpleNamespace(targets=task.retreat_targets())


def _abort_start(task) -> SimpleNamespace:
    """Leave the contact compliantly: outside the port, x0 slides onto the tip over
    ``release_s``; in it, the arm leaves the law and joint PD backs the tool out along its
    own axis (:meth:`RefuelTask.back_out_in_joint_space`), then x0 walks on out along the
    port axis, all within ``abort_pull_out_s``. The retreat's time limit counts from
    there."""
    s = task.settings
    if task.depth() <= -s.out_of_port_m:
        task.relax(s.release_s)
    else:
        task.back_out_in_joint_space()
        while task.depth() > -s.out_of_port_m:
            task.drive(task.step_towards(task.outside_mouth(), s.pull_speed_m_s))
            if task.elapsed_s() > s.abort_pull_out_s:
                raise Abort(f"could not pull out of the port in {s.abort_pull_out_s:g} s")
    task.phase_start_s = task.t
    return SimpleNamespace(targets=task.retreat_targets())


def _retreat_timed_out(task, state, limit_s: float, name: str) -> str:
    return f"the retreat did not reach its target in {limit_s:g} s"


RETREAT_CHECKS = (Update(_next_target), Guard(_retreated, DONE))

PHASE_TABLE = {
    phase.name: phase
    for phase in (
        Phase(
            "APPROACH",
            _to_approach_point,
            (Guard(_unexpected_contact, ABORT), Guard(_at_approach_point, "CONTACT")),
            on_done=_trim,
        ),
        Phase(
            "CONTACT",
            _towards_ramp,
            (
                LIMITS,
                Guard(_off_the_ramp, ABORT),
                Guard(_on_the_ramp, "SLIDE"),
                Guard(_no_slipway, ABORT),
            ),
            start=_contact_start,
        ),
        Phase(
            "SLIDE",
            _down_the_ramp,
            (
                LIMITS,
                Update(_track_surface),
                Guard(_lip_dropped, "INSERT"),
                Update(_note_progress),
                Guard(_stopped_at_lip, "INSERT"),
                Guard(_stalled, ABORT),
                Guard(_past_the_lip_search, ABORT),
            ),
            start=_slide_start,
        ),
        Phase(
            "INSERT",
            _feed_in,
            (
                LIMITS,
                Guard(_chatters, ABORT),
                Update(_follow_the_bore),
                Update(_align_past_the_mouth),
                Guard(_entered, "PUSH"),
                Update(_note_touch),
                Update(_search_after_a_jam),
            ),
            start=_insert_start,
        ),
        Phase(
            "PUSH",
            _push_on,
            (
                LIMITS,
                Update(_align),
                Guard(_poppet_open, "LATCH"),
                Guard(_jammed_in_the_bore, ABORT),
            ),
            start=_push_start,
        ),
        Phase(
            "LATCH",
            _hold_the_push,
            (LIMITS, Guard(_latched, "DISCONNECT")),
            start=_latch_start,
            timeout_reason=_latch_timed_out,
        ),
        Phase(
            "DISCONNECT",
            _out_along_the_axis,
            (
                Update(_track_tension),
                Guard(_over_tension, ABORT),
                LIMITS,
                Guard(_out_of_the_port, "RETRACT"),
            ),
            start=_disconnect_start,
        ),
        Phase("RETRACT", _retreat_step, RETREAT_CHECKS, start=_retract_start),
        Phase(
            ABORT,
            _retreat_step,
            RETREAT_CHECKS,
            start=_abort_start,
            timeout_reason=_retreat_timed_out,
        ),
    )
}

PHASES = (
    "APPROACH",
    "CONTACT",
    "SLIDE",
    "INSERT",
    "PUSH",
    "LATCH",
    "DISCONNECT",
    "RETRACT",
)  # the task's sequence, as the guards hand on from APPROACH


def depth_gained(samples: list, t: float, depth: float, window_s: float) -> float | None:
    """Append (t, depth) to ``samples`` (kept to the last two windows, in place) and return
    the depth gained since the newest sample at least ``window_s`` old; None until there is
    one."""
    samples.append((t, depth))
    old = [d for s, d in samples if s <= t - window_s]
    if not old:
        return None
    samples[:] = [(s, d) for s, d in samples if s > t - 2 * window_s]
    return depth - old[-1]
