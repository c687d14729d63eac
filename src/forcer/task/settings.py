"""The refuelling task's settings: every number its phases use, named with its unit, each
declared with its default, allowed range and description (:func:`forcer.config.setting`). A
run sets any of them with ``--set task.<name>=value`` (a phase's time limit with ``--set
task.timeouts_s.<PHASE>=value``); a value outside its range is refused, naming the key and the
range. docs/refuel.md describes the phases these settings belong to.

The defaults were tuned on the draws of ``forcer sweep refuel --seed 1``: seed 1 is the
development seed. The success rates docs/refuel.md reports as the evaluation come from other
seeds (7 and 3), on which nothing here was tuned.

Settings marked (2-DOF law) or (six-DOF law) are read by that law's strategy only
(forcer.task.laws); the others by both.
"""

from __future__ import annotations

from dataclasses import dataclass

from forcer.config import TomlTable, load_section, setting, subsection
from forcer.errors import ConfigError
from forcer.task.phases import PHASES

__all__ = ["TIMED_PHASES", "PhaseTimeouts", "RefuelSettings", "load_settings"]

# the phases with a time limit: the task's sequence and the safe abort's retreat
TIMED_PHASES = (*PHASES, "ABORT")


@dataclass(frozen=True)
class PhaseTimeouts:
    """Each phase's time limit (s); ABORT's is the retreat's, from where the nozzle is out of
    the port."""

    APPROACH: float = setting(12.0, unit="s", low=0.1, high=600.0, doc="APPROACH's time limit")
    CONTACT: float = setting(8.0, unit="s", low=0.1, high=600.0, doc="CONTACT's time limit")
    SLIDE: float = setting(20.0, unit="s", low=0.1, high=600.0, doc="SLIDE's time limit")
    INSERT: float = setting(30.0, unit="s", low=0.1, high=600.0, doc="INSERT's time limit")
    PUSH: float = setting(8.0, unit="s", low=0.1, high=600.0, doc="PUSH's time limit")
    LATCH: float = setting(4.0, unit="s", low=0.1, high=600.0, doc="LATCH's time limit")
    DISCONNECT: float = setting(10.0, unit="s", low=0.1, high=600.0, doc="DISCONNECT's time limit")
    RETRACT: float = setting(12.0, unit="s", low=0.1, high=600.0, doc="RETRACT's time limit")
    ABORT: float = setting(30.0, unit="s", low=0.1, high=600.0, doc="ABORT's time limit")

    def limit_s(self, phase: str) -> float:
        """The time limit of ``phase`` (one of :data:`TIMED_PHASES`)."""
        if phase not in TIMED_PHASES:
            raise ConfigError(f"{phase!r} is not a timed phase; allowed: {', '.join(TIMED_PHASES)}")
        return float(getattr(self, phase))


@dataclass(frozen=True)
class RefuelSettings:
    """The task's settings (the ``task.`` keys of a refuel run). Build it with
    :func:`load_settings`."""

    # -- every phase
    chunk_cycles: int = setting(5, low=1, high=1000, doc="servo cycles between two guard checks")
    free_speed_m_s: float = setting(
        0.08,
        unit="m/s",
        low=0.001,
        high=0.5,
        doc="set-point speed in free space (APPROACH, RETRACT, the abort's retreat)",
    )
    force_limit_N: float = setting(
        150.0, unit="N", low=1.0, high=500.0, doc="abort past this interface force magnitude"
    )
    moment_limit_Nm: float = setting(
        7.0,
        unit="N m",
        low=0.1,
        high=50.0,
        doc="abort past this moment at the sensor (its largest "
        "component in the sensor's axes; the JR3's limit is 8.473"
        " N m)",
    )

    # -- APPROACH: a straight line to the approach point above the ramp
    standoff_m: float = setting(
        0.03,
        unit="m",
        low=0.005,
        high=0.2,
        doc="the approach point's height above the ramp (along its normal) ...",
    )
    contact_up_ramp_m: float = setting(
        0.15, unit="m", low=0.02, high=0.5, doc="... and its distance up the ramp from the lip"
    )
    approach_tolerance_m: float = setting(
        0.03,
        unit="m",
        low=0.0005,
        high=0.1,
        doc="APPROACH ends with the tip this close to the approach point",
    )
    approach_force_limit_N: float = setting(
        13.0,
        unit="N",
        low=1.0,
        high=100.0,
        doc="abort on a force past this in free space (unexpected contact)",
    )
    trim_rounds: int = setting(
        3,
        low=1,
        high=10,
        doc="(six-DOF law) at the approach point the held orientation is "
        "trimmed this many times ...",
    )
    trim_settle_s: float = setting(
        0.4, unit="s", low=0.0, high=5.0, doc="... the arm settling this long before each trim"
    )

    # -- CONTACT: a guarded move onto the ramp along its inward normal
    contact_speed_m_s: float = setting(
        0.015, unit="m/s", low=0.001, high=0.1, doc="the move's speed"
    )
    contact_force_N: float = setting(
        4.0, unit="N", low=0.5, high=50.0, doc="CONTACT ends at this normal force"
    )
    contact_search_m: float = setting(
        0.04,
        unit="m",
        low=0.005,
        high=0.2,
        doc="abort with no contact this far past the expected surface",
    )
    contact_band_m: float = setting(
        0.012,
        unit="m",
        low=0.001,
        high=0.1,
        doc="abort on a contact more than this off the expected "
        "surface (a wall's edge, the platform)",
    )

    # -- SLIDE: down the ramp under a normal force to the lip, found by touch
    slide_force_N: float = setting(
        5.0,
        unit="N",
        low=0.5,
        high=50.0,
        doc="the normal force held (an integral on x0's depth below the surface)",
    )
    slide_speed_m_s: float = setting(
        0.03, unit="m/s", low=0.001, high=0.2, doc="the speed down the ramp ..."
    )
    lip_zone_m: float = setting(
        0.025, unit="m", low=0.0, high=0.1, doc="... and within this of the estimated lip ..."
    )
    lip_speed_m_s: float = setting(0.008, unit="m/s", low=0.001, high=0.2, doc="... this speed")
    slide_press_limit_m: float = setting(
        0.1, unit="m", low=0.001, high=0.5, doc="x0's depth below the surface at most"
    )
    lip_drop_m: float = setting(
        0.0015,
        unit="m",
        low=0.0005,
        high=0.01,
        doc="the lip is found when the rim point drops this far below the surface it slid on ...",
    )
    lip_stop_s: float = setting(
        0.5,
        unit="s",
        low=0.05,
        high=10.0,
        doc="... or the nozzle stops this long within lip_zone_m (its face on the port's rim)",
    )
    slide_progress_m: float = setting(
        0.002,
        unit="m",
        low=0.0001,
        high=0.05,
        doc="the nozzle is moving while it gains this much down the ramp ...",
    )
    slide_stall_s: float = setting(
        2.0,
        unit="s",
        low=0.1,
        high=20.0,
        doc="... abort when it has not for this long (stalled on the slipway)",
    )
    lip_search_m: float = setting(
        0.015,
        unit="m",
        low=0.0,
        high=0.05,
        doc="abort with no lip found this far past the estimated one",
    )

    # -- INSERT: along the estimated axis into the bore under a light axial force
    insert_force_N: float = setting(
        12.0,
        unit="N",
        low=0.5,
        high=100.0,
        doc="the axial force asked for, at most (x0 leads the tip by no more)",
    )
    insert_speed_m_s: float = setting(
        0.03,
        unit="m/s",
        low=0.001,
        high=0.2,
        doc="the feed speed (also PUSH's, LATCH's and the search moves')",
    )
    mouth_speed_m_s: float = setting(
        0.01,
        unit="m/s",
        low=0.001,
        high=0.2,
        doc="(six-DOF law) the feed speed until the nozzle is entered_depth_m deep",
    )
    entered_depth_m: float = setting(
        0.003,
        unit="m",
        low=0.0,
        high=0.05,
        doc="(six-DOF law) past this depth the nozzle is in the bore: the estimate follows the tip",
    )
    entry_depth_m: float = setting(
        0.025, unit="m", low=0.002, high=0.1, doc="INSERT ends at this depth"
    )
    jam_window_s: float = setting(
        0.3,
        unit="s",
        low=0.05,
        high=5.0,
        doc="a jam: less than jam_progress_m gained over this window (INSERT, PUSH) ...",
    )
    jam_progress_m: float = setting(
        0.002,
        unit="m",
        low=0.0,
        high=0.01,
        doc="... while the force asked for counts (six-DOF law: x0 at its force cap)",
    )
    chatter_depth_m: float = setting(
        0.005,
        unit="m",
        low=0.0,
        high=0.05,
        doc="the chatter guard watches the nozzle at the mouth, less deep than this:",
    )
    chatter_step_N: float = setting(
        12.0,
        unit="N",
        low=1.0,
        high=200.0,
        doc="abort when the axial force jumps by more than this between two checks ...",
    )
    chatter_steps: int = setting(3, low=1, high=50, doc="... this many times ...")
    chatter_window_chunks: int = setting(10, low=1, high=100, doc="... within this many chunks")
    touch_force_N: float = setting(
        1.0,
        unit="N",
        low=0.01,
        high=50.0,
        doc="(six-DOF law) a touch point is read from the contact "
        "moment only under this axial push or more",
    )
    search_back_off_m: float = setting(
        0.004,
        unit="m",
        low=0.0,
        high=0.05,
        doc="after a jam the nozzle backs off this far along the axis, then moves across ...",
    )
    search_move_s: float = setting(
        0.3, unit="s", low=0.01, high=5.0, doc="... each of the two moves taking this long"
    )
    search_offsets_m: tuple = setting(
        (0.001, -0.001, 0.002, -0.002),
        unit="m",
        low=-0.01,
        high=0.01,
        max_length=20,
        doc="(2-DOF law) the shifts across the axis (along the "
        "bore's down) tried after each jam, in order",
    )
    search_step_m: float = setting(
        0.002,
        unit="m",
        low=0.0001,
        high=0.01,
        doc="(six-DOF law) the first step away from the touch, halved "
        "when the move turns back, doubled back up to this while it"
        " goes on",
    )
    search_off_axis_m: float = setting(
        0.002,
        unit="m",
        low=0.0,
        high=0.02,
        doc="(six-DOF law) a touch this far off the axis along a "
        "direction moves the estimate along that direction",
    )
    search_steps: int = setting(
        16, low=0, high=50, doc="(six-DOF law) abort after this many steps ..."
    )
    search_range_m: float = setting(
        0.016,
        unit="m",
        low=0.0,
        high=0.05,
        doc="(six-DOF law) ... or this far across from where the search started",
    )
    search_height_m: float = setting(
        0.002,
        unit="m",
        low=0.0,
        high=0.02,
        doc="(six-DOF law) the search's reach along the bore's down "
        "in all (the slide fixed the height)",
    )
    align_depth_m: float = setting(
        0.005,
        unit="m",
        low=0.0,
        high=0.05,
        doc="(six-DOF law) INSERT turns the nozzle past this depth (and PUSH always):",
    )
    align_gain_rad_per_Nm_s: float = setting(
        0.25,
        unit="rad/(N m s)",
        low=0.0,
        high=10.0,
        doc="(six-DOF law) the held orientation turns at this"
        " gain times the moment across the nozzle about "
        "the mouth (0: off) ...",
    )
    align_rate_deg_s: float = setting(
        20.0, unit="deg/s", low=0.1, high=90.0, doc="(six-DOF law) ... at most this fast ..."
    )
    align_limit_deg: float = setting(
        8.0,
        unit="deg",
        low=0.0,
        high=20.0,
        doc="(six-DOF law) ... and at most this far from where it first turned",
    )

    # -- PUSH: the axial force ramps up and opens the poppet
    push_force_N: float = setting(
        60.0,
        unit="N",
        low=1.0,
        high=200.0,
        doc="PUSH's and LATCH's axial force (the poppet needs 40 + 1500 "
        "N/m x 9 mm = 53.5 N at full stroke) ...",
    )
    push_ramp_s: float = setting(
        1.0, unit="s", low=0.0, high=10.0, doc="... reached from insert_force_N over this time"
    )
    poppet_open_past_m: float = setting(
        0.002, unit="m", low=0.0, high=0.02, doc="PUSH ends this far past the closed poppet's face"
    )
    jam_short_of_poppet_m: float = setting(
        0.002,
        unit="m",
        low=0.0,
        high=0.05,
        doc="a jam aborts PUSH only this far or more short of the poppet's face",
    )

    # -- LATCH: the push held until the nozzle sits on the poppet's stop
    latch_tolerance_m: float = setting(
        0.0015,
        unit="m",
        low=0.0,
        high=0.01,
        doc="the latch counts as engaged within this of the poppet's full stroke ...",
    )
    latch_force_fraction: float = setting(
        0.85,
        low=0.1,
        high=1.0,
        doc="... with the axial force at this fraction of push_force_N or more ...",
    )
    latch_hold_s: float = setting(0.3, unit="s", low=0.0, high=5.0, doc="... for this long")
    latch_slack_m: float = setting(
        0.006,
        unit="m",
        low=0.0,
        high=0.02,
        doc="(six-DOF law) a nozzle this far short of that depth by the"
        " estimate counts as on the stop ...",
    )
    latch_still_m: float = setting(
        0.0002,
        unit="m",
        low=0.0,
        high=0.005,
        doc="(six-DOF law) ... when it gained less than this over latch_hold_s with the full push",
    )

    # -- DISCONNECT: release, pull out along the axis
    release_s: float = setting(
        0.5,
        unit="s",
        low=0.0,
        high=5.0,
        doc="the push let go over this time (also the abort's outside the port)",
    )
    pull_speed_m_s: float = setting(
        0.03,
        unit="m/s",
        low=0.001,
        high=0.2,
        doc="the speed out of the port (also the abort's back-out)",
    )
    pull_out_to_m: float = setting(
        0.02,
        unit="m",
        low=0.001,
        high=0.1,
        doc="the pull-out's target this far outside the mouth (also the abort's back-out)",
    )
    out_of_port_m: float = setting(
        0.01,
        unit="m",
        low=0.001,
        high=0.1,
        doc="the nozzle is out of the port this far outside the mouth",
    )
    tension_limit_N: float = setting(
        200.0,
        unit="N",
        low=1.0,
        high=2000.0,
        doc="abort past this pull-out tension (the scaled 500 lbf: "
        "the mock-up's 40 N poppet for 100 lbf, x 5)",
    )

    # -- RETRACT (and the abort's retreat): lift off the ramp, back to the approach point, to
    # the start
    retreat_lift_m: float = setting(
        0.03, unit="m", low=0.005, high=0.2, doc="the lift along the ramp's normal"
    )
    retreat_tolerance_m: float = setting(
        0.06,
        unit="m",
        low=0.001,
        high=0.2,
        doc="each target counts as reached with the tip this close",
    )

    # -- the safe abort
    back_out_settle_s: float = setting(
        0.2,
        unit="s",
        low=0.0,
        high=5.0,
        doc="in the port: the joint-PD back-out along the tool's axis settles this long",
    )
    abort_pull_out_s: float = setting(
        20.0,
        unit="s",
        low=0.1,
        high=600.0,
        doc="the back-out and pull-out out of the port take at most this long",
    )

    timeouts_s: PhaseTimeouts = subsection(PhaseTimeouts)


def load_settings(values: dict | None = None, source: str = "task settings") -> RefuelSettings:
    """The defaults with ``values`` ({key: value}, keys as ``push_force_N`` or
    ``timeouts_s.PUSH``) in their place, each checked against its range (ConfigError naming
    ``source``, the key ``task.<key>`` and what is allowed)."""
    data: dict = {}
    for key, value in (values or {}).items():
        node = data
        *parents, name = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[name] = value
    return load_section(RefuelSettings, TomlTable(data, source, "task"))
