"""The closed loop from Python: run_flight agrees with the same flight run from C++
(reference.cpp), PipelineOptions presets and YAML, and bad input raising."""

import math
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

import kinojgm
import scenario


@pytest.fixture(scope="module")
def flight():
    return kinojgm.run_flight(scenario.flight_scenario(), scenario.flight_options())


def test_short_flight_matches_the_cpp_flight(flight, reference):
    ref = reference["flight"]
    assert flight.success == ref["success"]
    assert flight.reason == ref["reason"]
    assert flight.flight_time == pytest.approx(ref["flight_time"], abs=1e-9)
    assert flight.num_samples == ref["samples"]
    assert flight.replans == ref["replans"]
    assert flight.path_length == pytest.approx(ref["path_length"], abs=1e-9)
    assert flight.min_clearance == pytest.approx(ref["min_clearance"], abs=1e-9)
    np.testing.assert_allclose(flight.log["p"][-1], ref["final_p"], rtol=0, atol=1e-9)


def test_flight_log_is_one_array_per_field(flight):
    log = flight.log
    n = flight.num_samples
    assert n > 0
    assert log["t"].shape == (n,) and log["t"][0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(log["t"]) > 0)
    for key in ("p", "v", "p_ref", "e_f_true", "e_f_est"):
        assert log[key].shape == (n, 3) and np.all(np.isfinite(log[key])), key
    assert log["q"].shape == (n, 4)
    np.testing.assert_allclose(np.linalg.norm(log["q"], axis=1), 1.0, atol=1e-9)
    assert log["clearance"].shape == (n,) and log["clearance"].min() >= flight.min_clearance - 1e-9
    assert log["corridor_faces"].shape == (n,) and log["corridor_faces"].max() > 0  # the corridors are on
    assert log["replanned"].dtype == bool and log["replanned"].sum() == flight.replans
    assert log["planner_status"].shape == (n,) and "Ok" in set(log["planner_status"])
    assert flight.path.shape == (n, 3)
    np.testing.assert_array_equal(flight.path, log["p"])
    # The metrics are those of the log.
    err = np.linalg.norm(log["p"] - log["p_ref"], axis=1)
    assert flight.error_max == pytest.approx(err.max(), rel=1e-9)
    assert flight.collision_steps == 0
    times = flight.stage_times
    assert set(times) == {"map", "planner", "corridor", "mpc", "step", "step_cpu"}
    assert log["step_cpu"].shape == (n,) and np.all(log["step_cpu"] >= 0.0)
    assert times["step"]["count"] == n
    assert '"success"' in flight.summary_json()


def test_flight_reaches_the_goal(flight):
    s = scenario.flight_scenario()
    assert flight.success, flight.reason
    # The goal is checked after every plant step, the log written every control period:
    # the last sample is at most one period of flight short of the tolerance.
    v = np.linalg.norm(flight.log["v"][-1])
    period = scenario.flight_options().control_period
    assert np.linalg.norm(flight.log["p"][-1] - np.asarray(s.goal)) <= s.goal_tolerance + 1.5 * v * period


def test_run_flight_releases_the_gil():
    """Another Python thread runs while a flight is in C++."""
    s = scenario.flight_scenario()
    s.time_limit = 2.0
    done = threading.Event()
    ticks = []

    def fly():
        kinojgm.run_flight(s, scenario.flight_options())
        done.set()

    t = threading.Thread(target=fly)
    t.start()
    while not done.is_set():
        ticks.append(1)
        done.wait(0.01)
    t.join()
    assert len(ticks) > 5


def test_progress_is_called_about_once_per_second_and_its_exception_raised_after():
    s = scenario.flight_scenario()
    s.time_limit = 3.0
    calls = []
    r = kinojgm.run_flight(s, scenario.flight_options(), progress=lambda t, d: calls.append((t, d)))
    assert 2 <= len(calls) <= 4 and calls[0][0] == pytest.approx(0.0, abs=0.06)
    assert calls[0][1] == pytest.approx(np.linalg.norm(np.asarray(s.goal) - np.asarray(s.start)), abs=0.1)
    assert r.flight_time == pytest.approx(3.0, abs=0.06)

    def fail(t, d):
        raise KeyError("stop")

    with pytest.raises(KeyError, match="stop"):
        kinojgm.run_flight(s, scenario.flight_options(), progress=fail)
    with pytest.raises(TypeError):
        kinojgm.run_flight(s, scenario.flight_options(), progress=3)


def test_presets_are_the_table_ii_compositions():
    j = kinojgm.PipelineOptions.preset("kinojgm")
    assert (j.planner, j.controller, j.disturbance_aware_planning) == ("kino_jss", "gp_mpc", True)
    w = kinojgm.PipelineOptions.preset("wu2021")
    assert (w.planner, w.controller, w.disturbance_aware_control) == ("kino_rs", "nmpc", True)
    z = kinojgm.PipelineOptions.preset("zhou_gpmpc")
    assert (z.planner, z.controller, z.disturbance_aware_planning, z.disturbance_aware_control) == (
        "kino_rs", "gp_mpc", False, False)
    assert kinojgm.PipelineOptions().to_yaml() == j.to_yaml()


def test_unknown_preset_raises_invalid_argument_naming_it():
    with pytest.raises(kinojgm.InvalidArgument, match="unknown preset 'fast'"):
        kinojgm.PipelineOptions.preset("fast")
    o = kinojgm.PipelineOptions()
    with pytest.raises(kinojgm.InvalidArgument, match="planner: unknown value 'astar'"):
        o.planner = "astar"
    assert o.planner == "kino_jss"


def test_yaml_round_trip(tmp_path):
    o = kinojgm.PipelineOptions.preset("wu2021")
    o.search.v_max = 2.75
    o.vehicle_radius = 0.2
    o.disturbance = "imu_filter"
    o.map.window_size = [16.0, 16.0, 4.0]
    path = str(tmp_path / "options.yaml")
    o.save_yaml(path)
    back = kinojgm.PipelineOptions.load_yaml(path)
    assert back.to_yaml() == o.to_yaml()
    assert (back.planner, back.controller, back.disturbance) == ("kino_rs", "nmpc", "imu_filter")
    assert back.search.v_max == 2.75 and back.vehicle_radius == 0.2
    np.testing.assert_array_equal(back.map.window_size, [16.0, 16.0, 4.0])
    text = kinojgm.PipelineOptions.from_yaml("preset: zhou_gpmpc\nsearch: {v_max: 3.5}\n")
    assert text.planner == "kino_rs" and text.search.v_max == 3.5


def test_bad_yaml_raises_with_the_line_and_key(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("control_period: 0.05\nsearch:\n  v_max: fast\n")
    with pytest.raises(kinojgm.ParseError) as e:
        kinojgm.PipelineOptions.load_yaml(str(path))
    assert f"{path}:3: search.v_max" in str(e.value)
    path.write_text("search:\n  v_maxx: 3.0\n")
    with pytest.raises(kinojgm.InvalidArgument, match=r":2: search.v_maxx: unknown key"):
        kinojgm.PipelineOptions.load_yaml(str(path))
    path.write_text("planner: [kino_jss\n")
    with pytest.raises(kinojgm.ParseError, match="could not parse YAML"):
        kinojgm.PipelineOptions.load_yaml(str(path))
    with pytest.raises(kinojgm.IoError) as e:
        kinojgm.PipelineOptions.load_yaml(str(tmp_path / "missing.yaml"))
    assert isinstance(e.value, OSError)
    with pytest.raises(kinojgm.IoError):
        kinojgm.PipelineOptions().save_yaml(str(tmp_path / "no" / "such" / "dir.yaml"))


def test_bad_scenario_raises_invalid_argument():
    s = scenario.flight_scenario()
    s.wind.nominal_acc = [0.0, math.nan, 0.0]
    with pytest.raises(kinojgm.InvalidArgument, match="FlightScenario.wind"):
        kinojgm.run_flight(s, scenario.flight_options())
    s = scenario.flight_scenario()
    s.imu_period = 0.007  # does not divide the 50 ms control period
    with pytest.raises(kinojgm.InvalidArgument, match="imu_period"):
        kinojgm.run_flight(s, scenario.flight_options())
    o = scenario.flight_options()
    o.band_min = 3.0
    with pytest.raises(kinojgm.InvalidArgument, match="band_min"):
        kinojgm.run_flight(scenario.flight_scenario(), o)
    with pytest.raises(kinojgm.InvalidArgument, match="band_min"):
        o.validate()


def test_plan_and_fly_example_runs_and_writes_its_png(tmp_path):
    """examples/python/plan_and_fly.py end to end, on a sparse forest (about 10 s)."""
    example = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "python", "plan_and_fly.py")
    out = tmp_path / "plan.png"
    run = subprocess.run([sys.executable, example, "--obstacles", "40", "--out", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "closed loop (kinojgm): goal reached" in run.stdout
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "matplotlib is not installed" in run.stdout
    else:
        assert out.stat().st_size > 10000
