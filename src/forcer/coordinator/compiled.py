"""The compiled implementation of the cycle contract (:mod:`forcer.coordinator.state`):
``forcer._core.Cycle`` (cpp/coordinator/cycle.cpp) made from the controller's model, as the
Python reference :class:`~forcer.coordinator.reference.ReferenceCycle` is: the rigid-body
model read from the Pinocchio model the Python path uses (no second copy of a number), the
links 2-3 closed forms from its :class:`~forcer.model.planar.PlanarArm`. Its constants,
state, inputs and outputs are the compiled twins of the dataclasses, field for field.

:func:`recorded_inputs` turns a recorded run into the per-cycle arrays of
``forcer._core.run_recorded`` (the cycle alone over recorded inputs, for tests and
benchmarks).
"""

from __future__ import annotations

import numpy as np

from forcer.errors import ConfigError

__all__ = ["PLANAR_FIELDS", "compiled_cycle", "recorded_inputs"]

PLANAR_FIELDS = (
    "a2",
    "a3",
    "d64",
    "g",
    "psi",
    "m2",
    "x2c",
    "y2c",
    "I2_axis",
    "armature2",
    "m3",
    "x3c",
    "z3c",
    "I3_axis",
    "armature3",
)


def compiled_cycle(core_module, model, planar):
    """A ``core_module.Cycle`` (forcer._core) with ``model``'s rigid body (a
    :class:`~forcer.model.puma560.Puma560`) and ``planar``'s closed forms."""
    cycle = core_module.Cycle()
    dynamics = model.dynamics
    pin_model = dynamics.model
    frame = pin_model.frames[dynamics.tool_frame_id]
    if pin_model.njoints != 7 or frame.parentJoint != 6:
        raise ConfigError(
            "the compiled servo cycle needs the six-joint arm with the tool on joint 6"
        )
    for i in range(1, 7):
        inertia = pin_model.inertias[i]
        cycle.add_joint(
            pin_model.jointPlacements[i].homogeneous, inertia.mass, inertia.lever, inertia.inertia
        )
    cycle.set_tool(
        frame.placement.homogeneous,
        pin_model.gravity.linear,
        np.asarray(pin_model.armature, dtype=float),
    )
    numbers = core_module.Planar()
    for name in PLANAR_FIELDS:
        setattr(numbers, name, getattr(planar, name))
    cycle.set_planar(numbers)
    return cycle


def recorded_inputs(
    core_module, recording, answers, set_points, clock, n_cycles: int, first_tick: int = 0
) -> dict:
    """The per-cycle input arrays of ``core_module.run_recorded`` from a recording of one
    ``run_impedance`` call from its start (:class:`~forcer.hardware.replay.RecordingArm`:
    the call's first encoder reading, then one a cycle; a force read on each force tick),
    the Parallel processor's answers (:class:`~forcer.hardware.replay.RecordingParallel`,
    one a cycle; none under the full and six-DOF laws) and the call's set points (an
    :class:`~forcer.control.trajectory.Interpolator` at the call's start, not advanced): q
    (n, 6), packet_in (n,), packets (n, 11), coefficients (n, 14), ages (n,), x0_xz and v0_xz
    (n, 2); and q_hold_rad, the pose the PD joints hold (the first reading)."""
    reads = iter(recording.force_reads)
    packet_in = np.zeros(n_cycles, dtype=np.int32)
    packets = np.zeros((n_cycles, 11), dtype=np.uint16)
    for k in range(n_cycles):
        if clock.is_force_tick(first_tick + k):
            read = next(reads)
            if isinstance(read, np.ndarray):
                packet_in[k], packets[k] = 1, read  # PACKET_IN: a packet
            else:
                packet_in[k] = 2  # a hardware fault
    coefficients = np.zeros((n_cycles, 14))
    ages = np.zeros(n_cycles, dtype=np.int32)
    if answers:
        coefficients[:] = [vector for _, vector, _ in answers[:n_cycles]]
        ages[:] = [age for _, _, age in answers[:n_cycles]]
    x0, v0, _ = set_points.block(n_cycles)
    return {
        "q": np.array(recording.encoders[1 : n_cycles + 1]),
        "packet_in": packet_in,
        "packets": packets,
        "coefficients": coefficients,
        "ages": ages,
        "x0_xz": x0,
        "v0_xz": v0,
        "q_hold_rad": np.array(recording.encoders[0]),
    }
