// Python bindings: ForestParams, make_random_forest, ObstacleWorld, DepthSensor.
#include "common.hpp"

#include "kinojgm/world.hpp"

namespace kinojgm {
namespace python {

using namespace py::literals;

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


}  // namespace python
}  // namespace kinojgm
