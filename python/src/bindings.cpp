// The kinojgm Python module (pybind11): numpy arrays in and out, SI units. The
// extension is kinojgm._kinojgm; python/kinojgm/__init__.py re-exports it.
//
// Errors: a C++ Status becomes a Python exception only here, at the boundary.
// kinojgm.Error is the base; each status has its subclass named after it
// (kinojgm.InvalidArgument, kinojgm.NoPath, ...; see python/README.md).
// Calls whose C++ counterpart returns a Check or Result<T> raise on failure.
// Calls that return a result struct (searches, MPC steps) return it whatever the
// outcome of the algorithm (its .status, .message, .ok; .raise_for_status()), and
// raise only kinojgm.InvalidArgument, for input they could not use (NaN, wrong size).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kinojgm/kinojgm.hpp"

namespace py = pybind11;
using namespace py::literals;

namespace kinojgm {
namespace python {
namespace {

using RowMatrixX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using State13 = Eigen::Matrix<double, 13, 1>;

// ---------------------------------------------------------------- errors
std::map<Status, PyObject*>& exceptionTypes() {
  static std::map<Status, PyObject*> types;
  return types;
}

[[noreturn]] void raise(Status s, const std::string& message) {
  auto it = exceptionTypes().find(s);
  PyObject* type = it == exceptionTypes().end() ? exceptionTypes().at(Status::kOk) : it->second;
  PyErr_SetString(type, message.empty() ? std::string(toString(s)).c_str() : message.c_str());
  throw py::error_already_set();
}

void check(const Check& c) {
  if (!c) raise(c.status(), c.message());
}
template <class T>
T value(Result<T>&& r) {
  if (!r) raise(r.status(), r.message());
  return std::move(*r);
}

void registerErrors(py::module_& m) {
  // Base class, stored under kOk (never raised as such).
  PyObject* base = PyErr_NewExceptionWithDoc(
      "kinojgm.Error",
      "Base of every kinojgm error. .args[0] is the message of the C++ Status; the subclass names the status.",
      PyExc_RuntimeError, nullptr);
  m.add_object("Error", py::handle(base));
  exceptionTypes()[Status::kOk] = base;
  const std::array<Status, 12> statuses{Status::kNoPath,          Status::kTimeout,         Status::kStartInCollision,
                                        Status::kGoalInCollision, Status::kOutOfBounds,     Status::kInvalidArgument,
                                        Status::kInfeasible,      Status::kNotConverged,    Status::kMaxIterations,
                                        Status::kNumericalError,  Status::kIoError,         Status::kParseError};
  for (Status s : statuses) {
    const std::string name(toString(s));
    PyObject* bases = nullptr;
    // InvalidArgument is also a ValueError and IoError an OSError, so generic
    // Python handlers catch them too.
    if (s == Status::kInvalidArgument) {
      bases = PyTuple_Pack(2, base, PyExc_ValueError);
    } else if (s == Status::kIoError) {
      bases = PyTuple_Pack(2, base, PyExc_OSError);
    } else {
      bases = PyTuple_Pack(1, base);
    }
    const std::string qualified = "kinojgm." + name;
    const std::string doc = "kinojgm Status k" + name + ".";
    PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), doc.c_str(), bases, nullptr);
    Py_DECREF(bases);
    m.add_object(name.c_str(), py::handle(type));
    exceptionTypes()[s] = type;
  }
}

// ---------------------------------------------------------------- conversions
py::array_t<double> toArray(const std::vector<Vec3>& pts) {
  py::array_t<double> a({static_cast<py::ssize_t>(pts.size()), py::ssize_t{3}});
  auto r = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (py::ssize_t k = 0; k < 3; ++k) r(static_cast<py::ssize_t>(i), k) = pts[i](k);
  return a;
}

std::vector<Vec3> toPoints(const Eigen::Ref<const RowMatrixX3>& P) {
  std::vector<Vec3> out(static_cast<std::size_t>(P.rows()));
  for (Eigen::Index i = 0; i < P.rows(); ++i) out[static_cast<std::size_t>(i)] = P.row(i).transpose();
  return out;
}

Quat toQuat(const Eigen::Vector4d& wxyz) { return Quat(wxyz(0), wxyz(1), wxyz(2), wxyz(3)); }

void requireFinite(const Eigen::Ref<const Eigen::MatrixXd>& m, const char* what) {
  if (!m.allFinite()) raise(Status::kInvalidArgument, std::string(what) + ": not finite");
}

py::dict toDict(const InsertStats& s) {
  return py::dict("points"_a = s.points, "rejected"_a = s.rejected, "truncated"_a = s.truncated,
                  "clipped"_a = s.clipped, "hit_voxels"_a = s.hit_voxels, "miss_voxels"_a = s.miss_voxels,
                  "flipped"_a = s.flipped);
}

py::dict toDict(const SearchStats& s) {
  return py::dict("expanded"_a = s.expanded, "generated"_a = s.generated, "collision_checks"_a = s.collision_checks,
                  "opened"_a = s.opened, "jumped"_a = s.jumped, "shots"_a = s.shots, "nodes_used"_a = s.nodes_used,
                  "guide_cells"_a = s.guide_cells, "guide_time_s"_a = s.guide_time_s, "restarts"_a = s.restarts,
                  "time_s"_a = s.time_s);
}

// ---------------------------------------------------------------- world
void bindWorld(py::module_& m) {
  py::class_<ForestParams>(m, "ForestParams",
                           "Parameters of make_random_forest(). Defaults: the paper's 40 x 40 x 5 m forest of 249 "
                           "full-height cylinders with radii in [0.3, 0.8] m.")
      .def(py::init<>())
      .def_readwrite("size", &ForestParams::size, "Map extent [m]; x, y centred on 0, z from 0.")
      .def_readwrite("num_obstacles", &ForestParams::num_obstacles, "Number of cylinders, >= 0.")
      .def_readwrite("radius_min", &ForestParams::radius_min, "Smallest cylinder radius [m].")
      .def_readwrite("radius_max", &ForestParams::radius_max, "Largest cylinder radius [m].")
      .def_readwrite("full_height", &ForestParams::full_height,
                     "Cylinders span z in [0, size.z]; otherwise heights are uniform in [height_min, height_max].")
      .def_readwrite("height_min", &ForestParams::height_min, "Used when not full_height [m].")
      .def_readwrite("height_max", &ForestParams::height_max, "Used when not full_height [m].")
      .def_readwrite("min_gap", &ForestParams::min_gap, "Smallest free gap between two cylinders [m]; 0 allows overlaps.")
      .def_readwrite("clear_zones", &ForestParams::clear_zones, "Points (e.g. start and goal) kept clear [m].")
      .def_readwrite("clear_radius", &ForestParams::clear_radius,
                     "Horizontal clearance from each zone to any cylinder surface [m].")
      .def_readwrite("floor", &ForestParams::floor, "Add the ground z <= 0 as a box obstacle.")
      .def_readwrite("seed", &ForestParams::seed, "Same seed, same forest, on every machine.");

  py::class_<ObstacleWorld>(m, "ObstacleWorld",
                            "Ground-truth obstacle world: vertical cylinders and boxes, with analytic and FCL queries.")
      .def_property_readonly("bounds", [](const ObstacleWorld& w) { return py::make_tuple(w.bounds().min, w.bounds().max); },
                             "(min, max) corners of the world [m].")
      .def_property_readonly("num_obstacles", &ObstacleWorld::numObstacles)
      .def_property_readonly(
          "cylinders",
          [](const ObstacleWorld& w) {
            py::array_t<double> a({static_cast<py::ssize_t>(w.cylinders().size()), py::ssize_t{5}});
            auto r = a.mutable_unchecked<2>();
            for (std::size_t i = 0; i < w.cylinders().size(); ++i) {
              const Cylinder& c = w.cylinders()[i];
              const auto k = static_cast<py::ssize_t>(i);
              r(k, 0) = c.center_xy.x();
              r(k, 1) = c.center_xy.y();
              r(k, 2) = c.radius;
              r(k, 3) = c.z_min;
              r(k, 4) = c.z_max;
            }
            return a;
          },
          "Cylinders as an (n, 5) array: centre x, centre y, radius, z_min, z_max [m].")
      .def("collides", &ObstacleWorld::collides, "p"_a, "radius"_a,
           "Whether a sphere of `radius` [m] at p [m] intersects an obstacle or leaves the bounds.")
      .def("distance", py::overload_cast<const Vec3&>(&ObstacleWorld::distance, py::const_), "p"_a,
           "Signed distance from p to the nearest obstacle surface [m] (negative inside).")
      .def(
          "collides_many",
          [](const ObstacleWorld& w, const Eigen::Ref<const RowMatrixX3>& P, double radius) {
            py::array_t<bool> out(P.rows());
            auto r = out.mutable_unchecked<1>();
            for (Eigen::Index i = 0; i < P.rows(); ++i) r(i) = w.collides(P.row(i).transpose(), radius);
            return out;
          },
          "points"_a, "radius"_a, "collides() for each row of an (n, 3) array.")
      .def("segment_collides", &ObstacleWorld::segmentCollides, "p0"_a, "p1"_a, "radius"_a,
           "Whether a sphere of `radius` swept from p0 to p1 [m] hits an obstacle.")
      .def("raycast", &ObstacleWorld::raycast, "origin"_a, "direction"_a, "max_range"_a,
           "Range [m] to the first obstacle along the unit direction, or max_range if none.");

  m.def(
      "make_random_forest",
      [](const ForestParams& p) { return value(makeRandomForest(p)); }, "params"_a = ForestParams(),
      "Builds a random forest (the paper's Table I maps) from ForestParams. Raises kinojgm.InvalidArgument for "
      "invalid parameters.");

  py::class_<DepthSensorParams>(m, "DepthSensorParams", "A simulated depth camera (pinhole) ray-cast into the world.")
      .def(py::init<>())
      .def_readwrite("width", &DepthSensorParams::width, "Pixels.")
      .def_readwrite("height", &DepthSensorParams::height, "Pixels.")
      .def_readwrite("hfov", &DepthSensorParams::hfov, "Horizontal field of view [rad].")
      .def_readwrite("vfov", &DepthSensorParams::vfov, "Vertical field of view [rad].")
      .def_readwrite("max_range", &DepthSensorParams::max_range, "Farthest return [m].")
      .def_readwrite("range_noise_sigma", &DepthSensorParams::range_noise_sigma, "Std of Gaussian range noise [m].")
      .def_readwrite("seed", &DepthSensorParams::seed, "Seed of the range noise.");

  py::class_<DepthSensor>(m, "DepthSensor", "Depth sensor: one scan per call, points in the world frame.")
      .def(py::init([](const DepthSensorParams& p) {
             check(p.validate());
             return DepthSensor(p);
           }),
           "params"_a = DepthSensorParams())
      .def(
          "scan",
          [](DepthSensor& s, const ObstacleWorld& w, const Vec3& p_W_B, const Eigen::Vector4d& q_W_B) {
            DepthScan scan;
            check(s.scan(w, p_W_B, toQuat(q_W_B), &scan));
            return py::make_tuple(scan.origin_W, toArray(scan.points_W), scan.num_returns);
          },
          "world"_a, "p_W_B"_a, "q_W_B"_a = Eigen::Vector4d(1, 0, 0, 0),
          "Scans `world` from body position p_W_B [m] and attitude q_W_B (w, x, y, z). Returns (origin_W, "
          "points_W (n, 3) [m], num_returns); points beyond max_range are at max_range (no return).");
}

// ---------------------------------------------------------------- map
void bindMap(py::module_& m) {
  py::enum_<CellState>(m, "CellState", "What a VoxelMap knows about one voxel.")
      .value("Unknown", CellState::kUnknown)
      .value("Free", CellState::kFree)
      .value("Occupied", CellState::kOccupied)
      .value("OutOfWindow", CellState::kOutOfWindow);

  py::class_<VoxelMapParams>(m, "VoxelMapParams", "Resolution, sliding window and inflation of a VoxelMap.")
      .def(py::init<>())
      .def_readwrite("resolution", &VoxelMapParams::resolution, "Voxel edge [m].")
      .def_readwrite("window_size", &VoxelMapParams::window_size, "Extent of the sliding window [m].")
      .def_readwrite("z_min", &VoxelMapParams::z_min, "Lowest z of the window [m].")
      .def_readwrite("inflation", &VoxelMapParams::inflation, "Clearance of the inflated layer [m].")
      .def_readwrite("max_range", &VoxelMapParams::max_range, "Longest ray inserted [m].")
      .def_readwrite("distance_field", &VoxelMapParams::distance_field, "Maintain a Euclidean distance field.")
      .def_readwrite("distance_max", &VoxelMapParams::distance_max, "Distances are clamped here [m].");

  py::class_<VoxelMap>(m, "VoxelMap",
                       "Body-centred sliding-window log-odds voxel map with an inflated layer (the planners' map).")
      .def(py::init([](const VoxelMapParams& p) {
             check(p.validate());
             return std::make_unique<VoxelMap>(p);
           }),
           "params"_a = VoxelMapParams())
      .def_property_readonly("resolution", &VoxelMap::resolution, "[m]")
      .def_property_readonly("window", [](const VoxelMap& v) { return py::make_tuple(v.window().min, v.window().max); },
                             "(min, max) corners of the window [m].")
      .def_property_readonly("window_cells", &VoxelMap::windowCells, "Voxels of the window per axis.")
      .def_property_readonly("clearance", &VoxelMap::clearance, "Guaranteed clearance of inflated-free voxels [m].")
      .def("recenter", [](VoxelMap& v, const Vec3& c) { check(v.recenter(c)); }, "center"_a,
           "Moves the window to be centred on c [m] (voxels leaving it are forgotten).")
      .def("load_world", &VoxelMap::loadWorld, "world"_a,
           "Marks every voxel of the window known: occupied inside obstacles, free elsewhere. Returns the number of "
           "occupied voxels.")
      .def(
          "insert_point_cloud",
          [](VoxelMap& v, const Vec3& origin, const Eigen::Ref<const RowMatrixX3>& points) {
            const std::vector<Vec3> pts = toPoints(points);
            return toDict(value(v.insertPointCloud(origin, pts)));
          },
          "origin"_a, "points"_a,
          "Inserts a depth scan: rays from origin [m] to each row of points (n, 3) [m]. Returns the InsertStats "
          "as a dict; non-finite points are counted as rejected.")
      .def("state", py::overload_cast<const Vec3&>(&VoxelMap::state, py::const_), "p"_a,
           "CellState of the voxel at p [m] (OutOfWindow outside the window or for NaN).")
      .def(
          "states",
          [](const VoxelMap& v, const Eigen::Ref<const RowMatrixX3>& P) {
            py::array_t<std::uint8_t> out(P.rows());
            auto r = out.mutable_unchecked<1>();
            for (Eigen::Index i = 0; i < P.rows(); ++i)
              r(i) = static_cast<std::uint8_t>(v.state(Vec3(P.row(i).transpose())));
            return out;
          },
          "points"_a, "CellState values (uint8: 0 unknown, 1 free, 2 occupied, 3 out of window) of each row.")
      .def("is_free", py::overload_cast<const Vec3&, bool>(&VoxelMap::isFree, py::const_), "p"_a,
           "unknown_is_free"_a = false, "Whether the inflated layer is free at p [m].")
      .def("segment_is_free", &VoxelMap::segmentIsFree, "a"_a, "b"_a, "unknown_is_free"_a = false,
           "Whether every voxel the segment a-b [m] crosses is free in the inflated layer.")
      .def(
          "occupancy",
          [](const VoxelMap& v) {
            const Vec3i n = v.windowCells();
            const Vec3i o = v.windowOrigin();
            py::array_t<std::uint8_t> out({static_cast<py::ssize_t>(n.x()), static_cast<py::ssize_t>(n.y()),
                                           static_cast<py::ssize_t>(n.z())});
            auto r = out.mutable_unchecked<3>();
            for (int i = 0; i < n.x(); ++i)
              for (int j = 0; j < n.y(); ++j)
                for (int k = 0; k < n.z(); ++k)
                  r(i, j, k) = static_cast<std::uint8_t>(v.state(Vec3i(o.x() + i, o.y() + j, o.z() + k)));
            return out;
          },
          "The window as an (nx, ny, nz) uint8 array of CellState values; index [0, 0, 0] is the voxel at "
          "window[0] (lowest corner), axis order x, y, z.");
}

// ---------------------------------------------------------------- search
py::dict sampleRoute(const Route& r, double dt) {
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

template <class Searcher>
SearchResult runSearch(Searcher& s, const Vec3& start_p, const Vec3& start_v, const Vec3& goal, const Vec3& disturbance) {
  KinoState start;
  start.p = start_p;
  start.v = start_v;
  SearchResult r = s.search(start, goal, disturbance);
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
      .def("search", &runSearch<Searcher>, "start"_a, "start_velocity"_a = Vec3::Zero().eval(), "goal"_a,
           "disturbance"_a = Vec3::Zero().eval(),
           "Searches a route from start [m] with start_velocity [m/s] to rest at goal [m] under the "
           "disturbance acceleration e_f [m/s^2]. Returns a SearchResult (NoPath and Timeout are results, "
           "not exceptions); raises kinojgm.InvalidArgument for non-finite input.");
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

// ---------------------------------------------------------------- gp
template <class Kernel>
py::class_<GaussianProcess<Kernel>> bindGp(py::module_& m, const char* name, const char* doc) {
  using Gp = GaussianProcess<Kernel>;
  return py::class_<Gp>(m, name, doc)
      .def(py::init([](const Kernel& k, const GpOptions& o) {
             check(o.validate());
             return Gp(k, o);
           }),
           "kernel"_a, "options"_a = GpOptions())
      .def(
          "fit",
          [](Gp& gp, const Eigen::MatrixXd& X, const Eigen::VectorXd& y) {
            const FitReport r = gp.fit(X, y);
            if (!r) raise(r.status, r.message);
            return r.log_marginal_likelihood;
          },
          "X"_a, "y"_a,
          "Fits to inputs X (n, D) and targets y (n,) with the current hyper-parameters. Returns the log marginal "
          "likelihood. Raises InvalidArgument (NaN, sizes, duplicates) or NumericalError.")
      .def(
          "optimize_hyperparameters",
          [](Gp& gp, int restarts, int max_evaluations, std::uint64_t seed) {
            HyperOptOptions h;
            h.restarts = restarts;
            h.max_evaluations = max_evaluations;
            h.seed = seed;
            const HyperOptReport r = gp.optimizeHyperparameters(h);
            if (!r.usable()) raise(r.status, r.message);
            return py::dict("log_marginal_likelihood"_a = r.log_marginal_likelihood, "evaluations"_a = r.evaluations,
                            "status"_a = std::string(toString(r.status)), "seconds"_a = r.seconds);
          },
          "restarts"_a = 2, "max_evaluations"_a = 200, "seed"_a = 1,
          "Type-II maximum likelihood with NLopt L-BFGS from the current and `restarts` seeded starts.")
      .def(
          "predict",
          [](const Gp& gp, const Eigen::MatrixXd& Z) {
            Eigen::VectorXd mean, var;
            check(gp.predict(Z, &mean, &var));
            return py::make_tuple(mean, var);
          },
          "Z"_a, "Predictive mean and latent variance at the rows of Z (n, D), data units. Raises InvalidArgument for "
          "a non-finite row or the wrong number of columns.")
      .def(
          "mean_gradient",
          [](const Gp& gp, const Eigen::VectorXd& z) {
            if (z.size() != gp.inputDim()) raise(Status::kInvalidArgument, "mean_gradient: z has the wrong size");
            Eigen::VectorXd g(z.size());
            const double mu = gp.mean(z, g);
            return py::make_tuple(mu, g);
          },
          "z"_a, "(mean, d mean / d z) at one input z (D,). A non-finite z gives NaN and a NaN gradient.")
      .def_property_readonly("log_marginal_likelihood",
                             py::overload_cast<>(&Gp::logMarginalLikelihood, py::const_))
      .def_property_readonly("kernel", &Gp::kernel)
      .def_property_readonly("noise_sigma", &Gp::noiseSigma, "sigma_n in standardised units.")
      .def_property_readonly("noise_variance", &Gp::noiseVariance, "sigma_n^2 in data units.")
      .def_property_readonly("num_samples", &Gp::numSamples)
      .def_property_readonly("fitted", &Gp::fitted)
      .def(
          "save",
          [](const Gp& gp, const std::string& path, const std::vector<std::string>& input_names,
             const std::string& output_name) {
            ModelInfo info;
            info.input_names = input_names;
            info.output_name = output_name;
            check(saveModel(path, gp, info));
          },
          "path"_a, "input_names"_a = std::vector<std::string>(), "output_name"_a = "",
          "Writes a kinojgm model file (JSON).")
      .def_static(
          "load", [](const std::string& path) { return value(loadGaussianProcess<Kernel>(path)); }, "path"_a,
          "Reads a model file; raises IoError or ParseError.");
}

void bindGaussianProcesses(py::module_& m) {
  py::class_<RationalQuadraticKernel>(m, "RationalQuadraticKernel",
                                      "k(r) = sigma_f^2 (1 + r^2 / (2 alpha))^-alpha, ARD length scales (the paper's).")
      .def(py::init<int>(), "dim"_a = 1)
      .def(py::init([](double sf, const Eigen::VectorXd& l, double alpha) {
             if (!(sf > 0) || !(alpha > 0) || l.size() < 1 || !(l.array() > 0).all())
               raise(Status::kInvalidArgument, "RationalQuadraticKernel: sigma_f, length_scales, alpha must be > 0");
             return RationalQuadraticKernel(sf, l, alpha);
           }),
           "sigma_f"_a, "length_scales"_a, "alpha"_a)
      .def_property_readonly("sigma_f", &RationalQuadraticKernel::sigmaF)
      .def_property_readonly("length_scales", &RationalQuadraticKernel::lengthScales)
      .def_property_readonly("alpha", &RationalQuadraticKernel::alpha);
  py::class_<SquaredExponentialKernel>(m, "SquaredExponentialKernel", "k(r) = sigma_f^2 exp(-r^2 / 2), ARD length scales.")
      .def(py::init<int>(), "dim"_a = 1)
      .def(py::init([](double sf, const Eigen::VectorXd& l) {
             if (!(sf > 0) || l.size() < 1 || !(l.array() > 0).all())
               raise(Status::kInvalidArgument, "SquaredExponentialKernel: sigma_f and length_scales must be > 0");
             return SquaredExponentialKernel(sf, l);
           }),
           "sigma_f"_a, "length_scales"_a)
      .def_property_readonly("sigma_f", &SquaredExponentialKernel::sigmaF)
      .def_property_readonly("length_scales", &SquaredExponentialKernel::lengthScales);

  py::class_<GpOptions>(m, "GpOptions", "Options of an exact GaussianProcess.")
      .def(py::init<>())
      .def_readwrite("noise_sigma", &GpOptions::noise_sigma, "Initial sigma_n (standardised units).")
      .def_readwrite("standardize_inputs", &GpOptions::standardize_inputs)
      .def_readwrite("standardize_outputs", &GpOptions::standardize_outputs)
      .def_readwrite("allow_duplicate_inputs", &GpOptions::allow_duplicate_inputs)
      .def_readwrite("max_exact_samples", &GpOptions::max_exact_samples);

  bindGp<RationalQuadraticKernel>(m, "GaussianProcessRQ", "Exact GP with the rational-quadratic kernel.");
  bindGp<SquaredExponentialKernel>(m, "GaussianProcessSE", "Exact GP with the squared-exponential kernel.");

  py::class_<ResidualModelOptions>(m, "ResidualModelOptions", "Options of ResidualModel.fit().")
      .def(py::init<>())
      .def_readwrite("hyper_samples", &ResidualModelOptions::hyper_samples)
      .def_readwrite("seed", &ResidualModelOptions::seed)
      .def_property(
          "restarts", [](const ResidualModelOptions& o) { return o.hyper.restarts; },
          [](ResidualModelOptions& o, int r) { o.hyper.restarts = r; })
      .def_property(
          "max_evaluations", [](const ResidualModelOptions& o) { return o.hyper.max_evaluations; },
          [](ResidualModelOptions& o, int r) { o.hyper.max_evaluations = r; })
      .def_property(
          "num_inducing", [](const ResidualModelOptions& o) { return o.sparse.num_inducing; },
          [](ResidualModelOptions& o, int r) { o.sparse.num_inducing = r; });

  py::class_<ResidualModel>(m, "ResidualModel",
                            "Three sparse RQ GPs mapping velocity to the acceleration residual of the nominal model "
                            "(the GP of GP-MPC).")
      .def(py::init([](const ResidualModelOptions& o) {
             check(o.validate());
             return ResidualModel(o);
           }),
           "options"_a = ResidualModelOptions())
      .def(
          "fit",
          [](ResidualModel& rm, const Eigen::MatrixXd& X, const Eigen::MatrixXd& U, const Eigen::MatrixXd& X_next,
             double dt, const Vec3& e_f) {
            if (X.cols() != 13 || X_next.cols() != 13 || U.cols() != 4 || X.rows() != U.rows() ||
                X.rows() != X_next.rows())
              raise(Status::kInvalidArgument, "fit: X and X_next must be (n, 13), U (n, 4)");
            std::vector<Transition> log(static_cast<std::size_t>(X.rows()));
            for (Eigen::Index i = 0; i < X.rows(); ++i) {
              Transition& t = log[static_cast<std::size_t>(i)];
              t.x = X.row(i).transpose();
              t.u = U.row(i).transpose();
              t.x_next = X_next.row(i).transpose();
              t.dt = dt;
              t.e_f = e_f;
            }
            const ResidualFitReport r = rm.fit(log);
            if (!r.ok()) raise(r.status, r.message);
            return r.residual_rms;
          },
          "X"_a, "U"_a, "X_next"_a, "dt"_a, "e_f"_a = Vec3::Zero().eval(),
          "Fits to logged transitions: states X (n, 13), thrusts U (n, 4) [N], next states X_next (n, 13), step "
          "dt [s], the external force e_f [N] (world frame) the nominal model was given. Returns the RMS residual "
          "per axis [m/s^2].")
      .def("mean", [](const ResidualModel& rm, const State13& x) { return rm.mean(x); }, "x"_a,
           "Mean acceleration residual [m/s^2], world frame, at state x (13,).")
      .def("variance", &ResidualModel::variance, "x"_a, "Per-axis variance [m^2/s^4], world frame.")
      .def_property_readonly("fitted", &ResidualModel::fitted)
      .def("save", [](const ResidualModel& rm, const std::string& path) { check(saveModel(path, rm)); }, "path"_a)
      .def_static("load", [](const std::string& path) { return value(loadResidualModel(path)); }, "path"_a);
}

// ---------------------------------------------------------------- model and mpc
std::vector<MpcReferencePoint> toReference(const Eigen::Ref<const RowMatrixX3>& p, const py::object& v,
                                           const py::object& q, const py::object& w) {
  const auto n = static_cast<std::size_t>(p.rows());
  std::vector<MpcReferencePoint> ref(n);
  RowMatrixX3 V = RowMatrixX3::Zero(p.rows(), 3), W = RowMatrixX3::Zero(p.rows(), 3);
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> Q(p.rows(), 4);
  Q.setZero();
  Q.col(0).setOnes();
  if (!v.is_none()) V = v.cast<RowMatrixX3>();
  if (!w.is_none()) W = w.cast<RowMatrixX3>();
  if (!q.is_none()) Q = q.cast<Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>>();
  if (V.rows() != p.rows() || W.rows() != p.rows() || Q.rows() != p.rows())
    raise(Status::kInvalidArgument, "set_reference: p, v, q and w need the same number of rows");
  for (std::size_t k = 0; k < n; ++k) {
    const auto i = static_cast<Eigen::Index>(k);
    ref[k].p = p.row(i).transpose();
    ref[k].v = V.row(i).transpose();
    ref[k].q = toQuat(Q.row(i).transpose());
    ref[k].w = W.row(i).transpose();
  }
  return ref;
}

py::dict solutionDict(const MpcSolution& s) {
  Eigen::Matrix<double, Eigen::Dynamic, 13, Eigen::RowMajor> X(static_cast<Eigen::Index>(s.x.size()), 13);
  for (std::size_t k = 0; k < s.x.size(); ++k) X.row(static_cast<Eigen::Index>(k)) = s.x[k].transpose();
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> U(static_cast<Eigen::Index>(s.u.size()), 4);
  for (std::size_t k = 0; k < s.u.size(); ++k) U.row(static_cast<Eigen::Index>(k)) = s.u[k].transpose();
  return py::dict("status"_a = std::string(toString(s.status)), "message"_a = s.message, "ok"_a = bool(s),
                  "fallback"_a = s.fallback, "u0"_a = s.u0, "x"_a = X, "u"_a = U,
                  "sqp_iterations"_a = s.sqp_iterations, "qp_iterations"_a = s.qp_iterations, "cost"_a = s.cost,
                  "slack_max"_a = s.slack_max, "time_s"_a = s.time_s);
}

template <class M>
py::class_<M> bindMpc(py::module_& m, const char* name, const char* doc) {
  py::class_<M> cls(m, name, doc);
  cls.def_property_readonly("horizon", &M::horizon)
      .def_property_readonly("dt", [](const M& mpc) { return mpc.options().dt; }, "Shooting interval [s].")
      .def(
          "set_reference",
          [](M& mpc, const Eigen::Ref<const RowMatrixX3>& p, const py::object& v, const py::object& q,
             const py::object& w) { check(mpc.setReference(toReference(p, v, q, w))); },
          "p"_a, "v"_a = py::none(), "q"_a = py::none(), "w"_a = py::none(),
          "Sets the N + 1 reference points: positions p (N+1, 3) [m], optionally velocities v [m/s], attitudes q "
          "(N+1, 4) (w, x, y, z; default level) and body rates w [rad/s] (default 0).")
      .def(
          "set_flat_reference",
          [](M& mpc, const Eigen::Ref<const RowMatrixX3>& p, const Eigen::Ref<const RowMatrixX3>& v,
             const Eigen::Ref<const RowMatrixX3>& a, const Eigen::Ref<const RowMatrixX3>& j, const Vec3& a_ext) {
            if (v.rows() != p.rows() || a.rows() != p.rows() || j.rows() != p.rows())
              raise(Status::kInvalidArgument, "set_flat_reference: p, v, a, j need the same number of rows");
            std::vector<MpcReferencePoint> ref(static_cast<std::size_t>(p.rows()));
            for (Eigen::Index k = 0; k < p.rows(); ++k)
              ref[static_cast<std::size_t>(k)] = flatReferencePoint(p.row(k).transpose(), v.row(k).transpose(),
                                                                    a.row(k).transpose(), j.row(k).transpose(), 0.0,
                                                                    0.0, a_ext);
            check(mpc.setReference(ref));
          },
          "p"_a, "v"_a, "a"_a, "j"_a, "a_ext"_a = Vec3::Zero().eval(),
          "Reference from the flat outputs (position, velocity, acceleration, jerk; yaw 0) under an external "
          "acceleration a_ext [m/s^2] (the attitude follows from the thrust direction).")
      .def(
          "set_polytope",
          [](M& mpc, int k, const Eigen::Matrix<double, Eigen::Dynamic, 3>& A, const Eigen::VectorXd& b) {
            check(mpc.setPolytope(k, A, b));
          },
          "k"_a, "A"_a, "b"_a, "Soft corridor {p : A p <= b} (A (m, 3), b (m,)) for stage k in 1..N.")
      .def("clear_polytopes", &M::clearPolytopes)
      .def("reset", &M::reset, "Forgets the warm start.")
      .def(
          "step",
          [](M& mpc, const State13& x0, const Vec3& e_f) {
            requireFinite(x0, "step: x0");
            return solutionDict(mpc.step(x0, e_f));
          },
          "x0"_a, "e_f"_a = Vec3::Zero().eval(),
          "One real-time iteration (preparation + feedback) from state x0 (13,) with external force e_f [N]. "
          "Returns the solution as a dict (status, u0 (4,) [N], x (N+1, 13), u (N, 4), iterations, times).")
      .def(
          "step_u0",
          [](M& mpc, const State13& x0, const Vec3& e_f) {
            requireFinite(x0, "step_u0: x0");
            return Eigen::Vector4d(mpc.step(x0, e_f).u0);
          },
          "x0"_a, "e_f"_a = Vec3::Zero().eval(), "step(), returning only u0 (4,) [N] (the cheapest call).")
      .def(
          "solve",
          [](M& mpc, const State13& x0, const Vec3& e_f) {
            requireFinite(x0, "solve: x0");
            return solutionDict(mpc.solve(x0, e_f));
          },
          "x0"_a, "e_f"_a = Vec3::Zero().eval(), "Full SQP to convergence (or its iteration limit).");
  return cls;
}

void bindModelAndMpc(py::module_& m) {
  py::class_<QuadrotorParams>(m, "QuadrotorParams", "Quadrotor parameters (RotorS hummingbird defaults).")
      .def(py::init<>())
      .def_readwrite("mass", &QuadrotorParams::mass, "[kg]")
      .def_readwrite("arm_length", &QuadrotorParams::arm_length, "[m]")
      .def_readwrite("min_thrust", &QuadrotorParams::min_thrust, "Per rotor [N].")
      .def_readwrite("max_thrust", &QuadrotorParams::max_thrust, "Per rotor [N].")
      .def_readwrite("gravity", &QuadrotorParams::gravity, "[m/s^2]");

  using Model = QuadrotorModel<double>;
  py::class_<Model>(m, "QuadrotorModel",
                    "The paper's 13-state quadrotor: x = [p_W, v_W, q_W_B (w, x, y, z), w_B], u = 4 rotor thrusts [N].")
      .def(py::init([](const QuadrotorParams& p) {
             check(p.validate());
             return Model(p);
           }),
           "params"_a = QuadrotorParams())
      .def("step", [](const Model& mo, const State13& x, const Eigen::Vector4d& u, const Vec3& e_f,
                      double dt) { return State13(mo.rk4Step(x, u, e_f, dt)); },
           "x"_a, "u"_a, "e_f"_a = Vec3::Zero().eval(), "dt"_a = 0.05,
           "One RK4 step of dt [s] with thrusts u [N] and external force e_f [N] (world frame).")
      .def("derivative", [](const Model& mo, const State13& x, const Eigen::Vector4d& u,
                            const Vec3& e_f) { return State13(mo.derivative(x, u, e_f)); },
           "x"_a, "u"_a, "e_f"_a = Vec3::Zero().eval(), "dx/dt.")
      .def_static("hover_state", [](const Vec3& p) { return State13(Model::hoverState(p)); },
                  "p"_a = Vec3::Zero().eval(), "At rest, level, at p [m].")
      .def("hover_input", [](const Model& mo) { return Eigen::Vector4d(mo.hoverInput()); }, "Hover thrusts [N].");

  py::class_<MpcOptions>(m, "MpcOptions", "Options of Mpc / GpMpc.")
      .def(py::init<>())
      .def_readwrite("horizon", &MpcOptions::horizon, "N shooting intervals.")
      .def_readwrite("dt", &MpcOptions::dt, "Shooting interval T_s [s].")
      .def_readwrite("input_weight", &MpcOptions::input_weight)
      .def_readwrite("max_speed", &MpcOptions::max_speed, "Soft speed limit [m/s] (0: none).")
      .def_readwrite("max_polytope_faces", &MpcOptions::max_polytope_faces)
      .def_readwrite("sqp_max_iterations", &MpcOptions::sqp_max_iterations)
      .def_readwrite("time_budget_s", &MpcOptions::time_budget_s, "[s] (0: none).");

  bindMpc<Mpc<>>(m, "Mpc", "Nominal NMPC (Wu et al. 2021): multiple shooting, SQP-RTI over a Riccati IPM.")
      .def(py::init([](const MpcOptions& o, const QuadrotorParams& p) {
             check(o.validate());
             check(p.validate());
             return std::make_unique<Mpc<>>(o, p);
           }),
           "options"_a = MpcOptions(), "params"_a = QuadrotorParams());
  bindMpc<Mpc<ResidualModel>>(m, "GpMpc", "GP-MPC: the NMPC with a fitted ResidualModel added to the dynamics.")
      .def(py::init([](const ResidualModel& gp, const MpcOptions& o, const QuadrotorParams& p) {
             check(o.validate());
             check(p.validate());
             if (!gp.fitted()) raise(Status::kInvalidArgument, "GpMpc: the residual model is not fitted");
             return std::make_unique<Mpc<ResidualModel>>(o, p, gp);
           }),
           "residual"_a, "options"_a = MpcOptions(), "params"_a = QuadrotorParams());
}

}  // namespace
}  // namespace python
}  // namespace kinojgm

PYBIND11_MODULE(_kinojgm, m) {
  using namespace kinojgm::python;
  m.doc() = "kinojgm: quadrotor route search, GP models and MPC (C++ core; SI units, numpy arrays).";
  m.attr("__version__") = KINOJGM_VERSION;
  registerErrors(m);
  bindWorld(m);
  bindMap(m);
  bindSearch(m);
  bindGaussianProcesses(m);
  bindModelAndMpc(m);
}
