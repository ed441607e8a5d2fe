#pragma once
// Shared pieces of the kinojgm Python module (python/src/*.cpp): the Status ->
// exception mapping and the numpy conversions. One translation unit per module
// keeps the compiler's per-unit inlining limits from de-optimising the bound code.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/map/voxel_map.hpp"
#include "kinojgm/search/search_result.hpp"

namespace kinojgm {
namespace python {

namespace py = pybind11;

using RowMatrixX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using State13 = Eigen::Matrix<double, 13, 1>;

/// Raises the kinojgm.Error subclass of s with the message (throws py::error_already_set).
[[noreturn]] void raise(Status s, const std::string& message);

/// Raises unless c is ok.
inline void check(const Check& c) {
  if (!c) raise(c.status(), c.message());
}
/// The value of r, or raises.
template <class T>
T value(Result<T>&& r) {
  if (!r) raise(r.status(), r.message());
  return std::move(*r);
}

/// Creates kinojgm.Error and its subclasses in m.
void registerErrors(py::module_& m);

/// Points as an (n, 3) array.
inline py::array_t<double> toArray(const std::vector<Vec3>& pts) {
  py::array_t<double> a({static_cast<py::ssize_t>(pts.size()), py::ssize_t{3}});
  auto r = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (py::ssize_t k = 0; k < 3; ++k) r(static_cast<py::ssize_t>(i), k) = pts[i](k);
  return a;
}

/// The rows of an (n, 3) array as points.
inline std::vector<Vec3> toPoints(const Eigen::Ref<const RowMatrixX3>& P) {
  std::vector<Vec3> out(static_cast<std::size_t>(P.rows()));
  for (Eigen::Index i = 0; i < P.rows(); ++i) out[static_cast<std::size_t>(i)] = P.row(i).transpose();
  return out;
}

/// A 3-vector argument: a float64 numpy array of 3 elements is read directly (the
/// Eigen caster goes through numpy's PyArray_CopyInto, a few microseconds per argument
/// when the caches are cold); anything else (lists, other dtypes) through the Eigen
/// caster. None gives `fallback`. Raises TypeError naming `what` for anything that is
/// not 3 numbers.
inline Vec3 toVec3(py::handle h, const char* what, const Vec3& fallback = Vec3::Zero()) {
  if (h.is_none()) return fallback;
  if (py::isinstance<py::array_t<double>>(h)) {
    const auto a = py::reinterpret_borrow<py::array>(h);
    if (a.ndim() == 1 && a.shape(0) == 3) {
      const char* d = static_cast<const char*>(a.data());
      const py::ssize_t s = a.strides(0);
      Vec3 v;
      for (int k = 0; k < 3; ++k) std::memcpy(&v(k), d + k * s, sizeof(double));
      return v;
    }
  }
  try {
    return h.cast<Vec3>();
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(what) + ": expected 3 numbers");
  }
}

/// (w, x, y, z) as a quaternion.
inline Quat toQuat(const Eigen::Vector4d& wxyz) { return Quat(wxyz(0), wxyz(1), wxyz(2), wxyz(3)); }

/// Raises InvalidArgument unless every entry of m is finite.
inline void requireFinite(const Eigen::Ref<const Eigen::MatrixXd>& m, const char* what) {
  if (!m.allFinite()) raise(Status::kInvalidArgument, std::string(what) + ": not finite");
}

void bindWorld(py::module_& m);
void bindMap(py::module_& m);
void bindSearch(py::module_& m);
void bindGaussianProcesses(py::module_& m);
void bindModelAndMpc(py::module_& m);
void bindFlight(py::module_& m);

}  // namespace python
}  // namespace kinojgm
