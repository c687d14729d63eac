"""The designed free response after a set-point step (control.design.free_response) against
closed forms and a numerical integration, and the six-dof step keys of the scenario schema."""

import math

import numpy as np
import pytest

from forcer.control.design import free_response, settling_time_s
from forcer.errors import ConfigError
from forcer.organizer.scenario import load_run_config

T = np.linspace(0.0, 3.0, 301)


def _integrated(M, B, K, t):
    """M e'' + B e' + K e = 0 from e = 1, e' = 0, by RK4 at 10 us (no closed form used)."""
    dt, e, v, out, k = 1e-5, 1.0, 0.0, [], 0
    f = lambda e, v: (v, -(B * v + K * e) / M)            # noqa: E731
    for i in range(int(round(t[-1] / dt)) + 1):
        if k < len(t) and i * dt >= t[k] - 1e-12:
            out.append(e)
            k += 1
        a1, b1 = f(e, v)
        a2, b2 = f(e + dt / 2 * a1, v + dt / 2 * b1)
        a3, b3 = f(e + dt / 2 * a2, v + dt / 2 * b2)
        a4, b4 = f(e + dt * a3, v + dt * b3)
        e, v = e + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4), v + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
    return np.array(out)


@pytest.mark.parametrize("zeta", [0.3, 1.0 - 1e-7, 1.0, 1.0 + 1e-7, 2.5])
def test_free_response_is_the_integrated_second_order_system(zeta):
    M, wn = 20.0, 3.872983
    K, B = M * wn**2, 2 * zeta * wn * M
    np.testing.assert_allclose(free_response(M, B, K, T), _integrated(M, B, K, T), atol=1e-8)


def test_free_response_closed_forms():
    wn = 4.0
    critical = free_response(1.0, 2 * wn, wn**2, T)
    np.testing.assert_allclose(critical, (1 + wn * T) * np.exp(-wn * T), atol=1e-12)
    zeta = 0.5
    wd = wn * math.sqrt(1 - zeta**2)
    under = np.exp(-zeta * wn * T) * (np.cos(wd * T) + zeta * wn / wd * np.sin(wd * T))
    np.testing.assert_allclose(free_response(1.0, 2 * zeta * wn, wn**2, T), under, atol=1e-12)
    # undamped: cos(wn t)
    np.testing.assert_allclose(free_response(1.0, 0.0, wn**2, T), np.cos(wn * T), atol=1e-12)


def test_settling_time_of_critical_damping():
    # (1 + x) exp(-x) = 0.02 at x = 5.8335: 2 % settling of a critically damped axis
    wn = 3.872983
    assert settling_time_s(20.0, 2 * wn * 20.0, 20.0 * wn**2) == pytest.approx(5.8335 / wn,
                                                                              abs=2e-4)
    assert settling_time_s(1.0, 0.0, 1.0, horizon_s=10.0) == math.inf


@pytest.mark.parametrize("overrides, key", [
    (["trajectory.kind=hold"], "step_W_m"),
    (["controller.law=full", "controller.six_dof.task_frame=world"], "six_dof"),
    (["trajectory.target_xz_m=[0.7, -0.8]"], "step_W_m"),
    (["trajectory.step_W_m=[0.6, 0, 0]"], "step_W_m"),
    (["trajectory.rotation_step_W_deg=[0, 0, 31]"], "rotation_step_W_deg"),
])
def test_six_dof_step_keys_are_refused_where_they_do_not_apply(overrides, key):
    with pytest.raises(ConfigError, match=key):
        load_run_config("six-dof-step", overrides)


def test_six_dof_step_keys_reach_the_servo_settings():
    config = load_run_config("six-dof-step", ["trajectory.rotation_step_W_deg=[6, -8, 4]"])
    assert config.trajectory.step == (0.05, 0.03, -0.04)
    assert config.six_dof.y_step_m == 0.03
    np.testing.assert_allclose(config.six_dof.rotation_step_W_rad, np.radians([6, -8, 4]))


def test_an_overdamped_response_stays_finite_at_long_times():
    """The refuelling admittance's 25 kg, 1000 N s/m against 1000 N/m (zeta 3.2) over 200 s:
    cosh and sinh of |w| t overflow past about 30 s; the response is written so that it
    does not, and it equals the closed form where that is finite (to 1e-15)."""
    import warnings

    t = np.linspace(0.0, 200.0, 2001)
    M, B, K = 25.0, 1000.0, 1000.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        response = free_response(M, B, K, t)
    assert np.all(np.isfinite(response)) and np.all(np.diff(response) <= 0)
    sigma = B / (2 * M)
    a = np.sqrt(sigma**2 - K / M)
    early = t[t < 20]
    closed = np.exp(-sigma * early) * (np.cosh(a * early) + sigma * np.sinh(a * early) / a)
    np.testing.assert_allclose(response[:early.size], closed, rtol=0, atol=1e-15)
