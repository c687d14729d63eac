"""The summary's numbers by name: one catalogue of what each summary key means and the unit
it is shown in, used wherever the report shows a summary number (a run's metric table and its
raw summary, the comparison of an experiment's runs, a sweep's table and histograms), and
which keys are a run's headline numbers.

Keys are dotted paths into summary.json ("contact.normal_force_mean_N",
"criteria.peak_sensor_wrench.Mx_Nm"), as :func:`flatten` makes them. :func:`describe` gives
a key's :class:`Metric`: its name in words, the unit it is shown in and the factor from the
saved value to that unit (a tracking error saved in m is shown in mm). A key the catalogue
does not name gets a name from its own words and its unit suffix (``_N``, ``_Nm``, ``_m``,
``_s``, ``_deg`` ...), so no key is shown without a name.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import cache

__all__ = ["CATALOGUE", "Metric", "describe", "flatten", "headline_keys"]


@dataclass(frozen=True)
class Metric:
    """A summary key in words: ``name``, the ``unit`` it is shown in ("" for none) and
    ``scale``, the factor from the saved value to that unit."""

    name: str
    unit: str = ""
    scale: float = 1.0

    @property
    def label(self) -> str:
        """ "name (unit)", or the name alone."""
        return f"{self.name} ({self.unit})" if self.unit else self.name

    def shown(self, value):
        """The saved value in the shown unit (numbers, and lists of them, scaled)."""
        if isinstance(value, bool) or self.scale == 1.0:
            return value
        if isinstance(value, (int, float)):
            return value * self.scale
        if isinstance(value, list):
            return [self.shown(v) for v in value]
        return value


_MM, _PERCENT, _DEG = ("mm", 1e3), ("%", 100.0), ("deg", 180.0 / math.pi)
_AXIS = r"(?P<q>[FM][xyz])"
_PORT = r"(?:task|port_error)\."

# (regular expression over the whole key, name ({group} and {GROUP}, upper-cased, filled in
# from the match), unit, scale); the first that matches names the key
CATALOGUE = [
    # closed-loop runs, over the impedance phase
    (r"F_int_(?P<q>F[xyz])_mean_N", "interface force {q}, mean", "N", 1.0),
    (r"F_int_(?P<q>F[xyz])_peak_N", "interface force {q}, largest |{q}|", "N", 1.0),
    (r"F_int_(?P<q>M[xyz])_mean_Nm", "interface moment {q}, mean", "N m", 1.0),
    (r"F_int_(?P<q>M[xyz])_peak_Nm", "interface moment {q}, largest |{q}|", "N m", 1.0),
    (r"F_int_Fz_mean_in_contact_N", "interface force Fz, mean while in contact", "N", 1.0),
    (r"tracking_(?P<a>[xz])_mean_m", "tracking error x0 - x in {A}, mean", *_MM),
    (r"tracking_(?P<a>[xz])_rms_m", "tracking error in {A}, RMS", *_MM),
    (r"tracking_(?P<a>[xz])_max_m", "tracking error in {A}, largest", *_MM),
    (r"contact_fraction", "time in contact (|F| above 0.5 N)", *_PERCENT),
    (
        r"force_vs_virtual_penetration_N_per_m",
        "force per virtual penetration (fitted slope)",
        "N/m",
        1.0,
    ),
    (r"max_virtual_penetration_m", "largest virtual penetration of the set point", *_MM),
    (r"simulated_s", "simulated time", "s", 1.0),
    (r"impedance_control_s", "time under impedance control", "s", 1.0),
    (r"note", "note", "", 1.0),
    (r"(?:timing\.)?wall_s", "wall-clock time", "s", 1.0),
    (r"stopped", "ended on a stop", "", 1.0),
    (r"stop\.(?P<k>kind|reason|signal)", "stop: {k}", "", 1.0),
    (r"name", "name", "", 1.0),
    (r"label", "name and overrides", "", 1.0),
    (r"kind", "kind of folder", "", 1.0),
    (r"overrides", "overrides (--set)", "", 1.0),
    (r"payload", "payload", "", 1.0),
    (r"controller\.parameter_set", "controller's parameter set", "", 1.0),
    (r"(?:controller\.)?law", "control law", "", 1.0),
    (r"controller\.force_term", "force term", "", 1.0),
    (r"controller\.K_N_per_m", "stiffness K", "N/m", 1.0),
    (r"controller\.B_N_s_per_m", "damping B", "N s/m", 1.0),
    (r"controller\.M_kg", "inertia M", "kg", 1.0),
    (r"controller\.servo_period_us", "servo period", "ms", 1e-3),
    (r"controller\.deadband", "force deadband (N, N m)", "", 1.0),
    (r"plant\.parameter_set", "plant's parameter set", "", 1.0),
    (r"plant\.friction", "plant friction", "", 1.0),
    (r"plant\.scene", "scene", "", 1.0),
    # contact scenes, over the steady window
    (r"contact\.window_s", "steady window (the last of impedance control)", "s", 1.0),
    (r"contact\.normal_W", "surface normal, world axes", "", 1.0),
    (r"contact\.sign", "sign of the contact-normal force", "", 1.0),
    (r"contact\.in_contact_fraction", "time in contact over the steady window", *_PERCENT),
    (
        r"contact\.normal_force_mean_N",
        "contact-normal force over the steady window, mean",
        "N",
        1.0,
    ),
    (r"contact\.normal_force_sd_N", "contact-normal force over the steady window, sd", "N", 1.0),
    (r"contact\.predicted_normal_force_N", "steady press its law's closed form predicts", "N", 1.0),
    (r"contact\.prediction", "closed form of the steady press", "", 1.0),
    (r"contact\.relative_difference", "steady press against its closed form", *_PERCENT),
    (
        r"contact\.moment\.along_expected_mean_Nm",
        "moment on the face along K_rot theta, mean",
        "N m",
        1.0,
    ),
    (
        r"contact\.moment\.along_expected_sd_Nm",
        "moment on the face along K_rot theta, sd",
        "N m",
        1.0,
    ),
    (r"contact\.moment\.expected_size_Nm", "K_rot theta for the tool held flat", "N m", 1.0),
    (r"contact\.moment\.relative_difference", "moment on the face against K_rot theta", *_PERCENT),
    (
        r"contact\.moment\.statics_relative_difference",
        "moment on the face against K_rot e of the logged error",
        *_PERCENT,
    ),
    (r"contact\.moment\.flat_angle_deg", "tilt theta of the tool held flat", "deg", 1.0),
    (r"contact\.moment\.moment_W_mean_Nm", "moment on the face, mean, world axes", "N m", 1.0),
    (r"contact\.moment\.moment_W_sd_Nm", "moment on the face, sd, world axes", "N m", 1.0),
    (
        r"contact\.moment\.expected_flat_W_Nm",
        "K_rot theta for the tool held flat, world axes",
        "N m",
        1.0,
    ),
    (r"contact\.moment\.statics_W_Nm", "K_rot e of the logged error, world axes", "N m", 1.0),
    (
        r"contact\.moment\.flat_orientation_error_W_rad",
        "orientation error of the tool held flat, world axes",
        "rad",
        1.0,
    ),
    (r"contact\.moment\.expected", "expected moment", "", 1.0),
    # six-dof steps
    (r"step\.position\.step_m", "position step", *_MM),
    (r"step\.orientation\.step_rad", "orientation step", *_DEG),
    (
        r"step\.(?P<w>position|orientation)\.rms_deviation_fraction",
        "{w} step: RMS deviation from the designed response, of the step",
        *_PERCENT,
    ),
    (
        r"step\.(?P<w>position|orientation)\.settling_s_designed",
        "{w} step: designed 2 % settling time",
        "s",
        1.0,
    ),
    (r"step\.(?P<w>position|orientation)\.window_s", "{w} step: window compared", "s", 1.0),
    (
        r"step\.position\.largest_deviation_m",
        "position step: largest deviation from the design",
        *_MM,
    ),
    (
        r"step\.orientation\.largest_deviation_rad",
        "orientation step: largest deviation from the design",
        *_DEG,
    ),
    (
        r"step\.position\.largest_excursion_m",
        "position: largest excursion (no position step)",
        *_MM,
    ),
    (
        r"step\.orientation\.largest_excursion_rad",
        "orientation: largest excursion (no orientation step)",
        *_DEG,
    ),
    (r"step\.frame", "task frame of the step", "", 1.0),
    (r"step\.initial_error_F", "initial pose error, task frame (m, rad)", "", 1.0),
    # the refuelling task
    (r"success", "seated (poppet open, latch engaged, within the JR3's limits)", "", 1.0),
    (r"task_completed", "task completed (the task's own account)", "", 1.0),
    (r"six_dof_realisation", "six-DOF law's realisation", "", 1.0),
    (r"(?:" + _PORT + r")?elevation_error_deg", "port elevation error", "deg", 1.0),
    (r"(?:" + _PORT + r")?azimuth_error_deg", "port azimuth error", "deg", 1.0),
    (_PORT + r"port_d(?P<a>[xyz])_m", "port offset d{a}", *_MM),
    (r"criteria\.seated_depth_m", "seated depth", *_MM),
    (r"criteria\.seated_depth_required_m", "seated depth required", *_MM),
    (r"criteria\.poppet_open", "poppet open", "", 1.0),
    (r"criteria\.poppet_opened_at_axial_force_N", "axial force when the poppet opened", "N", 1.0),
    (r"criteria\.latch_engaged", "latch engaged", "", 1.0),
    (r"criteria\.within_jr3_limits", "within the JR3's limits", "", 1.0),
    (r"criteria\.peak_interface_force_N", "largest interface force |F|", "N", 1.0),
    (r"criteria\.peak_sensor_wrench\.(?P<q>F[xyz])_N", "largest sensor-frame force {q}", "N", 1.0),
    (
        r"criteria\.peak_sensor_wrench\.(?P<q>M[xyz])_Nm",
        "largest sensor-frame moment {q}",
        "N m",
        1.0,
    ),
    (r"criteria\.jr3_limits\.(?P<q>F[xyz])_N", "JR3 limit {q}", "N", 1.0),
    (r"criteria\.jr3_limits\.(?P<q>M[xyz])_Nm", "JR3 limit {q}", "N m", 1.0),
    (r"phase_time_s\.(?P<p>\w+)", "time in {p}", "s", 1.0),
    (r"force_scaling", "force scaling of the mock-up", "", 1.0),
    # sweeps
    (r"experiment", "experiment swept", "", 1.0),
    (r"trials", "trials planned", "", 1.0),
    (r"done", "trials run", "", 1.0),
    (r"success_rate", "success rate", *_PERCENT),
    (r"verdicts\.(?P<v>.+)", "trials judged {v}", "", 1.0),
    (r"failures_by_phase\.(?P<p>.+)", "failures in {p}", "", 1.0),
    (r"common_overrides", "overrides of every trial", "", 1.0),
    # force-accuracy, timing, friction-id
    (
        r"(?P<c>ready|multi)_pose_max_force_error_N",
        "largest force error after {c}-pose calibration",
        "N",
        1.0,
    ),
    (
        r"(?P<c>ready|multi)_pose_max_moment_error_Nm",
        "largest moment error after {c}-pose calibration",
        "N m",
        1.0,
    ),
    (r"multi_pose_offsets_found_deg", "encoder corrections found, joints 4-6, per run", "deg", 1.0),
    (r"noise_level_N_Nm", "noise level, 4 sd (N, N m)", "", 1.0),
    (r"rows_us\.(?P<r>.+)", "Table 5.3 row {r}, Forcer", "us", 1.0),
    (r"speed_up\.(?P<r>.+)", "Table 5.3 row {r}, speed-up over the PDP-11/73", "x", 1.0),
    (r"coefficient_update_us", "coefficient update (Parallel processor)", "us", 1.0),
    (r"full_law_us", "full law (eq. 3.20)", "us", 1.0),
    (r"mj_step_us", "one bare mj_step of the plate-press scene", "us", 1.0),
    (
        r"largest_relative_difference",
        "largest difference, identified against configured",
        *_PERCENT,
    ),
]
_COMPILED = [(re.compile(pattern), name, unit, scale) for pattern, name, unit, scale in CATALOGUE]

# unit suffixes of keys the catalogue does not name: (suffix, unit, scale), longest first
_SUFFIXES = (
    ("_N_s_per_m", "N s/m", 1.0),
    ("_N_per_m", "N/m", 1.0),
    ("_fraction", *_PERCENT),
    ("_Nm", "N m", 1.0),
    ("_mm", "mm", 1.0),
    ("_ms", "ms", 1.0),
    ("_us", "us", 1.0),
    ("_deg", "deg", 1.0),
    ("_rad", "rad", 1.0),
    ("_kg", "kg", 1.0),
    ("_N", "N", 1.0),
    ("_m", "m", 1.0),
    ("_s", "s", 1.0),
)


@cache
def describe(key: str) -> Metric:
    """The key's :class:`Metric`. The catalogue is tried on the whole key, then on its tails
    (the leading parts dropped, named in brackets: "cases.1ms.summary.F_int_Fz_peak_N" ->
    "interface force Fz, largest |Fz| (cases 1ms summary)"); a key it does not name is named
    from its own words and unit suffix."""
    parts = key.split(".")
    for start in range(len(parts)):
        tail = ".".join(parts[start:])
        for pattern, name, unit, scale in _COMPILED:
            match = pattern.fullmatch(tail)
            if match:
                groups = {k: v.replace("_", " ") for k, v in match.groupdict().items()}
                groups.update({k.upper(): v.upper() for k, v in groups.items()})
                return Metric(name.format(**groups) + _context(parts[:start]), unit, scale)
    last = parts[-1]
    for suffix, unit, scale in _SUFFIXES:
        if last.endswith(suffix) and len(last) > len(suffix):
            return Metric(
                last[: -len(suffix)].replace("_", " ") + _context(parts[:-1]), unit, scale
            )
    return Metric(last.replace("_", " ") + _context(parts[:-1]))


def _context(parts: list[str]) -> str:
    """The dropped leading parts of a key, in brackets (a nested summary's "summary" left
    out: "cases.1ms.summary" -> " (cases 1ms)")."""
    words = [p.replace("_", " ") for p in parts if p != "summary"]
    return f" ({' '.join(words)})" if words else ""


def flatten(summary: dict, prefix: str = "") -> dict:
    """The summary as {dotted key: value}: dicts (and lists of dicts, by index) opened up;
    other values, lists of numbers among them, as they are."""
    flat = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            value = {str(i): v for i, v in enumerate(value)}
        if isinstance(value, dict):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


# a run's headline numbers, by what the run is (the first of these sets whose condition holds)
_FREE_SPACE = (
    "tracking_x_rms_m",
    "tracking_z_rms_m",
    "tracking_x_max_m",
    "tracking_z_max_m",
    "tracking_x_mean_m",
    "tracking_z_mean_m",
)
_MOVING_CONTACT = (
    "F_int_Fz_mean_in_contact_N",
    "F_int_Fz_peak_N",
    "F_int_Fx_mean_N",
    "contact_fraction",
    "tracking_x_rms_m",
    "tracking_z_rms_m",
)
_STEADY_PRESS = (
    "contact.normal_force_mean_N",
    "contact.normal_force_sd_N",
    "contact.predicted_normal_force_N",
    "contact.relative_difference",
)
_FLAT_MOMENT = (
    "contact.moment.along_expected_mean_Nm",
    "contact.moment.expected_size_Nm",
    "contact.moment.relative_difference",
)
_STEP = (
    "step.position.step_m",
    "step.position.rms_deviation_fraction",
    "step.position.largest_excursion_m",
    "step.orientation.step_rad",
    "step.orientation.rms_deviation_fraction",
    "step.orientation.largest_excursion_rad",
)
_EXPERIMENT = (
    "success",
    "criteria.seated_depth_m",
    "criteria.poppet_opened_at_axial_force_N",
    "criteria.latch_engaged",
    "criteria.within_jr3_limits",
    "criteria.peak_interface_force_N",
    "ready_pose_max_force_error_N",
    "ready_pose_max_moment_error_Nm",
    "multi_pose_max_force_error_N",
    "multi_pose_max_moment_error_Nm",
    "largest_relative_difference",
    "rows_us.total",
    "simulated_s",
)
_SWEEP = ("done", "trials", "success_rate", "stopped", "wall_s")


def headline_keys(run, summary: dict) -> list[str]:
    """The keys of ``summary`` (the run's, flattened) that its metric table shows: for a
    closed-loop run by what it is (a step, a static press, with the flat-moment comparison
    where it applies, a contact along a moving path, free space), for an experiment or a
    sweep the headline numbers it has."""
    from forcer.organizer.results import comparison_applies

    keys: tuple[str, ...]
    if run.sweep_of is not None:
        keys = _SWEEP
    elif run.kind != "scenario" or run.record is None:
        keys = _EXPERIMENT
    else:
        config, nested = run.config(), run.summary
        if comparison_applies("step response", config, nested):
            keys = _STEP
        elif comparison_applies("steady press", config, nested):
            keys = _STEADY_PRESS + (
                _FLAT_MOMENT if comparison_applies("flat moment", config, nested) else ()
            )
        elif config.plant.scene.name != "free-space":
            keys = _MOVING_CONTACT
        else:
            keys = _FREE_SPACE
        keys = ("simulated_s",) + keys
    return [k for k in keys if k in summary]
