"""Ground truth for the sensing tests: the wrench the transducer really carries."""

import numpy as np


def transducer_wrench(arm, q_true, F_env_Tt_W=None):
    """F_So_S: the external load on the tool side of the transducer (sensor frame, about the
    sensor centre) with the tool at q_true: the sensed weight plus an environment wrench
    ``F_env_Tt_W`` applied to the tool at its tip (world axes)."""
    p = arm.payload
    R_WS = arm.fkine(q_true)[:3, :3]
    weight_W = np.array([0.0, 0.0, -p.sensed_mass_kg * arm.gravity_m_s2])
    cg_from_tip_W = R_WS @ np.array([0.0, 0.0, -p.sensed_cg_from_tip_m])
    F_Tt_W = np.concatenate([weight_W, np.cross(cg_from_tip_W, weight_W)])
    if F_env_Tt_W is not None:
        F_Tt_W = F_Tt_W + F_env_Tt_W
    force_S, moment_Tt_S = R_WS.T @ F_Tt_W[:3], R_WS.T @ F_Tt_W[3:]
    tip_from_So_S = np.array([0.0, 0.0, p.sensor_to_tip_m])
    return np.concatenate([force_S, moment_Tt_S + np.cross(tip_from_So_S, force_S)])


def random_rotation_pose(rng, arm):
    """Joint angles inside the limits (all six random)."""
    lower, upper = arm.joint_limits_rad.T
    return rng.uniform(lower, upper)
