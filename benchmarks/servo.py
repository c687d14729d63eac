"""Microseconds per servo cycle and per piece of it, beside the thesis's PDP-11/73 (Table 5.3)
as speed-up ratios, and the servo cycle's cost in bare ``mj_step`` calls of the same scene
measured in the same run. Goal on this machine: a total of at most 50 us (the Python path;
the compiled core is to reach 5 steps' worth).

    python3 benchmarks/servo.py [--repeats 15]
"""

from __future__ import annotations

import argparse

from forcer.organizer.timing import measure_servo_timing, timing_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    result = measure_servo_timing(parser.parse_args().repeats)
    print(timing_table(result))
    total = result["rows_us"]["total"]
    print(f"\ntotal {total:.1f} us against the goal of 50 us: "
          f"{'met' if total <= 50 else 'NOT met'} ({total / 50:.2f} of it)")


if __name__ == "__main__":
    main()
