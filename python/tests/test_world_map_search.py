"""World, map and search from Python agree with the C++ results on the same inputs."""

import math

import numpy as np
import pytest

import kinojgm
import scenario


def test_forest_matches_the_cpp_forest(world, reference):
    cyl = world.cylinders
    assert cyl.shape == (reference["forest"]["cylinders"], 5)
    np.testing.assert_array_equal(cyl[0, :3], reference["forest"]["first"])


def test_world_queries_are_consistent(world):
    c = world.cylinders[0]
    centre = np.array([c[0], c[1], 1.0])
    assert world.collides(centre, 0.1)
    assert world.distance(centre) == pytest.approx(-c[2])
    hits = world.collides_many(np.array([centre, [100.0, 100.0, 1.0]]), 0.1)
    assert hits.dtype == bool and hits[0]
    # A ray from outside the trunk towards its axis hits its surface.
    origin = centre + np.array([c[2] + 1.0, 0.0, 0.0])
    assert world.raycast(origin, [-1.0, 0.0, 0.0], 5.0) <= 1.0 + 1e-9


def test_invalid_forest_raises_invalid_argument():
    p = kinojgm.ForestParams()
    p.radius_min = -1.0
    with pytest.raises(kinojgm.InvalidArgument) as e:
        kinojgm.make_random_forest(p)
    assert isinstance(e.value, ValueError) and isinstance(e.value, kinojgm.Error)
    assert str(e.value)  # the C++ message


def test_loaded_map_matches_cpp_and_its_occupancy_array(world, known_map, reference):
    m = kinojgm.VoxelMap(scenario.map_params())
    assert m.load_world(world) == reference["map"]["occupied_loaded"]
    occ = known_map.occupancy()
    assert occ.shape == tuple(known_map.window_cells)
    assert (occ == int(kinojgm.CellState.Occupied)).sum() == reference["map"]["occupied_loaded"]
    lo, _ = known_map.window
    c = world.cylinders[0]
    idx = np.floor((np.array([c[0], c[1], 1.0]) - lo) / known_map.resolution).astype(int)
    assert occ[tuple(idx)] == int(kinojgm.CellState.Occupied)
    assert known_map.state([c[0], c[1], 1.0]) == kinojgm.CellState.Occupied


def test_depth_scans_insert_into_a_map(world):
    sensor = kinojgm.DepthSensor()
    origin, points, returns = sensor.scan(world, scenario.START, [1.0, 0.0, 0.0, 0.0])
    assert points.shape[1] == 3 and points.shape[0] > 0 and 0 < returns <= points.shape[0]
    np.testing.assert_array_equal(origin, scenario.START)
    m = kinojgm.VoxelMap(scenario.map_params())
    stats = m.insert_point_cloud(origin, points)
    assert stats["points"] == points.shape[0]
    states = m.states(points[:10])
    assert states.dtype == np.uint8


def test_searches_match_cpp_on_the_same_query(known_map, reference):
    for cls, key in ((kinojgm.KinoJss, "kino_jss"), (kinojgm.KinoRs, "kino_rs")):
        r = cls(known_map, scenario.search_params()).search(scenario.START, goal=scenario.GOAL,
                                                            disturbance=scenario.WIND)
        ref = reference[key]
        assert r.status == ref["status"], key
        assert r.stats["expanded"] == ref["expanded"], key
        # Same build, same inputs: bit-identical.
        assert r.route.duration == ref["duration"], key
        assert r.route.control_cost() == ref["control_cost"], key
        np.testing.assert_array_equal(r.route.end_position, ref["end"])


def test_route_samples_are_arrays_within_the_limits(known_map):
    r = kinojgm.KinoJss(known_map, scenario.search_params()).search(scenario.START, goal=scenario.GOAL)
    r.raise_for_status()
    s = r.route.sample(0.01)
    n = len(s["t"])
    assert s["p"].shape == (n, 3) and s["v"].shape == (n, 3) and s["a_cmd"].shape == (n, 3)
    assert s["t"][-1] == pytest.approx(r.route.duration)
    assert np.linalg.norm(s["v"], axis=1).max() <= 3.0 * (1 + 1e-6)
    np.testing.assert_allclose(s["p"][0], scenario.START)
    assert np.linalg.norm(s["p"][-1] - scenario.GOAL) <= 0.5


def test_grid_astar_matches_cpp(known_map, reference):
    g = kinojgm.GridAstar(known_map).search(scenario.START, scenario.GOAL)
    assert g.status == reference["grid"]["status"]
    assert g.length == reference["grid"]["length"]
    assert g.points.shape == (reference["grid"]["points"], 3)


def test_a_search_from_inside_an_obstacle_is_a_result_not_an_exception(world, known_map):
    c = world.cylinders[0]
    r = kinojgm.KinoJss(known_map, scenario.search_params()).search([c[0], c[1], 1.0], goal=scenario.GOAL)
    assert not r.ok and r.status == "StartInCollision"
    with pytest.raises(kinojgm.StartInCollision):
        r.raise_for_status()


def test_nan_input_raises_invalid_argument_and_does_not_crash(known_map, world):
    nan = [math.nan, 0.0, 1.0]
    with pytest.raises(kinojgm.InvalidArgument):
        kinojgm.KinoJss(known_map, scenario.search_params()).search(nan, goal=scenario.GOAL)
    with pytest.raises(kinojgm.InvalidArgument):
        kinojgm.KinoRs(known_map, scenario.search_params()).search(scenario.START, goal=nan)
    assert known_map.state(nan) == kinojgm.CellState.OutOfWindow
    assert not known_map.is_free(nan)
    m = kinojgm.VoxelMap(scenario.map_params())
    stats = m.insert_point_cloud(scenario.START, np.array([nan, [1.0, 1.0, 1.0]]))
    assert stats["rejected"] == 1
    world.collides(nan, 0.1)  # any answer, no crash


def test_wrong_shapes_raise_type_errors(known_map):
    with pytest.raises(TypeError):
        known_map.states(np.zeros((4, 2)))
    with pytest.raises(TypeError):
        kinojgm.KinoJss(known_map).search([0.0, 1.0], goal=scenario.GOAL)


def test_every_status_has_a_documented_error_class():
    for name in kinojgm.STATUS_ERRORS:
        cls = getattr(kinojgm, name)
        assert issubclass(cls, kinojgm.Error)
    assert issubclass(kinojgm.IoError, OSError)
