#pragma once
/// @file
/// CorridorDecomposer: convex obstacle-free polytopes along a route or a polyline,
/// from the occupied voxels of a map (KinoJGM's "corresponding polyhedron derived
/// from the Local Planner routes", after Liu et al. 2017).

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "kinojgm/core/status.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/corridor/corridor.hpp"
#include "kinojgm/corridor/corridor_options.hpp"
#include "kinojgm/corridor/polytope.hpp"
#include "kinojgm/map/voxel_map_params.hpp"
#include "kinojgm/search/route.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {

/// Diagnostics of the last CorridorDecomposer call.
struct CorridorStats {
  std::size_t polytopes{0};        ///< Polytopes made.
  std::size_t samples{0};          ///< Route samples (every sample_spacing) they contain.
  std::size_t splits{0};           ///< Segments halved because a sample fell outside.
  std::size_t box_shrinks{0};      ///< Retries with a smaller box (too many faces).
  std::size_t voxels_read{0};      ///< Voxels read from the map.
  std::size_t obstacle_voxels{0};  ///< Occupied surface voxels inside the local boxes.
  std::size_t obstacle_boxes{0};   ///< The boxes they were merged into (runs along z).
  std::size_t faces{0};            ///< Faces over all polytopes (after pruning).
  std::size_t lp_solves{0};        ///< Redundancy LPs solved.
  std::size_t ellipsoid_passes{0};   ///< FIRI: half-space passes over all polytopes.
  std::size_t mvie_newton_steps{0};  ///< FIRI: Newton steps of the inscribed ellipsoids.
  double time_s{0.0};              ///< Wall time [s].
};

/// Decomposes the free space along a path into convex polytopes (a safe flight
/// corridor), each guaranteed clear of the map's occupied voxels.
///
/// The path is sampled every `sample_spacing` and cut into straight segments (chords)
/// of at most `max_segment_length` that follow the samples within
/// `max_chord_deviation`. Around each chord:
///  1. the local box: the chord's bounding box grown by `box_half_size`, clipped to
///     the map's window;
///  2. the obstacles: every voxel whose cube comes within `margin` of the box and is
///     Occupied (or Unknown, with unknown_is_obstacle), reduced to the surface voxels
///     (a face neighbour not an obstacle) - a line from free space into an obstacle
///     touches a surface voxel first, so clearing the surface clears the interior -
///     and each run of surface voxels along z merged into one box (the union of
///     their cubes, so nothing is lost);
///  3. the faces, by `method`:
///     - `kLiu` (Liu et al. 2017, Sec. III): the ellipsoid (FindEllipsoid: semi-axis
///       |chord| / 2 along it, the second axis shrunk until the nearest obstacle
///       point lies on it, then the third), then (FindPolyhedron) repeatedly the
///       obstacle nearest in the ellipsoid's metric gives the plane tangent to the
///       scaled ellipsoid at its point nearest the chord;
///     - `kFiri` (Wang et al. 2022, Sec. V): from the ball with the chord as its
///       diameter, up to `firi_iterations` passes of the same greedy separation, each
///       plane tangent to the ellipsoid's level set at the box's point nearest in its
///       metric, each pass after the first around the maximum-volume ellipsoid
///       inscribed in the previous pass's polytope (detail/mvie.hpp, a log-barrier
///       Newton method), stopping early once that ellipsoid grows by less than
///       `firi_volume_tolerance`;
///     in both, the plane is moved onto the obstacle box grown by `margin` (its
///     support function, n'c - |n|'e - margin for a box of half-extents e at c), and
///     every obstacle beyond it is dropped. If the plane would cut the chord (or pass
///     within overlap_radius of it), the plane through the closest points of the
///     chord and the box is used instead (FIRI's restrictive inflation: the seed
///     stays inside); if even that one is closer than margin + overlap_radius, the
///     segment is infeasible;
///  4. redundant faces are removed (a witness point on the face strictly inside the
///     others keeps it; otherwise a 3-variable LP decides).
/// The cube treatment makes the guarantee exact: every point of a polytope lies at
/// least `margin` from every point of every occupied voxel's cube (tests check it by
/// brute force over every occupied voxel). Every sample of the path lies in the
/// polytope of its interval (a stretch whose samples do not is halved and redone),
/// and a ball of overlap_radius around each chord's end points is inside its
/// polytope, so consecutive polytopes overlap with a non-empty interior.
///
/// Map interface (`Map`): resolution(), window() -> Aabb, state(const Vec3&) ->
/// CellState, and forEachVoxelRow(lo, hi, f(const Vec3i& first, int count, row)) with
/// row[k] a CellState, over global voxel indices (voxel i covers [i r, (i + 1) r));
/// VoxelMap provides them.
///
/// Statuses: kOk; kInvalidArgument (non-finite point, empty or zero-length path);
/// kOutOfBounds (a sample outside the map's window); kStartInCollision (the first
/// point's voxel is an obstacle); kInfeasible (a segment comes closer than margin +
/// overlap_radius to an obstacle, or needs more than max_faces faces even in the
/// smallest box; the message names the segment and its interval); kTimeout /
/// kMaxIterations (time budget / max_polytopes: *out holds the polytopes made so far,
/// covering [0, out->coveredUntil()]). message() says why. On a failure other than
/// those two, *out is left empty.
///
/// Cost: O(voxels in the box + obstacle boxes x faces) per polytope (FIRI: times its
/// passes, plus 20 - 40 Newton steps of 9 unknowns per inscribed ellipsoid). The map is
/// read by rows into one bit grid (64-bit z columns) that also covers the boxes of the
/// path ahead (up to four times one box's volume), reused while the next boxes fit in
/// it; reading it is the largest cost. Measured on a camera-filled map
/// (docs/BENCHMARKS.md, corridor section), 499 trunks, CPU medians on a loaded 2-core
/// VM: Liu 27 - 31 us, 8.1 faces, 6.4 m^3 per polytope; FIRI 63 us, 8.0 faces, 7.0 m^3
/// (at 249 and 149 trunks: Liu 33 - 40 us, FIRI 57 - 66 us). Buffers are reserved at
/// construction and reused; after a first call (warm-up) with a path of the same size,
/// a call allocates nothing (the output polytopes reuse their storage when their face
/// counts repeat). Not thread-safe; one decomposer per thread.
template <class Map>
class CorridorDecomposer {
 public:
  /// @throws std::invalid_argument with CorridorOptions::validate()'s message.
  explicit CorridorDecomposer(const CorridorOptions& options = CorridorOptions{});

  const CorridorOptions& options() const { return options_; }

  /// Polytopes along a Route (intervals in route time [s]); samples every
  /// sample_spacing of arc length.
  Status decompose(const Route& route, const Map& map, Corridor* out);
  /// Polytopes along a polyline (intervals in arc length [m] from its first point).
  /// Duplicate consecutive points are skipped.
  Status decompose(const std::vector<Vec3>& polyline, const Map& map, Corridor* out);
  /// One polytope around the segment [p0, p1] (p0 == p1 allowed), with the same
  /// guarantees. kInvalidArgument, kOutOfBounds or kInfeasible as above.
  Status decomposeSegment(const Vec3& p0, const Vec3& p1, const Map& map, Polytope* out);

  /// Why the last call failed (empty after kOk).
  const std::string& message() const { return message_; }
  /// Diagnostics of the last call.
  const CorridorStats& stats() const { return stats_; }

 private:
  struct Face {
    Vec3 n{Vec3::Zero()};        // unit outward normal
    double b{0.0};               // n'x <= b
    Vec3 witness{Vec3::Zero()};  // a point on the plane expected inside the others
  };
  static constexpr int kMaxBuildFaces = 64;

  Status fail(Status s, std::string msg);
  Status finish(Status s, Corridor* out);
  Status checkSamples(const Map& map);
  Status decomposeSamples(const Map& map, Corridor* out);
  // Builds the polytope of chord [p0, p1] into *out; `what` names the segment in messages.
  Status build(const Map& map, const Vec3& p0, const Vec3& p1, std::size_t segment, Polytope* out);
  // One attempt with a given box; false (no status) when it needs too many faces.
  bool buildInBox(const Map& map, const Vec3& p0, const Vec3& p1, const Aabb& box, Status* status,
                  std::size_t segment);
  bool gatherObstacles(const Map& map, const Aabb& box);
  void resetToBox(const Aabb& box);
  // obs_q_: each box's point nearest the segment, moved towards it by the margin; false
  // (with *status) when a box comes within margin + overlap_radius of the segment.
  bool representativePoints(std::size_t segment, Status* status);
  // The faces of one method into faces_ (false: more than kMaxBuildFaces).
  bool liuFaces(const Aabb& box, std::size_t segment, Status* status);
  bool firiFaces(const Aabb& box, std::size_t segment, Status* status);
  // Greedy separation of obs_* around the ellipsoid (d, M = shape, Minv), in the order
  // of obs_d_; metric_nearest: each box's point nearest d in the metric, else obs_q_.
  bool greedyFaces(const Vec3& d, const Mat3& M, const Mat3& Minv, bool metric_nearest, std::size_t segment,
                   Status* status);
  void fitEllipsoid(const Vec3& p0, const Vec3& p1);
  int pruneRedundant();
  std::size_t greedyEnd(std::size_t s) const;

  CorridorOptions options_;
  std::string message_;
  CorridorStats stats_;

  // Path samples and their times (route time [s] or arc length [m]).
  std::vector<Vec3> samples_;
  std::vector<double> times_;
  // Obstacle boxes of the current local box (runs of surface voxels along z), their
  // representative points and ellipsoidal distances, active list.
  // Occupancy and surface bits of the grid [cache_lo_, cache_hi_): col_words_ words of
  // z bits per (x, y) column, columns in x-major order.
  std::vector<std::uint64_t> occ_;
  std::vector<std::uint64_t> surf_bits_;
  std::size_t col_words_{1};
  struct Run {  // surface voxels (x, y, z) for z in [z0, z1), global indices
    int x, y, z0, z1;
  };
  std::vector<Run> runs_;
  Vec3i cache_lo_{Vec3i::Zero()}, cache_hi_{Vec3i::Zero()};
  bool cache_valid_{false};
  std::size_t ahead_from_{0};  // first path sample whose box the grid may also cover
  std::vector<Vec3> obs_c_;  // obstacle boxes: centres and half-extents [m]
  std::vector<Vec3> obs_e_;
  std::vector<Vec3> obs_q_;
  std::vector<double> obs_d_;
  std::vector<int> active_;
  // Ellipsoid x = d + R diag(axes) u, |u| <= 1.
  Vec3 ell_d_{Vec3::Zero()};
  Mat3 ell_R_{Mat3::Identity()};
  Vec3 ell_axes_{Vec3::Ones()};
  // Faces of the polytope being built and which survive pruning.
  std::array<Face, kMaxBuildFaces> faces_{};
  std::array<bool, kMaxBuildFaces> keep_{};
  int num_faces_{0};
  std::array<Vec3, kMaxBuildFaces> mvie_a_{};  // FIRI: the faces handed to the MVIE
  std::array<double, kMaxBuildFaces> mvie_b_{};
  Vec3 seg0_{Vec3::Zero()}, seg1_{Vec3::Zero()};  // the segment being decomposed
  double res_{0.1};
};

}  // namespace kinojgm

#include "kinojgm/corridor/corridor_decomposer-inl.hpp"
