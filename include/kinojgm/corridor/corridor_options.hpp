#pragma once
/// @file
/// CorridorOptions: what CorridorDecomposer builds and how hard it tries.

#include <cstddef>
#include <string_view>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// Free-space decomposition methods of CorridorDecomposer. Liu's method is the
/// default: in the camera-filled benchmark of docs/BENCHMARKS.md (corridor section)
/// FIRI gives larger polytopes but costs more per polytope, and the rule is
/// that FIRI becomes the default only if it is both faster and larger.
enum class CorridorMethod {
  /// Liu et al., "Planning Dynamically Feasible Trajectories for Quadrotors Using Safe
  /// Flight Corridors in 3-D Complex Environments", RA-L 2017, Sec. III: an ellipsoid
  /// around the segment shrunk onto the nearest obstacles, then half-spaces tangent
  /// to it at the obstacles in order of ellipsoidal distance, inside a local box.
  kLiu = 0,
  /// FIRI, Wang et al., "Geometrically Constrained Trajectory Optimization for
  /// Multicopters", IEEE T-RO 2022, Sec. V (fast iterative region inflation): from an
  /// ellipsoid seeded on the segment, alternately (a) half-spaces tangent to the
  /// ellipsoid's level sets at the obstacles, kept from cutting the segment (the
  /// paper's restrictive inflation), and (b) the maximum-volume ellipsoid inscribed in
  /// the resulting polytope, until that volume stops growing.
  kFiri = 1,
};

/// Stable name of a method ("Liu", "FIRI").
constexpr std::string_view toString(CorridorMethod m) noexcept {
  switch (m) {
    case CorridorMethod::kLiu: return "Liu";
    case CorridorMethod::kFiri: return "FIRI";
  }
  return "Unknown";
}

/// Options of CorridorDecomposer. Defaults suit the 0.1 m VoxelMap and the routes the
/// searchers make with a 0.3 m voxel-gap inflation (their points keep >= 0.275 m
/// from every occupied voxel's cube, more than margin + overlap_radius).
struct CorridorOptions {
  CorridorMethod method{CorridorMethod::kLiu};  ///< Decomposition method.
  /// Most faces of a polytope after redundant ones are removed, >= 6 (the local box);
  /// 16 matches MpcOptions::max_polytope_faces. A segment whose polytope needs more
  /// is retried with a smaller box (max_box_shrinks times), then reported kInfeasible.
  int max_faces{16};
  /// Half-size of the local box [m] around each segment's bounding box, per axis, > 0:
  /// the polytope lies in it (Liu et al.'s local bounding box), and only the voxels
  /// within it plus `margin` are obstacles of that segment. Time and volume grow with
  /// it about linearly (docs/BENCHMARKS.md: 64 us and 3.8 m^3 per polytope at (0.8,
  /// 0.8, 0.6), 90 us and 6.2 m^3 at the default, in a 499-trunk forest).
  Vec3 box_half_size{1.0, 1.0, 0.8};
  /// Clearance [m] every point of a polytope keeps from every occupied voxel's cube
  /// (the vehicle radius plus a safety margin), >= 0. The polytopes are built already
  /// shrunk: their faces are the separating planes offset by this much.
  double margin{0.25};
  /// Longest straight segment a polytope is built around [m], > 0; longer stretches
  /// are split.
  double max_segment_length{1.0};
  /// Largest distance of a route sample from its segment's chord [m], > 0: curved
  /// stretches are split until their chords follow them this closely.
  double max_chord_deviation{0.03};
  /// Spacing of the route samples every polytope must contain [m], > 0.
  double sample_spacing{0.05};
  /// Radius of the ball around each segment's end points (and, by convexity, its
  /// chord) kept inside the polytope [m], >= 0; > 0 gives consecutive polytopes an
  /// intersection with a non-empty interior.
  double overlap_radius{0.01};
  /// Whether Unknown voxels are obstacles (true for a safe route that must stay in
  /// known free space; false lets a polytope extend into unknown space).
  bool unknown_is_obstacle{false};
  /// How many times a segment is retried with a box shrunk by 0.6 when its polytope
  /// needs more than max_faces faces, >= 0.
  int max_box_shrinks{3};
  /// Work bound: most polytopes per call, >= 1 (kMaxIterations beyond, with those made).
  std::size_t max_polytopes{1000};
  /// FIRI only: most half-space passes per polytope, >= 1 (each pass after the first
  /// follows a maximum-volume inscribed ellipsoid, so 1 is a single pass around the
  /// seed ball). 2 by measurement (docs/BENCHMARKS.md): in the camera-map benchmark,
  /// 3 or 4 passes changed the mean volume by -0.3 to +0.04 % at 1.4 - 1.7x the time.
  int firi_iterations{2};
  /// FIRI only: the passes stop once the inscribed ellipsoid's volume grew by less
  /// than this fraction over the previous one, >= 0.
  double firi_volume_tolerance{0.02};
  /// FIRI only: most Newton steps of one maximum-volume inscribed ellipsoid (over all
  /// its barrier stages), >= 1; the ellipsoid is inscribed whatever stopped it.
  int mvie_max_newton{60};
  /// Wall-clock budget [s] per call; <= 0 means unlimited. Past it: kTimeout with the
  /// polytopes made so far (they cover the start of the route).
  double time_budget{0.0};

  /// kInvalidArgument with the offending field for non-finite or out-of-range values.
  Check validate() const;
};

}  // namespace kinojgm
