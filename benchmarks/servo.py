"""Microseconds per servo cycle and per piece of it, beside the thesis's PDP-11/73 (Table 5.3)
as speed-up ratios, and the servo cycle's cost in bare ``mj_step`` calls of the same scene
measured in the same run (goal: at most 5 steps' worth).

    python3 benchmarks/servo.py [--repeats 15]

The servo runs against a stand-in arm that answers at once (fixed encoders and a fixed force
packet), so the figures are the coordinator's own work, without the plant.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
from timing import median_us

from forcer.control.impedance import full_law_torque, impedance_coefficients, simplified_law_torque
from forcer.control.trajectory import Interpolator, SetPointTable
from forcer.hardware.interface import ArmInterface
from forcer.hardware.sim.arm import SimulatedArm
from forcer.organizer.runner import build
from forcer.organizer.scenario import load_run_config
from forcer.sensing import decode_packet, encode_packet

TABLE_5_3_MS = {"basic law": 7.50, "interpolation": 0.70, "force calculations": 1.40,
                "overhead": 0.25, "total": 9.85}


class InstantArm(ArmInterface):
    """Answers every call at once: the servo's own cost, without a plant."""

    def __init__(self, q, packet, interrupt_us):
        self.q, self.packet, self._interrupt = q, packet, interrupt_us

    interrupt_period_us = property(lambda self: self._interrupt)
    time_us = property(lambda self: 0)
    stopped = property(lambda self: None)

    def wait_for_interrupt(self):
        return 0

    def read_encoders(self):
        return self.q.copy()

    def write_currents(self, current_A):
        pass

    def read_force_packet(self):
        return self.packet

    def stop_arm(self, reason):
        pass

    def power_off(self):
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    config = load_run_config("plate-press")
    servo, interpolator, _, start_q = build(config)
    counts = np.array([10, -20, -300, 5, 2, 1])
    servo.hw = InstantArm(start_q, encode_packet(counts, np.zeros(6, bool), 1),
                          config.interrupt_us)
    servo.parallel.prime(0, start_q[1:3])
    model, planar, gains = servo.model, servo.planar, config.gains
    q23, qd23 = start_q[1:3], np.array([0.01, -0.02])
    c = impedance_coefficients(planar, q23, gains)
    x, x0, F = planar.position(q23), planar.position(q23) + 0.01, np.array([1.0, -5.0])
    long_table = Interpolator(SetPointTable(np.zeros((1000, 2))), 19)
    packet = servo.hw.packet

    def basic_law():
        tau = servo.config.joint_pd.torque(start_q, start_q, np.zeros(6)) + model.gravity(start_q)
        tau[1:3] = simplified_law_torque(c, gains, x0, x, qd23, F)
        return model.motors.torque_to_current(tau)

    def force_calculations():
        reading = decode_packet(packet)
        return servo.pipeline.interface_force(reading.counts, start_q, reading.saturated)

    def servo_cycle():
        servo.run_impedance(interpolator, 1)

    pieces = {
        "basic law": median_us(basic_law, args.repeats),
        "interpolation": median_us(long_table.next, args.repeats),
        "force calculations": median_us(force_calculations, args.repeats),
        "total": median_us(servo_cycle, args.repeats),
    }
    pieces["overhead"] = max(pieces["total"] - pieces["basic law"] - pieces["interpolation"]
                             - pieces["force calculations"], 0.0)
    coefficient_update = median_us(lambda: impedance_coefficients(planar, q23, gains),
                                   args.repeats)
    full_law = median_us(lambda: full_law_torque(planar, q23, qd23, gains, x0, np.zeros(2), F),
                         args.repeats)
    sim = SimulatedArm.build(plant_set="thesis", scene=servo_scene(config), friction="none",
                             q0=start_q)
    step = median_us(lambda: mujoco.mj_step(sim.plant.model, sim.plant.data), args.repeats)

    print(f"{'Table 5.3 row':22s} {'thesis ms':>10s} {'Forcer us':>10s} {'speed-up':>9s}")
    for row in ("basic law", "interpolation", "force calculations", "overhead", "total"):
        us = pieces[row]
        ratio = TABLE_5_3_MS[row] * 1000 / us if us > 0 else float("inf")
        print(f"{row:22s} {TABLE_5_3_MS[row]:10.2f} {us:10.1f} {ratio:8.0f}x")
    print(f"\ncoefficient update (Parallel processor): {coefficient_update:.1f} us")
    print(f"full law (eq. 3.20) torques: {full_law:.1f} us")
    print(f"bare mj_step of the plate-press scene: {step:.1f} us; one servo cycle costs "
          f"{pieces['total'] / step:.1f} steps (goal: at most 5)")


def servo_scene(config):
    from forcer.hardware.sim.scenes import Scene

    return Scene.make(config.scene, **config.scene_params)


if __name__ == "__main__":
    main()
