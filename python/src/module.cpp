// The kinojgm Python module (pybind11): numpy arrays in and out, SI units. The
// extension is kinojgm._kinojgm; python/kinojgm/__init__.py re-exports it. One
// source file per kinojgm module: world.cpp, map.cpp, search.cpp, gp.cpp, mpc.cpp,
// flight.cpp (the closed loop: FlightScenario, PipelineOptions, run_flight).
//
// Errors: a C++ Status becomes a Python exception only at this boundary (errors.cpp).
// kinojgm.Error is the base; each status has its subclass named after it
// (kinojgm.InvalidArgument, kinojgm.NoPath, ...; documented in python/kinojgm/__init__.py).
// Calls whose C++ counterpart returns a Check or Result<T> raise on failure.
// Calls that return a result struct (searches, MPC steps) return it whatever the
// outcome of the algorithm (its .status, .message, .ok; .raise_for_status()), and
// raise only kinojgm.InvalidArgument, for input they could not use (NaN, wrong size).
#include "common.hpp"

PYBIND11_MODULE(_kinojgm, m) {
  using namespace kinojgm::python;
  m.doc() = "kinojgm: quadrotor route search, GP models, MPC and the closed-loop flight simulator (C++ core; SI units, "
            "numpy arrays).";
  m.attr("__version__") = KINOJGM_VERSION;
  registerErrors(m);
  bindWorld(m);
  bindMap(m);
  bindSearch(m);
  bindGaussianProcesses(m);
  bindModelAndMpc(m);
  bindFlight(m);
}

