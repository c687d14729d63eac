"""Microseconds per call of every model function (median of many), with the ratio to a baseline
measured in the same run (a 4x4 numpy matrix product), so figures compare across machines.

    python3 benchmarks/model.py [--repeats 15]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import print_table

from forcer import Puma560


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()

    arm = Puma560.from_preset("thesis")
    planar = arm.planar()
    rng = np.random.default_rng(0)
    q = np.deg2rad([10.0, -110.0, 20.0, 15.0, 30.0, 45.0])
    qd = rng.normal(size=6)
    q23 = np.deg2rad([-115.0, 10.0])
    px, pz = planar.position(q23)
    tau = rng.normal(size=6)
    A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 4))

    cases = [
        ("baseline: numpy 4x4 @ 4x4", lambda: A @ B),
        ("fkine", lambda: arm.fkine(q)),
        ("jacobian", lambda: arm.jacobian(q)),
        ("link_poses (plain DH reference)", lambda: arm.link_poses(q)),
        ("inertia (Pinocchio crba)", lambda: arm.inertia(q)),
        ("gravity (Pinocchio)", lambda: arm.gravity(q)),
        ("coriolis (Pinocchio)", lambda: arm.coriolis(q, qd)),
        ("friction", lambda: arm.friction(qd)),
        ("friction_model.stribeck_torque", lambda: arm.friction_model.stribeck_torque(qd)),
        ("motors.torque_to_current", lambda: arm.motors.torque_to_current(tau)),
        ("motors.current_to_torque", lambda: arm.motors.current_to_torque(tau)),
        ("planar.position", lambda: planar.position(q23)),
        ("planar.inverse_position", lambda: planar.inverse_position(px, pz)),
        ("planar.jacobian", lambda: planar.jacobian(q23)),
        ("planar.inverse_jacobian", lambda: planar.inverse_jacobian(q23)),
        ("planar.inertia", lambda: planar.inertia(q23)),
        ("planar.gravity", lambda: planar.gravity(q23)),
        ("planar.inertia_thesis", lambda: planar.inertia_thesis(q23)),
        ("planar.gravity_thesis", lambda: planar.gravity_thesis(q23)),
    ]
    print_table(cases, args.repeats)

if __name__ == "__main__":
    main()
