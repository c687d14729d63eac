"""Microseconds per servo cycle and per piece of it, beside the thesis's PDP-11/73 (Table 5.3)
as speed-up ratios, and the servo cycle's cost in bare ``mj_step`` calls of the same scene
measured in the same run: the rows are the Python reference path's (FORCER_BACKEND=python).
Goal on this machine: a total of at most 50 us for the servo cycle a run uses, the
default backend's: the compiled core's closed loop (benchmarks/loop.py's plate press at a
1 ms servo, the loop in C++), its wall time per servo cycle less its plant steps' bare
mj_step time measured beside it (the simulated devices' interrupt work included, which the
thesis's hardware did). Then the compiled core's 2-DOF cycle (the cycle alone, and a whole
servo cycle on the compiled backend called from Python) as ratios to the Python total, and
the six-DOF law's servo cycle (the six-dof-press scenario; Python path, and with the law
compiled) and the law alone on both backends, and the same rows for the six-DOF law's
admittance realisation (its Python path, its compiled cycle alone over recorded inputs, and
its servo cycle on the compiled backend), all measured in the same run.

    python3 benchmarks/servo.py [--repeats 15]
"""

from __future__ import annotations

import argparse

from loop import CASES, LOOPS, loop_ratio

import numpy as np

from forcer.experiments.timing import (measure_compiled_cycle, measure_compiled_six_dof_cycle,
                                     measure_servo_timing, measure_six_dof_cycle,
                                     measure_six_dof_law, median_us, recorded_cycles,
                                     timing_table)

# the six-DOF law's admittance realisation with the refuelling task's admittance gains and
# joint loop (data/tasks/refuel-6dof.toml) on the six-dof-press
ADMITTANCE = ["controller.six_dof.realisation='admittance'", "controller.wrist_wn_rad_s=60",
              "controller.six_dof.M=[25.0, 25.0, 25.0, 1.0, 1.0, 1.0]",
              "controller.six_dof.B=[1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0]"]


def measure_admittance(repeats: int, cycles: int = 2000) -> dict:
    """Microseconds per six-DOF servo cycle of the admittance realisation on the six-dof-press
    (a KinematicArm still at the start pose, the target held there, its sensor reading the
    tool's weight alone, the residual half count taken out by a deadband: the admittance at
    rest; under a load or a moving target an arm that does not move lets the commanded pose
    run away until the frozen-encoder stop): ``python``
    the Python path (AdmittanceLaw), ``alone`` the compiled cycle alone (``forcer._core.Cycle``
    through ``run_recorded`` over the per-cycle inputs a Python call of ``cycles`` cycles
    read, from the same state each time, the admittance's included), ``compiled`` a servo
    cycle on the compiled backend called cycle by cycle (the reads and the history in
    Python)."""
    from forcer.backend import backend, compiled_core
    from forcer.hardware.fake import KinematicArm
    from forcer.organizer.runner import build
    from forcer.organizer.scenario import load_run_config
    from forcer.sensing import JR3Spec

    backend("compiled")
    module = compiled_core()
    start = load_run_config("six-dof-press", ADMITTANCE)
    q_start = np.deg2rad(start.trajectory.start_q_deg)
    x, _, z = start.controller_model().fkine(q_start)[:3, 3].tolist()
    config = load_run_config("six-dof-press", [
        *ADMITTANCE, f"trajectory.target_xz_m=[{x!r}, {z!r}]", "controller.deadband_N=0.5",
        "controller.deadband_Nm=0.05"])
    spec = JR3Spec(cycle_us=config.sensor.cycle_us)
    weight = build(config, hardware=KinematicArm(q_start, config.controller.interrupt_us, None,
                                                 spec))
    counts = weight.servo.pipeline.counts_for(q_start)
    weight.servo.history.close()

    def built_on(backend_name):
        arm = KinematicArm(q_start, config.controller.interrupt_us, counts * spec.count_size, spec)
        return build(config, hardware=arm, backend=backend_name)

    run, (recorded, fresh) = recorded_cycles(module, built_on, cycles)
    python, seam = built_on("python"), built_on("compiled")
    try:
        return {"alone": median_us(run, repeats) / cycles,
                **{name: median_us(lambda: b.servo.run_impedance(b.interpolator, cycles),
                                   repeats) / cycles
                   for name, b in (("python", python), ("compiled", seam))}}
    finally:
        for built in (recorded, fresh, python, seam):
            built.servo.history.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    repeats = parser.parse_args().repeats
    result = measure_servo_timing(repeats)
    print(timing_table(result))
    total = result["rows_us"]["total"]
    bare, through, _, _, steps, _ = loop_ratio(CASES["1 ms"], LOOPS[0], 4.0)
    default = steps * (1.0 / through - 1.0 / bare) * 1e6
    print(f"\ntotal on the default backend (the plate press's closed loop in C++ at a 1 ms "
          f"servo, per servo cycle beyond its {steps} bare mj_step(s) of "
          f"{1e6 / bare:.1f} us): {default:.1f} us against the goal of 50 us: "
          f"{'met' if default <= 50 else 'NOT met'} ({default / 50:.2f} of it); "
          f"the Python reference's total {total:.1f} us ({total / default:.1f}x it)")
    core = measure_compiled_cycle(repeats)
    cycle, servo = core["cycle_us"], core["servo_us"]
    print(f"compiled 2-DOF cycle (forcer._core.Cycle alone over recorded inputs): "
          f"{cycle:.2f} us, {total / cycle:.1f}x the Python total of this run, "
          f"{9850 / cycle:.0f}x the thesis's 9.85 ms (goal: at most 1 us, at least 20x)")
    print(f"whole servo cycle on the compiled backend (reads, Parallel handshake and history "
          f"in Python): {servo:.1f} us, {total / servo:.2f}x the Python total")
    six = measure_six_dof_cycle(repeats)
    print(f"six-DOF servo cycle (Python path, six-dof-press): {six:.1f} us, "
          f"{six / total:.2f} x the 2-DOF cycle of this run")
    six_compiled = measure_six_dof_cycle(repeats, backend="compiled")
    law = measure_six_dof_law(repeats)
    six_alone = measure_compiled_six_dof_cycle(repeats)
    print(f"compiled six-DOF cycle (forcer._core.Cycle alone over recorded inputs): "
          f"{six_alone:.2f} us, {six / six_alone:.1f}x the Python path's six-DOF cycle "
          f"(goal: at most 2.5 us, at least 20x)")
    print(f"six-DOF servo cycle on the compiled backend (the cycle compiled, called cycle by "
          f"cycle: reads and history in Python): {six_compiled:.1f} us, "
          f"{six / six_compiled:.2f}x the Python path; "
          f"the law alone {law['compiled']:.2f} us compiled (a call from Python) against "
          f"{law['python']:.1f} us, {law['python'] / law['compiled']:.1f}x")
    adm = measure_admittance(repeats)
    print(f"six-DOF admittance servo cycle (Python path, AdmittanceLaw, six-dof-press at rest): "
          f"{adm['python']:.1f} us, {adm['python'] / six:.2f} x the torque form's Python cycle")
    print(f"compiled admittance cycle (forcer._core.Cycle, the admittance, alone over "
          f"recorded inputs): {adm['alone']:.2f} us, {adm['python'] / adm['alone']:.1f}x the "
          f"Python path's admittance cycle, {adm['alone'] / six_alone:.2f} x the compiled "
          f"torque-form cycle")
    print(f"admittance servo cycle on the compiled backend (called cycle by cycle: reads and "
          f"history in Python): {adm['compiled']:.1f} us, "
          f"{adm['python'] / adm['compiled']:.2f}x the Python path")


if __name__ == "__main__":
    main()
