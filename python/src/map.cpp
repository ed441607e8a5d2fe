// Python bindings: VoxelMap, its parameters and CellState.
#include "common.hpp"

#include "kinojgm/map.hpp"
#include "kinojgm/world.hpp"

namespace kinojgm {
namespace python {

using namespace py::literals;

static py::dict toDict(const InsertStats& s) {
  return py::dict("points"_a = s.points, "rejected"_a = s.rejected, "truncated"_a = s.truncated,
                  "clipped"_a = s.clipped, "hit_voxels"_a = s.hit_voxels, "miss_voxels"_a = s.miss_voxels,
                  "flipped"_a = s.flipped);
}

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


}  // namespace python
}  // namespace kinojgm
