"""Free-space step responses against the designed second-order response (plant = controller
parameters, friction off)."""

import numpy as np
import pytest

from forcer import Puma560
from forcer.config import TomlTable
from forcer.control.design import check_design
from forcer.organizer.runner import run
from forcer.organizer.scenario import parse_run_config

START_DEG = (0.0, -115.0, 0.0, 0.0, 0.0, 0.0)
STEP_M = 0.05


def _step(axis, servo_us, wn, zeta, duration=2.0):
    model = Puma560.from_preset("thesis")
    planar = model.planar()
    start = planar.position(np.deg2rad(START_DEG)[1:3])
    target = start.copy()
    target[axis] += STEP_M
    modern = servo_us < 7000
    run_file = {
        "name": "step", "duration_s": duration,
        "plant": {"parameter_set": "thesis", "friction": "none", "scene": {"name": "free-space"}},
        "sensor": {"cycle_us": 1000 if modern else 10_000},
        "controller": {"K_N_per_m": 300.0, "wn_rad_s": wn, "zeta": zeta,
                       "interrupt_us": 1000 if modern else 7000, "servo_period_us": servo_us},
        "trajectory": {"kind": "step", "start_q_deg": list(START_DEG),
                       "target_xz_m": target.tolist()}}
    config = parse_run_config(TomlTable(run_file, "step.toml", ""))
    result = run(config)
    assert result.stop_reason is None
    t = result.history.array("t")
    x = result.history.array("x_2dof")[:, axis] - start[axis]
    return t, x


def _designed(t, wn, zeta):
    """Unit-step response of x'' + 2 zeta wn x' + wn^2 x = wn^2 (zeta <= 1 or > 1)."""
    if abs(zeta - 1.0) < 1e-9:
        return 1 - (1 + wn * t) * np.exp(-wn * t)
    r = np.roots([1.0, 2 * zeta * wn, wn**2])
    a, b = r
    return 1 + (b * np.exp(a * t) - a * np.exp(b * t)).real / (a - b).real


def _settling(t, y, final):
    outside = np.nonzero(np.abs(y - final) > 0.02 * abs(final))[0]
    return t[outside[-1] + 1] if len(outside) else 0.0


@pytest.mark.slow
def test_step_along_x_at_1_ms_follows_the_design():
    wn, zeta = 7.0, 1.0
    t, x = _step(0, 1000, wn, zeta)
    design = STEP_M * _designed(t, wn, zeta)
    ts_design = _settling(t, design, STEP_M)
    window = t < 3 * ts_design
    deviation = np.sqrt(np.mean((x[window] - design[window]) ** 2)) / STEP_M
    ts = _settling(t, x, STEP_M)
    print(f"\nX step, 1 ms: RMS deviation {100 * deviation:.2f} % of the step; settling "
          f"{ts:.3f} s vs {ts_design:.3f} s designed")
    assert deviation < 0.05
    assert ts == pytest.approx(ts_design, rel=0.10)


@pytest.mark.slow
def test_step_along_z_and_at_14_ms_is_reported():
    wn, zeta = 7.0, 1.0
    t, z = _step(1, 1000, wn, zeta)
    design = STEP_M * _designed(t, wn, zeta)
    window = t < 3 * _settling(t, design, STEP_M)
    dev_z = np.sqrt(np.mean((z[window] - design[window]) ** 2)) / STEP_M
    t14, x14 = _step(0, 14_000, wn, zeta)
    design14 = STEP_M * _designed(t14, wn, zeta)
    window14 = t14 < 3 * _settling(t14, design14, STEP_M)
    dev_14 = np.sqrt(np.mean((x14[window14] - design14[window14]) ** 2)) / STEP_M
    print(f"\nZ step, 1 ms: RMS deviation {100 * dev_z:.2f} % (wrist PD and the tool's inertia, "
          f"read by the sensor as a force); X step at 14 ms: {100 * dev_14:.2f} %")
    assert dev_z < 0.2 and dev_14 < 0.2
    # Table 5.5's design (wn 10, zeta 1.15) has a pole left of -0.1/Ts at 14 ms
    M, B = 3.0, 69.0
    assert any("left of -0.1/Ts" in w for w in check_design(M, B, 300.0, 0.014).warnings)
    assert not check_design(M, B, 300.0, 0.001).warnings
