"""Microseconds per call of the force pipeline and each of its stages (median of many), with
the ratio to the thesis's PDP-11/73 (Table 5.3: 1.40 ms for the force calculations) and to a
baseline measured in the same run (a 4x4 numpy matrix product).

    python3 benchmarks/sensing.py [--repeats 15]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import print_table

from forcer import Puma560
from forcer.sensing import ForcePipeline, JR3Sensor, decode_packet, encode_packet
from forcer.sensing.pipeline import (check_limits, remove_tool_weight, rotate_to_world,
                                     scale_counts, shift_to_tool_tip, subtract_calibration)

THESIS_FORCE_CALCULATIONS_US = 1400.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()

    arm = Puma560.from_preset("thesis")
    pipeline = ForcePipeline.thesis(arm)
    sensor = JR3Sensor()
    q = np.deg2rad([40.0, -120.0, -15.0, -25.0, 63.0, 75.0])
    counts, saturated = sensor.convert([1.0, -2.0, 3.0, 0.1, 0.2, 0.3])
    packet = encode_packet(counts, saturated, 1)
    c = pipeline.calibration
    R_WS = pipeline.sensor_rotation(q)
    F = scale_counts(counts, pipeline.spec.count_size)
    A, B = np.random.default_rng(0).normal(size=(2, 4, 4))

    def force_tick(words):
        """What the Servo processor does on a force tick (goal: at most about 10 us)."""
        reading = decode_packet(words)
        return pipeline.interface_force(reading.counts, q, reading.saturated)

    cases = [
        ("baseline: numpy 4x4 @ 4x4", lambda: A @ B),
        ("JR3Sensor.convert (device model)", lambda: sensor.convert(F)),
        ("decode_packet", lambda: decode_packet(packet)),
        ("scale_counts (eq. 3.36-3.37)", lambda: scale_counts(counts, pipeline.spec.count_size)),
        ("subtract_calibration (eq. 3.38)", lambda: subtract_calibration(F, c.constants_So_S)),
        ("check_limits (eq. 3.39)", lambda: check_limits(F, pipeline.limits, saturated)),
        ("shift_to_tool_tip (eq. 3.42-3.46)", lambda: shift_to_tool_tip(F, 0.33338)),
        ("sensor_rotation (0R6, all joints)", lambda: pipeline.sensor_rotation(q)),
        ("rotate_to_world (eq. 3.51)", lambda: rotate_to_world(F, R_WS)),
        ("remove_tool_weight (eq. 3.54-3.60)",
         lambda: remove_tool_weight(F, R_WS, c.sensed_mass_kg, c.sensed_cg_Tt_S, 9.8062)),
        ("interface_force_staged (reference)",
         lambda: pipeline.interface_force_staged(counts, q, saturated)),
        ("interface_force (whole pipeline)",
         lambda: pipeline.interface_force(counts, q, saturated)),
        ("force tick: decode + interface_force", lambda: force_tick(packet)),
    ]
    whole = print_table(cases, args.repeats)
    print(f"\nthesis (PDP-11/73, Table 5.3) force calculations: {THESIS_FORCE_CALCULATIONS_US:.0f} us;"
          f" Forcer's force tick (decode + pipeline) is {THESIS_FORCE_CALCULATIONS_US / whole:.0f}x"
          " faster")


if __name__ == "__main__":
    main()
