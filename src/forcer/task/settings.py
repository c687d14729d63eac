"""The refuelling task's settings: every number its phases use, named with its unit. Their
defaults and allowed ranges are in one task file, ``forcer/data/tasks/refuel-task.toml``
(read and checked like a run file: an unknown, missing or out-of-range entry is refused with
the file and the key path); a run's own values (``--set task.<name>=value``) are checked
against those ranges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from forcer.config import TomlTable, load_toml
from forcer.errors import ConfigError

__all__ = ["SETTINGS_FILE", "TIMED_PHASES", "RefuelSettings", "Range", "load_settings",
           "setting_ranges"]

SETTINGS_FILE = Path(str(resources.files("forcer.data") / "tasks" / "refuel-task.toml"))
# the phases with a time limit: the task's sequence and the safe abort's retreat
TIMED_PHASES = ("APPROACH", "CONTACT", "SLIDE", "INSERT", "PUSH", "LATCH", "DISCONNECT",
                "RETRACT", "ABORT")


@dataclass(frozen=True)
class RefuelSettings:
    """The task's settings, as ``refuel-task.toml`` describes each (what it is, its default
    and range). ``timeouts_s`` maps each phase of :data:`TIMED_PHASES` to its time limit.
    Build it with :func:`load_settings`."""

    chunk_cycles: int
    free_speed_m_s: float
    force_limit_N: float
    moment_limit_Nm: float
    standoff_m: float
    contact_up_ramp_m: float
    approach_tolerance_m: float
    approach_force_limit_N: float
    trim_rounds: int
    trim_settle_s: float
    contact_speed_m_s: float
    contact_force_N: float
    contact_search_m: float
    contact_band_m: float
    slide_force_N: float
    slide_speed_m_s: float
    lip_zone_m: float
    lip_speed_m_s: float
    slide_press_limit_m: float
    lip_drop_m: float
    lip_stop_s: float
    slide_progress_m: float
    slide_stall_s: float
    lip_search_m: float
    insert_force_N: float
    insert_speed_m_s: float
    mouth_speed_m_s: float
    entered_depth_m: float
    entry_depth_m: float
    jam_window_s: float
    jam_progress_m: float
    chatter_depth_m: float
    chatter_step_N: float
    chatter_steps: int
    chatter_window_chunks: int
    touch_force_N: float
    search_back_off_m: float
    search_move_s: float
    search_offsets_m: tuple
    search_step_m: float
    search_off_axis_m: float
    search_steps: int
    search_range_m: float
    search_height_m: float
    align_depth_m: float
    align_gain_rad_per_Nm_s: float
    align_rate_deg_s: float
    align_limit_deg: float
    push_force_N: float
    push_ramp_s: float
    poppet_open_past_m: float
    jam_short_of_poppet_m: float
    latch_tolerance_m: float
    latch_force_fraction: float
    latch_hold_s: float
    latch_slack_m: float
    latch_still_m: float
    release_s: float
    pull_speed_m_s: float
    pull_out_to_m: float
    out_of_port_m: float
    tension_limit_N: float
    retreat_lift_m: float
    retreat_tolerance_m: float
    back_out_settle_s: float
    abort_pull_out_s: float
    timeouts_s: dict


@dataclass(frozen=True)
class Range:
    """One setting's allowed values, both ends included: a number (``whole``: an integer) in
    [low, high], or a list of at most ``max_length`` such numbers."""

    default: object
    low: float
    high: float
    whole: bool = False
    max_length: int | None = None

    def check(self, key: str, value):
        """``value`` as the setting ``task.<key>`` holds it; ConfigError naming the key and
        what is allowed if it is not allowed."""
        if self.max_length is not None:
            if not isinstance(value, (list, tuple)) or len(value) > self.max_length or not all(
                    _is_number(v) and self.low <= v <= self.high for v in value):
                raise ConfigError(f"task.{key} = {value!r} is not allowed; allowed: a list of "
                                  f"at most {self.max_length} numbers, each in "
                                  f"[{self.low:g}, {self.high:g}]")
            return tuple(float(v) for v in value)
        if not _is_number(value) or (self.whole and value != int(value)) or \
                not self.low <= value <= self.high:
            raise ConfigError(f"task.{key} = {value!r} is not allowed; allowed: "
                              f"{'a whole number' if self.whole else 'a number'} in "
                              f"[{self.low:g}, {self.high:g}]")
        return int(value) if self.whole else float(value)


def _is_number(value) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _read_range(t: TomlTable) -> Range:
    """One entry of the settings file: ``{ default = ..., range = [low, high] }``, and
    ``max_length`` for a list."""
    low, high = t.vector("range", 2)
    if low > high:
        raise t.error("range", f"[{low:g}, {high:g}] is empty; allowed: low <= high")
    raw = t.raw.get("default")
    if isinstance(raw, list):
        max_length = t.integer("max_length", low=1, high=1000)
        default = tuple(t.vector("default", len(raw), low=low, high=high).tolist())
        if len(default) > max_length:
            raise t.error("default", f"has {len(default)} values; allowed: at most "
                                     f"{max_length}")
        spec = Range(default, low, high, max_length=max_length)
    elif isinstance(raw, int) and not isinstance(raw, bool):
        spec = Range(t.integer("default", low=math.ceil(low), high=math.floor(high)), low, high,
                     whole=True)
    else:
        spec = Range(t.number("default", low=low, high=high), low, high)
    t.finish()
    return spec


@lru_cache(maxsize=4)
def setting_ranges(path: Path = SETTINGS_FILE) -> dict[str, Range]:
    """Every setting's range by its key (``push_force_N``, ``timeouts_s.PUSH``), read from
    the settings file; ConfigError naming the file and the key path for an entry that is
    missing, unknown or not of the form."""
    t = load_toml(path)
    names = [f.name for f in fields(RefuelSettings) if f.name != "timeouts_s"]
    ranges = {name: _read_range(t.table(name)) for name in names}
    timeouts = t.table("timeouts_s")
    ranges.update({f"timeouts_s.{phase}": _read_range(timeouts.table(phase))
                   for phase in TIMED_PHASES})
    timeouts.finish()
    t.finish()
    return ranges


def load_settings(values=None, path: Path = SETTINGS_FILE) -> RefuelSettings:
    """The settings file's defaults with ``values`` ({key: value}, keys as in
    :func:`setting_ranges`) in their place, each checked against its range."""
    ranges = setting_ranges(path)
    chosen: dict[str, Any] = {key: spec.default for key, spec in ranges.items()}
    for key, value in (values or {}).items():
        if key not in ranges:
            if key.startswith("timeouts_s."):
                raise ConfigError(f"task.{key} is not a phase; allowed: "
                                  f"{', '.join(TIMED_PHASES)}")
            raise ConfigError(f"task.{key} is not a task setting; allowed: "
                              + ", ".join(f"task.{k}" for k in ranges))
        chosen[key] = ranges[key].check(key, value)
    timeouts = {phase: chosen.pop(f"timeouts_s.{phase}") for phase in TIMED_PHASES}
    return RefuelSettings(**chosen, timeouts_s=timeouts)
