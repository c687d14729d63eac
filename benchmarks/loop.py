"""Closed-loop throughput: plant steps per second of wall time of the whole servo loop (the
impedance stretch of the plate press, tool on the plate) against bare ``mj_step`` on the same
scene in the same run. Goals: at least 0.8x bare mj_step at a 1 ms servo, 0.9x at
the thesis's 14 ms (the loop in C++, the history and the devices counted in).

    python3 benchmarks/loop.py [--seconds 4]

Three loops, each timed at both servo periods: the compiled backend on the plain simulated
arm (the loop in C++, chunks of cycles per call), the compiled backend cycle by cycle from
Python (the same arm behind a pass-through wrapper, as a fault injector or recorder would
be), and the Python reference (FORCER_BACKEND=python's path). "bare" steps a copy of the
loop's own MjData with the loop's last motor torques held, one mj_step per Python call as
benchmarks/plant.py does, the copy taken again from the loop every BARE_BLOCK steps (outside
the timing) so that it steps the same contact the loop does. Each loop block is timed between two bare
blocks and set against their mean (the machine's speed drifts, other processes share it);
the median ratio over the blocks is printed.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from timing import bare_steps_per_s

from forcer.hardware.interface import ArmWrapper
from forcer.organizer.runner import build
from forcer.organizer.scenario import load_run_config

CASES = {"1 ms": [], "14 ms": ["controller.interrupt_us=7000",
                               "controller.servo_period_us=14000", "sensor.cycle_us=10000"]}
LOOPS = ("compiled, loop in C++", "compiled, cycle by cycle", "python")
BLOCKS = 12
# bare steps from the loop's state, copied back in every BARE_BLOCK steps (0.2 s of plant time
# at 1 ms): with its torques held and no controller an arm pressing on the plate leaves it
# within about 2 s of plant time, and free flight is cheaper to step than the contact
BARE_BLOCK = 200


def _built(overrides, loop: str):
    config = load_run_config("plate-press", overrides + ["duration_s=3600"])
    built = build(config, backend="python" if loop == "python" else "compiled")
    if loop == "compiled, cycle by cycle":
        built.servo.hw = ArmWrapper(built.servo.hw)
    return built


def _loop_steps_per_s(built, seconds: float) -> float:
    servo = built.servo
    clock = servo.config.clock
    steps_per_cycle = clock.servo_us // clock.base_tick_us
    cycles = max(1, clock.servo_cycles(1.0))
    done, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        servo.run_impedance(built.interpolator, cycles)
        done += cycles
    return done * steps_per_cycle / (time.perf_counter() - start)


def loop_ratio(overrides, loop: str, seconds: float) -> tuple:
    """(bare steps/s, loop steps/s, median ratio loop/bare, contacts, plant steps per servo
    cycle, median ratio loop/bare stepped in C) of one loop on the plate press with
    ``overrides``, in BLOCKS blocks, each between two bare blocks (each of them half called
    step by step from Python, half stepped in C)."""
    built = _built(overrides, loop)
    _loop_steps_per_s(built, 0.3)                     # onto the plate, warm
    plant = built.servo.hw.plant if loop != "compiled, cycle by cycle" \
        else built.servo.hw.arm.plant
    bare_data = mujoco.MjData(plant.model)
    seconds = seconds / BLOCKS / (4 if loop == "python" else 1)
    pairs = []
    def the_loops_state_now():
        mujoco.mj_copyData(bare_data, plant.model, plant.data)

    def bare(in_c: bool) -> float:
        return bare_steps_per_s(plant.model, bare_data, seconds / 4, the_loops_state_now,
                                BARE_BLOCK, in_c)

    for _ in range(BLOCKS):
        before, before_c = bare(False), bare(True)
        through = _loop_steps_per_s(built, seconds)
        after, after_c = bare(False), bare(True)
        pairs.append((0.5 * (before + after), through, 0.5 * (before_c + after_c)))
    built.servo.parallel.close()
    clock = built.servo.config.clock
    b, t, _ = (float(np.median(v)) for v in zip(*pairs))
    return (b, t, float(np.median([t / b for b, t, _ in pairs])), plant.data.ncon,
            clock.servo_us // clock.base_tick_us,
            float(np.median([t / c for _, t, c in pairs])))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0,
                        help="time per case and side, split into alternating blocks")
    args = parser.parse_args()
    print(f"{'servo':6s} {'loop':26s} {'bare steps/s':>13s} {'loop steps/s':>13s} "
          f"{'ratio':>7s} {'ratio to C':>10s}")
    for case, overrides in CASES.items():
        for loop in LOOPS:
            b, t, ratio, contacts, _, ratio_c = loop_ratio(overrides, loop, args.seconds)
            print(f"{case:6s} {loop:26s} {b:13.0f} {t:13.0f} {ratio:6.3f}x {ratio_c:9.3f}x   "
                  f"(contacts: {contacts})")
    print("ratio: against mj_step called step by step from Python; ratio to C: against "
          "mj_step(nstep) stepping in C; both from the loop's state, in the same run")


if __name__ == "__main__":
    main()
