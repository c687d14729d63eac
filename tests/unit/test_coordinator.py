"""The coordinator's clock, interpolation, Parallel-processor lag and history buffers."""

import csv
import json
from types import SimpleNamespace

import numpy as np
import pytest

from forcer import ConfigError, Puma560
from forcer.control.impedance import ImpedanceGains
from forcer.control.trajectory import Interpolator, SetPointTable
from forcer.coordinator.clock import Clock
from forcer.coordinator.history import Channel, History
from forcer.organizer.export import export_csv, export_npz
from forcer.organizer.results import RunHistory
from forcer.coordinator.parallel import InProcessParallel


def test_clock_rates_and_their_checks():
    thesis = Clock.thesis(servo_ms=14)
    assert thesis.interrupts_per_servo == 2 and thesis.force_servo_periods == 1
    assert Clock.thesis(servo_ms=7).force_servo_periods == 2       # IMPSER2 3.0: every 14 ms
    assert Clock.modern(1000, sensor_cycle_us=10_000).force_servo_periods == 10
    assert Clock.modern(1000).force_servo_periods == 1
    with pytest.raises(ConfigError, match="servo period 10000 us is not a multiple of the arm "
                                          "interrupt 7000 us; allowed: 7000, 14000"):
        Clock(1000, 7000, 10_000, 1, 10_000)
    with pytest.raises(ConfigError, match="interrupt period 7500 us is not a multiple of the "
                                          "base tick 1000 us"):
        Clock(1000, 7500, 15_000, 1, 10_000)
    with pytest.raises(ConfigError, match="parallel_servo_periods must be a positive integer"):
        Clock(1000, 1000, 1000, 0, 1000)
    assert Clock.thesis().time_s(1000) == pytest.approx(14.0)
    assert [Clock(1000, 1000, 1000, 3, 1000).is_parallel_tick(k) for k in range(4)] == \
        [True, False, False, True]


def test_interpolation_holds_each_set_point_for_n_plus_1_cycles():
    table = SetPointTable([[0.0, 0.0], [1.0, 2.0], [3.0, 2.0]], [[0, 0], [1, 1], [0, 0]])
    interpolator = Interpolator(table, interpolations=3)
    points = [interpolator.next()[0] for _ in range(10)]
    np.testing.assert_allclose(points[:5], [[0, 0], [0.25, 0.5], [0.5, 1.0], [0.75, 1.5], [1, 2]])
    np.testing.assert_allclose(points[8:], [[3.0, 2.0]] * 2)          # holds the last set point
    assert interpolator.cycles_per_set_point == 4
    with pytest.raises(ConfigError, match="at most 1000"):
        SetPointTable(np.zeros((1001, 2)), thesis_limit=True)
    SetPointTable(np.zeros((1001, 2)))                                 # unlimited otherwise
    with pytest.raises(ConfigError, match=r"\(n, 2\)"):
        SetPointTable(np.zeros((5, 3)))


def test_parallel_coefficients_lag_one_period():
    planar = Puma560.from_preset("thesis").planar()
    parallel = InProcessParallel(planar, ImpedanceGains.from_design(7.0, 1.0, 300.0))
    q_a, q_b = np.deg2rad([-115.0, 0.0]), np.deg2rad([-110.0, 5.0])
    parallel.prime(0, q_a)
    c, age = parallel.coefficients(0)
    np.testing.assert_allclose(c.q23, q_a)
    assert age == 1
    parallel.post(0, q_b)                        # q(0) posted at tick 0 ...
    c, _ = parallel.coefficients(0)
    np.testing.assert_allclose(c.q23, q_a)       # ... is not used at tick 0 ...
    c, age = parallel.coefficients(1)
    np.testing.assert_allclose(c.q23, q_b)       # ... but from tick 1 on
    assert age == 1
    assert parallel.coefficients(5)[1] == 5


def _toy_history(folder, rows_per_flush=5):
    channels = [Channel("t", ("s",)), Channel("q", ("rad", "rad"), components=("a", "b")),
                Channel("sum", ("rad",), derived_from="q")]
    return History(channels, folder, rows_per_flush, derive={"sum": lambda q: q.sum(axis=1)})


def test_history_streams_in_chunks_and_survives_an_abort(tmp_path):
    history = _toy_history(tmp_path)
    for k in range(12):
        history.append(k * 0.01, [k, -2 * k])
    saved = RunHistory(tmp_path)
    assert saved.rows == 10 and saved.truncated          # flushed every 5 rows, 2 pending
    np.testing.assert_array_equal(saved.array("q")[:, 1], -2 * np.arange(10))
    np.testing.assert_array_equal(saved.array("sum"), -np.arange(10))   # derived at flush
    history.event("stop", 0.12, "injected")
    assert json.loads((tmp_path / "events.json").read_text())[0]["detail"] == "injected"
    assert RunHistory(tmp_path).rows == 12
    history.close()
    saved = RunHistory(tmp_path)
    assert saved.rows == 12 and not saved.truncated
    run = SimpleNamespace(history=saved, folder=tmp_path, name="toy")
    export_csv(run, tmp_path / "history.csv")
    export_npz(run, tmp_path / "history.npz")
    with (tmp_path / "history.csv").open(newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t", "q_a", "q_b", "sum"] and rows[1] == ["s", "rad", "rad", "rad"]
    assert [float(v) for v in rows[-1]] == [0.11, 11.0, -22.0, -11.0]
    with np.load(tmp_path / "history.npz") as data:
        np.testing.assert_array_equal(data["q"][:, 0], np.arange(12))
        assert data["t"].shape == (12,) and data["sum"][3] == -3


def test_history_units_with_commas_stay_in_their_column(tmp_path):
    history = History([Channel("F", ("N", "N m"), components=("x", "m"))], tmp_path, 10)
    history.append([1.5, 2.5])
    history.close()
    export_csv(SimpleNamespace(history=RunHistory(tmp_path), folder=tmp_path, name="F"),
               tmp_path / "history.csv")
    with (tmp_path / "history.csv").open(newline="") as handle:
        reader = csv.DictReader(handle)
        units, values = next(reader), next(reader)
    assert units == {"F_x": "N", "F_m": "N m"} and values == {"F_x": "1.5", "F_m": "2.5"}


def test_memory_history_matches_the_file(tmp_path):
    on_disk, in_memory = _toy_history(tmp_path), _toy_history(None)
    for k in range(23):
        for h in (on_disk, in_memory):
            h.append(k * 0.01, [k, k * k])
    for h in (on_disk, in_memory):
        h.close()
    for name in ("t", "q", "sum"):
        np.testing.assert_array_equal(in_memory.array(name), RunHistory(tmp_path).array(name))


def test_csv_set_points_are_loaded_and_checked(tmp_path):
    from forcer.control.trajectory import load_set_points_csv, validate_table

    planar = Puma560.from_preset("thesis").planar()
    limits = Puma560.from_preset("thesis").joint_limits_rad
    good = tmp_path / "good.csv"
    good.write_text("x_m,z_m,vx_m_s,vz_m_s\n-0.9339,0.0185,0,0\n-0.9339,-0.10,0,-0.01\n")
    table = load_set_points_csv(good)
    np.testing.assert_allclose(table.velocities_xz[1], [0, -0.01])
    angles = validate_table(table, planar, limits, "up")
    np.testing.assert_allclose(np.degrees(angles[0]), [-115, 0], atol=0.05)
    far = tmp_path / "far.csv"
    far.write_text("x_m,z_m\n-0.9339,0.0185\n-2.0,0.0\n")
    with pytest.raises(ConfigError, match="set point 1 .* outside the workspace"):
        validate_table(load_set_points_csv(far), planar, limits, "up")
    big = tmp_path / "big.csv"
    big.write_text("x_m,z_m\n" + "1" * 200_000 + ",0\n")
    with pytest.raises(ConfigError, match="big.csv: not a readable CSV file"):
        load_set_points_csv(big)
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"x_m,z_m\n\xff,0\n")
    with pytest.raises(ConfigError, match="latin.csv: not UTF-8 text"):
        load_set_points_csv(latin)
    for text, message in (("x,z\n1,2\n", "header"), ("x_m,z_m\n1,oops\n", "line 2"),
                          ("x_m,z_m\n1\n", "has 1 values"), ("x_m,z_m\n", "no set points")):
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_set_points_csv(bad)


def test_runs_refuse_unreachable_trajectories_before_anything_moves():
    from forcer.organizer.runner import build
    from forcer.organizer.scenario import load_run_config

    config = load_run_config("plate-press", ["trajectory.target_xz_m=[1.9, 0.0]"])
    with pytest.raises(ConfigError, match=r"plate-press.toml with --set trajectory.target_xz_m="
                                          r"\[1.9, 0.0\]: trajectory: set point 1 .* outside "
                                          "the workspace"):
        build(config)


def test_set_points_the_arm_cannot_follow_are_refused(tmp_path):
    from forcer.control.trajectory import (MAX_CSV_SET_POINTS, check_set_point_rates,
                                           load_set_points_csv, validate_table)

    arm = Puma560.from_preset("thesis")
    planar, limits = arm.planar(), arm.joint_limits_rad
    fast = SetPointTable([[-0.9339, 0.0185], [-0.9339, 0.01]], [[0, 0], [1e300, 0]])
    with pytest.raises(ConfigError, match=r"set point 1 commands 1e\+300 m/s; allowed: at most 2"):
        check_set_point_rates(fast, validate_table(fast, planar, limits), 0.28)
    jump = SetPointTable([[-0.9339, 0.0185], [-0.9339, -0.30]])
    angles = validate_table(jump, planar, limits)
    with pytest.raises(ConfigError, match=r"set point 1 asks a joint for 30.\d rad/s"):
        check_set_point_rates(jump, angles, 0.014)
    check_set_point_rates(jump, angles, 20 * 0.014 * 10)           # slow enough: accepted
    # out 5 cm and straight back: the joint rates reverse between two stretches of 0.28 s
    corner = SetPointTable([[-0.9339, 0.0185], [-0.9339, -0.0315], [-0.9339, 0.0185]])
    angles = validate_table(corner, planar, limits)
    rate = np.abs(np.diff(angles, axis=0)[0]).max() / 0.028
    with pytest.raises(ConfigError, match=rf"at set point 1 a joint's rate changes by "
                                          rf"{2 * rate / 0.028:.3g} rad/s\^2; allowed: at most 20"):
        check_set_point_rates(corner, angles, 0.028)
    check_set_point_rates(corner, angles, 0.28)                    # 100 times less: accepted
    many = tmp_path / "many.csv"
    many.write_text("x_m,z_m\n" + "-0.9339,0.0185\n" * (MAX_CSV_SET_POINTS + 1))
    with pytest.raises(ConfigError, match=f"{MAX_CSV_SET_POINTS + 1} set points; allowed: at most"):
        load_set_points_csv(many)


def test_a_path_gets_the_velocity_its_set_points_move_at():
    from forcer.control.trajectory import with_path_velocities

    table = with_path_velocities(SetPointTable([[0.0, 0.0], [0.1, 0.0], [0.3, 0.0]]), 0.5)
    np.testing.assert_allclose(table.velocities_xz, [[0.2, 0], [0.3, 0], [0, 0]])
    given = SetPointTable([[0.0, 0.0], [0.1, 0.0]], [[1.0, 0.0], [1.0, 0.0]])
    assert with_path_velocities(given, 0.5) is given          # a CSV's own velocities stand


@pytest.mark.parametrize("rows, n, lead", [(1, 0, 0), (1, 4, 7), (5, 3, 0), (5, 0, 9), (40, 19, 25)])
def test_a_block_of_set_points_is_next_called_in_a_row_bit_for_bit(rows, n, lead):
    """Interpolator.block (what the chunked driver hands the compiled loop) gives what as
    many calls of next() give, the set-point index after each included, bit for bit, through
    the lead-in, the table and past its end; advance() then leaves it where next() would."""
    rng = np.random.default_rng(rows + n + lead)
    table = SetPointTable(rng.normal(0, 0.3, (rows, 2)))
    table = SetPointTable(table.positions_xz, rng.normal(0, 0.1, (rows, 2)))
    stepped, blocked = Interpolator(table, n), Interpolator(table, n)
    for interpolator in (stepped, blocked):
        if lead:
            interpolator.lead_in([0.123, -0.456], lead)
    cycles = lead + (n + 1) * rows + 7
    for size in (1, 3, cycles // 2, cycles):
        x0, v0, index = blocked.block(size)
        blocked.advance(size)
        for k in range(size):
            want_x0, want_v0 = stepped.next()
            assert x0[k].tolist() == want_x0.tolist() and v0[k].tolist() == want_v0.tolist()
            assert index[k] == stepped.set_point_index
        assert (blocked.cycle, blocked.set_point_index) == (stepped.cycle,
                                                            stepped.set_point_index)
