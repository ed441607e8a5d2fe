// Python bindings: KinoJss, KinoRs, GridAstar on a VoxelMap; Route, SearchResult.
#include "common.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kinojgm/map.hpp"
#include "kinojgm/search.hpp"
#include "searchers.hpp"  // KinoJss<VoxelMap>, KinoRs<VoxelMap>: instantiated in instances/

namespace kinojgm {
namespace python {

using namespace py::literals;

static py::dict toDict(const SearchStats& s) {
  return py::dict("expanded"_a = s.expanded, "generated"_a = s.generated, "collision_checks"_a = s.collision_checks,
                  "opened"_a = s.opened, "jumped"_a = s.jumped, "shots"_a = s.shots, "nodes_used"_a = s.nodes_used,
                  "guide_cells"_a = s.guide_cells, "guide_time_s"_a = s.guide_time_s, "restarts"_a = s.restarts,
                  "time_s"_a = s.time_s);
}

static py::dict sampleRoute(const Route& r, double dt) {
  if (!(dt > 0.0)) raise(Status::kInvalidArgument, "sample: dt must be > 0");
  const double T = r.duration();
  const auto n = static_cast<py::ssize_t>(r.empty() ? 0 : static_cast<py::ssize_t>(std::floor(T / dt)) + 2);
  py::array_t<double> t(n), p({n, py::ssize_t{3}}), v({n, py::ssize_t{3}}), a({n, py::ssize_t{3}}),
      ac({n, py::ssize_t{3}});
  auto rt = t.mutable_unchecked<1>();
  auto rp = p.mutable_unchecked<2>(), rv = v.mutable_unchecked<2>(), ra = a.mutable_unchecked<2>(),
       rc = ac.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const double ti = std::min(static_cast<double>(i) * dt, T);
    const RouteSample s = r.sample(ti);
    rt(i) = ti;
    for (py::ssize_t k = 0; k < 3; ++k) {
      rp(i, k) = s.p(k);
      rv(i, k) = s.v(k);
      ra(i, k) = s.a(k);
      rc(i, k) = s.a_cmd(k);
    }
  }
  return py::dict("t"_a = t, "p"_a = p, "v"_a = v, "a"_a = a, "a_cmd"_a = ac);
}

// The arguments as handles (toVec3), not through the Eigen caster, whose numpy
// conversion cost about a microsecond per argument (docs/BENCHMARKS.md, "Python binding
// overhead").
template <class Searcher>
SearchResult runSearch(Searcher& s, py::handle start_p, py::handle start_v, py::handle goal, py::handle disturbance) {
  KinoState start;
  start.p = toVec3(start_p, "start", Vec3::Constant(std::numeric_limits<double>::quiet_NaN()));
  start.v = toVec3(start_v, "start_velocity");
  const Vec3 g = toVec3(goal, "goal", Vec3::Constant(std::numeric_limits<double>::quiet_NaN()));
  SearchResult r = s.search(start, g, toVec3(disturbance, "disturbance"));
  if (r.status == Status::kInvalidArgument) raise(r.status, r.message);
  return r;
}

template <class Searcher>
void bindSearcher(py::module_& m, const char* name, const char* doc) {
  py::class_<Searcher>(m, name, doc)
      .def(py::init([](const VoxelMap& map, const SearchParams& p) {
             check(p.validate());
             return std::make_unique<Searcher>(map, p);
           }),
           "map"_a, "params"_a = SearchParams(), py::keep_alive<1, 2>(),
           "A searcher on `map` (kept alive by the searcher; it must not move). Workspaces are allocated once.")
      .def("search", &runSearch<Searcher>, "start"_a, "start_velocity"_a = py::none(), "goal"_a,
           "disturbance"_a = py::none(),
           "Searches a route from start [m] with start_velocity [m/s] (None: at rest) to rest at goal [m] under "
           "the disturbance acceleration e_f [m/s^2] (None: zero); each a sequence of 3 numbers. Returns a "
           "SearchResult (NoPath and Timeout are results, not exceptions); raises kinojgm.InvalidArgument for "
           "non-finite input (None for start or goal included), TypeError unless 3 numbers.");
}

void bindSearch(py::module_& m) {
  py::class_<SearchParams>(m, "SearchParams", "Parameters shared by KinoJss and KinoRs (the paper's limits).")
      .def(py::init<>())
      .def_readwrite("v_max", &SearchParams::v_max, "Speed limit [m/s].")
      .def_readwrite("a_max", &SearchParams::a_max, "Limit on the commanded acceleration |a - e_f| [m/s^2].")
      .def_readwrite("time_budget", &SearchParams::time_budget, "Wall-clock budget [s] (0: none).")
      .def_readwrite("max_expansions", &SearchParams::max_expansions, "Work bound (0: none).")
      .def_readwrite("resolution", &SearchParams::resolution, "Closed-set resolution [m].")
      .def_readwrite("unknown_is_free", &SearchParams::unknown_is_free, "Plan through unknown voxels.");

  py::class_<Route>(m, "Route", "A time-parametrised route of constant-jerk segments.")
      .def_property_readonly("duration", &Route::duration, "[s]")
      .def_property_readonly("num_segments", &Route::size)
      .def_property_readonly("start_position", &Route::startPosition)
      .def_property_readonly("end_position", &Route::endPosition)
      .def("length", &Route::length, "Path length [m].")
      .def("control_cost", &Route::controlCost, "J = integral of |a(t)|^2 dt [m^2/s^3].")
      .def("max_speed", &Route::maxSpeed, "[m/s]")
      .def("sample", &sampleRoute, "dt"_a = 0.01,
           "Samples every dt [s] from 0 to the duration (the end included): a dict of arrays t (n,), p, v, a, "
           "a_cmd (n, 3) in m, m/s, m/s^2.");

  py::class_<SearchResult>(m, "SearchResult", "What a search returned.")
      .def_property_readonly("status", [](const SearchResult& r) { return std::string(toString(r.status)); })
      .def_readonly("message", &SearchResult::message)
      .def_property_readonly("ok", &SearchResult::ok)
      .def_readonly("route", &SearchResult::route)
      .def_property_readonly("stats", [](const SearchResult& r) { return toDict(r.stats); })
      .def("raise_for_status", [](const SearchResult& r) {
        if (!r.ok()) raise(r.status, r.message);
      }, "Raises the kinojgm.Error subclass of the status unless it is Ok.");

  bindSearcher<KinoJss<VoxelMap>>(m, "KinoJss",
                                  "Kino-JSS: the paper's disturbance-aware kinodynamic jump-space search.");
  bindSearcher<KinoRs<VoxelMap>>(m, "KinoRs", "Kino-RS: Fast-Planner's kinodynamic A* (Zhou et al. 2019), the baseline.");

  py::class_<GridAstarParams>(m, "GridAstarParams", "Parameters of GridAstar.")
      .def(py::init<>())
      .def_readwrite("heuristic_weight", &GridAstarParams::heuristic_weight, ">= 1 (1: shortest paths).")
      .def_readwrite("unknown_is_free", &GridAstarParams::unknown_is_free)
      .def_readwrite("time_budget", &GridAstarParams::time_budget, "[s] (0: none).");

  py::class_<GridPath>(m, "GridPath", "What GridAstar returned.")
      .def_property_readonly("status", [](const GridPath& r) { return std::string(toString(r.status)); })
      .def_readonly("message", &GridPath::message)
      .def_property_readonly("ok", &GridPath::ok)
      .def_property_readonly("points", [](const GridPath& r) { return toArray(r.points); },
                             "Voxel centres from start to goal, (n, 3) [m].")
      .def_readonly("length", &GridPath::length, "[m]")
      .def_readonly("expanded", &GridPath::expanded)
      .def("raise_for_status", [](const GridPath& r) {
        if (!r.ok()) raise(r.status, r.message);
      });

  using Grid = GridAstar<VoxelMap>;
  py::class_<Grid>(m, "GridAstar", "26-connected geometric A* on the inflated voxels (the solvability check).")
      .def(py::init([](const VoxelMap& map, const GridAstarParams& p) {
             check(p.validate());
             return std::make_unique<Grid>(map, p);
           }),
           "map"_a, "params"_a = GridAstarParams(), py::keep_alive<1, 2>())
      .def(
          "search",
          [](Grid& g, const Vec3& a, const Vec3& b) {
            GridPath r = g.search(a, b);
            if (r.status == Status::kInvalidArgument) raise(r.status, r.message);
            return r;
          },
          "start"_a, "goal"_a, "A path of voxel centres from start to goal [m].");
}


}  // namespace python
}  // namespace kinojgm
