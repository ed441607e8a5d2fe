#pragma once
/// @file
/// Polytope: a convex polyhedron in H-representation {p : A p <= b}, the unit the
/// corridor decomposer produces and Mpc::setPolytope() consumes.

#include <Eigen/Core>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// A ball inside a polytope: its centre [m] and radius [m].
struct ChebyshevBall {
  Vec3 centre{Vec3::Zero()};  ///< [m], world frame.
  double radius{0.0};         ///< [m]; > 0 iff the polytope has a non-empty interior.
};

/// Convex polytope {p : A p <= b} in the world frame, one face a_i' p <= b_i per row.
///
/// The rows of A are unit normals (pointing out), so a_i' p - b_i is the signed
/// distance of p to face i's plane [m]. The decomposer's polytopes are bounded (a
/// local box is among their faces, unless every box face was redundant) and carry no
/// redundant face. To constrain an MPC stage, pass the rows as they are:
/// `mpc.setPolytope(k, poly.A, poly.b)` (FaceMatrix is the same type as
/// Mpc::FaceMatrix).
struct Polytope {
  /// Face normals, one per row (unit length).
  using FaceMatrix = Eigen::Matrix<double, Eigen::Dynamic, 3>;
  FaceMatrix A;       ///< Outward unit face normals, one per row.
  Eigen::VectorXd b;  ///< Offsets [m]: face i is a_i' p = b_i.

  /// The axis-aligned box [lo, hi]: six faces, in the order +x, -x, +y, -y, +z, -z.
  static Polytope box(const Vec3& lo, const Vec3& hi) {
    Polytope p;
    p.A.resize(6, 3);
    p.b.resize(6);
    for (int k = 0; k < 3; ++k) {
      p.A.row(2 * k) = Vec3::Unit(k).transpose();
      p.b[2 * k] = hi[k];
      p.A.row(2 * k + 1) = -Vec3::Unit(k).transpose();
      p.b[2 * k + 1] = -lo[k];
    }
    return p;
  }

  /// Number of faces (rows).
  int numFaces() const { return static_cast<int>(A.rows()); }
  /// True iff a_i' p <= b_i - margin for every face: p lies in the polytope shrunk by
  /// `margin` [m] (for unit normals, at least `margin` from every face plane). A
  /// polytope without faces contains everything. O(faces), no allocation.
  bool contains(const Vec3& p, double margin = 0.0) const {
    for (Eigen::Index i = 0; i < A.rows(); ++i)
      if (A(i, 0) * p.x() + A(i, 1) * p.y() + A(i, 2) * p.z() > b[i] - margin) return false;
    return true;
  }
  /// Largest a_i' p - b_i over the faces [m]: <= 0 inside, > 0 outside (how far
  /// outside, for unit normals, when one face is violated); -infinity without faces.
  double maxViolation(const Vec3& p) const;
  /// The polytope shrunk by `margin` [m]: b_i - margin |a_i| (allocates).
  Polytope shrunk(double margin) const;

  /// Chebyshev ball: the largest ball inside the polytope (a 4-variable LP, Seidel's
  /// algorithm), searched within |p_j| <= 1e4 m. kInfeasible for an empty polytope
  /// (a ball of radius >= 0 cannot be placed); kInvalidArgument for non-finite rows
  /// or more than 96 faces. Allocation-free.
  Result<ChebyshevBall> chebyshevBall() const;
  /// Vertices (every feasible intersection of three face planes, duplicates merged at
  /// 1e-9 m). O(faces^4); allocates. Empty for an empty or lower-dimensional set.
  std::vector<Vec3> vertices() const;
  /// Volume [m^3], exact up to rounding: the vertices, then a pyramid per face from
  /// their mean (faces as polygons sorted by angle). 0 for an empty, flat or
  /// unbounded (fewer than 4 vertices) polytope. O(faces^4); allocates: for
  /// diagnostics and benchmarks, not for control loops.
  double volume() const;
};

/// Chebyshev ball of the intersection of two polytopes (their faces stacked). A
/// positive radius certifies that they overlap with a non-empty interior.
/// kInfeasible when they do not intersect. Allocation-free.
Result<ChebyshevBall> intersectionChebyshevBall(const Polytope& p, const Polytope& q);

}  // namespace kinojgm
