"""The inputs of python/tests/reference.cpp, built the same way from Python.
Every constant here mirrors one there (forestParams, mapParams, searchParams,
kStart, kGoal, kWind, gpData, hoverReference, mpcStart, flightScenario,
flightOptions)."""

import numpy as np

import kinojgm

START = np.array([-8.0, -8.0, 1.5])
GOAL = np.array([8.0, 8.0, 1.5])
WIND = np.array([0.0, 1.0, 0.0])


def forest_params():
    f = kinojgm.ForestParams()
    f.size = [20.0, 20.0, 4.0]
    f.num_obstacles = 40
    f.seed = 3
    f.clear_zones = [START, GOAL]
    return f


def world():
    return kinojgm.make_random_forest(forest_params())


def map_params():
    p = kinojgm.VoxelMapParams()
    p.resolution = 0.1
    p.window_size = [20.0, 20.0, 4.5]
    p.z_min = -0.5
    p.inflation = 0.3
    return p


def known_map(w):
    m = kinojgm.VoxelMap(map_params())
    m.load_world(w)
    return m


def search_params():
    s = kinojgm.SearchParams()
    s.time_budget = 0.0
    s.max_expansions = 20000
    return s


def gp_data():
    """gpData() of reference.cpp (up to the rounding of numpy's sin; the tests that
    compare with C++ use the inputs it prints)."""
    n = 40
    i = np.arange(n, dtype=float)
    X = np.column_stack([-3.0 + 6.0 * i / (n - 1), np.sin(i)])
    y = np.sin(X[:, 0]) + 0.1 * X[:, 1]
    k = np.arange(5, dtype=float)
    Z = np.column_stack([-2.5 + 1.25 * k, 0.3 - 0.2 * k])
    return X, y, Z


def hover_reference(horizon):
    return np.tile([0.0, 0.0, 1.0], (horizon + 1, 1))


def mpc_start():
    return kinojgm.QuadrotorModel.hover_state([0.2, -0.1, 0.9])


def flight_scenario():
    """flightScenario() of reference.cpp: 9 m through 40 trunks in wind, 12 s at most."""
    s = kinojgm.FlightScenario.forest_scenario(40, 2, [0.0, 1.0, 0.0])
    s.start = [-6.0, -6.0, 1.5]
    s.goal = [3.0, 3.0, 1.5]
    s.time_limit = 12.0
    return s


def flight_options():
    """flightOptions() of reference.cpp: the KinoJGM preset with the nominal NMPC."""
    o = kinojgm.PipelineOptions.preset("kinojgm")
    o.controller = "nmpc"
    return o
