#pragma once
/// @file
/// PolytopeMesh: the boundary of an H-representation polytope as a triangle mesh, for
/// drawing corridors.

#include <array>
#include <vector>

#include "kinojgm/core/types.hpp"
#include "kinojgm/corridor/polytope.hpp"

namespace kinojgm {

/// A closed triangle mesh: vertices [m] and triangles as vertex indices, wound
/// counter-clockwise seen from outside (so their normals point out).
struct PolytopeMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;
};

/// The boundary of `poly`: Polytope::vertices(), then per face the vertices on its
/// plane (within 1e-7 m) sorted by angle around their mean and fanned into triangles.
/// Empty for an empty, flat or unbounded polytope (fewer than 4 vertices). A face
/// row of zero length is skipped. O(faces^4) through Polytope::vertices(); allocates.
PolytopeMesh polytopeMesh(const Polytope& poly);

}  // namespace kinojgm
