"""The criteria runs are judged by, one definition each: the tolerances of the design checks
(:func:`forcer.organizer.results.design_checks`), the contact statics' agreement
(:mod:`forcer.organizer.statics`) and the thresholds of the thesis experiments' verdicts
(:mod:`forcer.organizer.registry`). Plain numbers, no imports: the registry reads them when
``forcer list`` starts."""

__all__ = [
    "CIRCULAR_OFFSET_MIN_M",
    "COMPLIANCE_RATIO_MAX",
    "FLAT_TILT_MIN_DEG",
    "LINEAR_Z_RATIO",
    "PASSIVE_FORCE_N",
    "STATICS_AGREEMENT",
    "STATIONARY_MAX_ERROR_M",
    "TOLERANCES",
    "percent",
]

# each comparison's criterion: the largest relative difference at which it agrees, by
# (comparison, law); None: every other law (the steady press under the 2-DOF laws is held to
# 5 %: their statics leave out the wrist's give and the plant's friction)
TOLERANCES = {
    ("steady press", "six-dof"): 0.02,
    ("steady press", None): 0.05,
    ("flat moment", None): 0.05,
    ("step response", None): 0.02,
}
FLAT_TILT_MIN_DEG = 0.1  # the flat moment is compared where the tool is held tilted this much

# the median relative difference within which a run's slow contact forces follow its law's
# statics, per force term (a moving contact is only nearly static; the passive law's wider:
# the wrist's PD compliance comes on top of its statics where the load bends the wrist)
STATICS_AGREEMENT = {"hogan": 0.08, "thesis": 0.04, "passive": 0.15}

# the thesis experiments' verdicts
STATIONARY_MAX_ERROR_M = 0.03  # Table 5.4: the largest error, X and Z, below 3 cm
LINEAR_Z_RATIO = (0.3, 3.0)  # Table 5.5: the largest Z error within 0.3-3 x 6.8 cm
CIRCULAR_OFFSET_MIN_M = 0.001  # Table 5.6: left of and above the path by at least 1 mm
COMPLIANCE_RATIO_MAX = 0.75  # 5.4.1: the printed term's active force below 0.75 x passive
PASSIVE_FORCE_N = (3.0, 30.0)  # 5.4.2: the passive mean normal force within 3-30 N


def percent(fraction: float) -> str:
    """A tolerance in words: 0.02 -> "2 %"."""
    return f"{100 * fraction:g} %"
