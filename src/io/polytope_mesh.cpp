#include "kinojgm/io/polytope_mesh.hpp"

#include <algorithm>
#include <cmath>

namespace kinojgm {

PolytopeMesh polytopeMesh(const Polytope& poly) {
  PolytopeMesh mesh;
  mesh.vertices = poly.vertices();
  if (mesh.vertices.size() < 4) {
    mesh.vertices.clear();
    return mesh;
  }
  constexpr double kOnPlane = 1e-7;  // [m]; vertices() merges duplicates at 1e-9 m.
  std::vector<int> on;
  std::vector<std::pair<double, int>> by_angle;
  for (Eigen::Index f = 0; f < poly.A.rows(); ++f) {
    const Vec3 a = poly.A.row(f).transpose();
    const double n = a.norm();
    if (!(n > 0.0)) continue;
    const Vec3 normal = a / n;
    const double offset = poly.b[f] / n;
    on.clear();
    for (int i = 0; i < static_cast<int>(mesh.vertices.size()); ++i)
      if (std::fabs(normal.dot(mesh.vertices[static_cast<std::size_t>(i)]) - offset) <= kOnPlane) on.push_back(i);
    if (on.size() < 3) continue;
    Vec3 mean = Vec3::Zero();
    for (int i : on) mean += mesh.vertices[static_cast<std::size_t>(i)];
    mean /= static_cast<double>(on.size());
    // An orthonormal basis (u, w) of the face plane with u x w = normal, so that
    // increasing angle is counter-clockwise seen from outside.
    const Vec3 helper = std::fabs(normal.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    const Vec3 u = normal.cross(helper).normalized();
    const Vec3 w = normal.cross(u);
    by_angle.clear();
    for (int i : on) {
      const Vec3 d = mesh.vertices[static_cast<std::size_t>(i)] - mean;
      by_angle.emplace_back(std::atan2(d.dot(w), d.dot(u)), i);
    }
    std::sort(by_angle.begin(), by_angle.end());
    for (std::size_t k = 1; k + 1 < by_angle.size(); ++k)
      mesh.triangles.push_back({by_angle[0].second, by_angle[k].second, by_angle[k + 1].second});
  }
  return mesh;
}

}  // namespace kinojgm
