"""Microseconds per servo cycle and per piece of it, beside the thesis's PDP-11/73 (Table 5.3)
as speed-up ratios, and the servo cycle's cost in bare ``mj_step`` calls of the same scene
measured in the same run: the rows are the Python reference path's (FORCER_BACKEND=python).
Goal on this machine (issue 9): a total of at most 50 us for the servo cycle a run uses, the
default backend's: the compiled core's closed loop (benchmarks/loop.py's plate press at a
1 ms servo, the loop in C++), its wall time per servo cycle less its plant steps' bare
mj_step time measured beside it (the simulated devices' interrupt work included, which the
thesis's hardware did). Then the compiled core's 2-DOF cycle (the cycle alone, and a whole
servo cycle on the compiled backend called from Python) as ratios to the Python total, and
the six-DOF law's servo cycle (the six-dof-press scenario; Python path, and with the law
compiled) and the law alone on both backends, all measured in the same run.

    python3 benchmarks/servo.py [--repeats 15]
"""

from __future__ import annotations

import argparse

from loop import CASES, LOOPS, loop_ratio

from forcer.organizer.timing import (measure_compiled_cycle, measure_compiled_six_dof_cycle,
                                     measure_servo_timing, measure_six_dof_cycle,
                                     measure_six_dof_law, timing_table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    repeats = parser.parse_args().repeats
    result = measure_servo_timing(repeats)
    print(timing_table(result))
    total = result["rows_us"]["total"]
    bare, through, _, _, steps = loop_ratio(CASES["1 ms"], LOOPS[0], 4.0)
    default = steps * (1.0 / through - 1.0 / bare) * 1e6
    print(f"\ntotal on the default backend (the plate press's closed loop in C++ at a 1 ms "
          f"servo, per servo cycle beyond its {steps} bare mj_step(s) of "
          f"{1e6 / bare:.1f} us): {default:.1f} us against the goal of 50 us: "
          f"{'met' if default <= 50 else 'NOT met'} ({default / 50:.2f} of it); "
          f"the Python reference's total {total:.1f} us ({total / default:.1f}x it)")
    core = measure_compiled_cycle(repeats)
    cycle, servo = core["cycle_us"], core["servo_us"]
    print(f"compiled 2-DOF cycle (forcer._core, the cycle alone over recorded inputs): "
          f"{cycle:.2f} us, {total / cycle:.1f}x the Python total of this run, "
          f"{9850 / cycle:.0f}x the thesis's 9.85 ms (goal: at most 2 us, at least 20x)")
    print(f"whole servo cycle on the compiled backend (reads, Parallel handshake and history "
          f"in Python): {servo:.1f} us, {total / servo:.2f}x the Python total")
    six = measure_six_dof_cycle(repeats)
    print(f"six-DOF servo cycle (Python path, six-dof-press): {six:.1f} us, "
          f"{six / total:.2f} x the 2-DOF cycle of this run")
    six_compiled = measure_six_dof_cycle(repeats, backend="compiled")
    law = measure_six_dof_law(repeats)
    six_alone = measure_compiled_six_dof_cycle(repeats)
    print(f"compiled six-DOF cycle (Servo2.cycle6 alone over recorded inputs): "
          f"{six_alone:.2f} us, {six / six_alone:.1f}x the Python path's six-DOF cycle "
          f"(goal: at most 5 us, at least 20x)")
    print(f"six-DOF servo cycle on the compiled backend (the cycle compiled, called cycle by "
          f"cycle: reads and history in Python): {six_compiled:.1f} us, "
          f"{six / six_compiled:.2f}x the Python path; "
          f"the law alone {law['compiled']:.2f} us compiled (a call from Python) against "
          f"{law['python']:.1f} us, {law['python'] / law['compiled']:.1f}x")


if __name__ == "__main__":
    main()
