"""Steps per second of the simulated plant behind the arm interface, with and without contact,
against bare ``mj_step`` on the same model in the same run (goal: overhead at most 1.3x).

    python3 benchmarks/plant.py [--seconds 3]

"interface" is what a coordinator does every interrupt: write currents, wait for the
interrupt (the plant steps, the JR3 latches on its cycle), read the encoders, and read the
force packet on the force ticks the coordinator's clock sets (``Clock.force_servo_periods``:
every second interrupt at 7 ms with the JR3's 10 ms cycle, as IMPSER2 version 3.0 did; every
tenth at 1 ms). It is timed at a 1 ms interrupt (one plant step per call, the worst case) and
at the thesis's 7 ms. "bare" is one mj_step per Python call on a second arm settled the same way
(held at the pose, on the plate in the contact case), so both time the same physics. The two alternate in ten short blocks per case and the median
ratio is printed.

This is the Python arm interface (the per-cycle path: the Python backend, and any wrapped
arm). On the compiled backend the plain simulated arm's devices run in C++ inside the closed
loop (cpp/chunk.cpp): the last row is that whole loop at 7 ms interrupts (the 14 ms servo of
benchmarks/loop.py, devices, servo cycle and history together) against bare mj_step, as an
overhead (bare over loop).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from loop import CASES, loop_ratio
from timing import bare_steps_per_s

from forcer import Puma560
from forcer.coordinator.clock import Clock
from forcer.hardware.sim.arm import SimulatedArm
from forcer.hardware.sim.scenes import Scene

POSE = np.deg2rad([0.0, -115.0, 0.0, 0.0, 0.0, 0.0])


def _arm(scene: Scene, interrupt_us: int) -> SimulatedArm:
    return SimulatedArm.build(plant_set="corke-1994", scene=scene, friction="stiction", q0=POSE,
                              interrupt_period_us=interrupt_us)


BLOCKS = 10           # alternating bare / interface blocks per case (the median ratio is shown)
KP_NM_PER_RAD = np.array([300.0, 300.0, 300.0, 30.0, 30.0, 30.0])


def _interface_steps_per_s(arm: SimulatedArm, hold_Nm: np.ndarray, seconds: float) -> float:
    """A coordinator's minimum: gravity plus a stiff joint spring, as currents, each interrupt."""
    per_interrupt = arm.interrupt_period_us // arm.plant.timestep_us
    clock = Clock(arm.plant.timestep_us, arm.interrupt_period_us, arm.interrupt_period_us, 1,
                  arm.sensor.spec.cycle_us)
    force_every = clock.force_servo_periods
    to_current = arm.motors.torque_to_current
    q = arm.read_encoders()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(100):
            arm.write_currents(to_current(hold_Nm + KP_NM_PER_RAD * (POSE - q)))
            interrupts = arm.wait_for_interrupt()
            q = arm.read_encoders()
            if interrupts % force_every == 0:      # a force tick: a new sample is there
                arm.read_force_packet()
        calls += 100
    return calls * per_interrupt / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0,
                        help="time per case and side, split into alternating blocks")
    args = parser.parse_args()
    model = Puma560.from_preset("corke-1994")
    tip = model.fkine(POSE)[:3, 3]
    scenes = {
        "free space": Scene.make("free-space"),
        "contact (tool on the plate)": Scene.make("aluminium-platform", height_m=tip[2] + 0.0005,
                                                 centre_x_m=tip[0]),
    }
    hold = model.gravity(POSE)
    print(f"{'case':30s} {'interrupt':>9s} {'bare steps/s':>13s} {'interface':>11s} {'overhead':>9s}")
    for label, scene in scenes.items():
        for interrupt_us in (1000, 7000):
            arm = _arm(scene, interrupt_us)
            _interface_steps_per_s(arm, hold, 0.2)        # settle onto the plate
            contacts = arm.plant.data.ncon
            # bare steps from the same settled state, the last currents held (a fresh arm with
            # no currents would fall onto its joint limits and time different physics)
            settled = _arm(scene, interrupt_us)
            _interface_steps_per_s(settled, hold, 0.2)
            # alternate short blocks of each, so a change in the machine's speed during the
            # measurement (other processes, clock scaling) reaches both alike
            pairs = [(bare_steps_per_s(settled.plant.model, settled.plant.data, block),
                      _interface_steps_per_s(arm, hold, block))
                     for block in [args.seconds / BLOCKS] * BLOCKS]
            bare, through = (float(np.median(v)) for v in zip(*pairs))
            ratio = float(np.median([b / t for b, t in pairs]))
            print(f"{label:30s} {interrupt_us / 1000:7.0f}ms {bare:13.0f} {through:11.0f} "
                  f"{ratio:8.2f}x   (contacts: {contacts})")
    # the default (compiled) backend does not call this interface every interrupt: its loop
    # in C++ does the devices' work there, with the servo cycle and the history as well
    bare, through, ratio, contacts, _, _ = loop_ratio(CASES["14 ms"], "compiled, loop in C++",
                                                   args.seconds)
    print(f"{'the compiled backend (loop.py)':30s} {7:7.0f}ms {bare:13.0f} {through:11.0f} "
          f"{1 / ratio:8.2f}x   (contacts: {contacts}; the devices, the 14 ms servo cycle and "
          "the history in C++)")


if __name__ == "__main__":
    main()
