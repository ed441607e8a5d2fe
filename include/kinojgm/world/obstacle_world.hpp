#pragma once
/// @file
/// ObstacleWorld: the ground-truth environment (vertical cylinders and boxes), queried
/// through FCL and through exact analytic geometry.

#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// Axis-aligned box [min, max] in the world frame [m].
struct Aabb {
  Vec3 min{Vec3::Zero()};
  Vec3 max{Vec3::Zero()};
  bool contains(const Vec3& p) const { return (p.array() >= min.array()).all() && (p.array() <= max.array()).all(); }
  Vec3 size() const { return max - min; }
  Vec3 center() const { return 0.5 * (min + max); }
  /// Finite and max >= min on every axis.
  bool valid() const { return min.allFinite() && max.allFinite() && (max.array() >= min.array()).all(); }
};

/// A vertical (z-aligned) solid cylinder [m].
struct Cylinder {
  Vec2 center_xy{Vec2::Zero()};  ///< Axis position in the world x-y plane.
  double radius{0.5};            ///< > 0.
  double z_min{0.0};             ///< Bottom face height.
  double z_max{5.0};             ///< Top face height, > z_min.
};

/// A solid axis-aligned box [m].
struct Box {
  Vec3 min{Vec3::Zero()};
  Vec3 max{Vec3::Ones()};
};

namespace detail {
struct FclScene;
}  // namespace detail

/// The ground truth the simulator, the tests and the benchmarks measure against.
///
/// Obstacles are vertical cylinders and axis-aligned boxes whose footprint overlaps
/// the map bounds. Each one is also an FCL collision object registered in an FCL
/// dynamic-AABB-tree broad-phase manager (FCL 0.7's exact sphere-cylinder and
/// sphere-box narrow phase). Analytic queries go through a uniform 2-D bin grid over
/// the bounds (bins of `bin_size` metres holding the obstacles whose x-y extent
/// overlaps them), so their cost depends on the obstacles near the query, not on
/// all of them.
///
/// The map bounds are not obstacles: leaving them is reported by inBounds(), never
/// by collides(). A floor, where wanted, is an explicit Box (makeRandomForest adds
/// one by default).
///
/// Queries are const and safe to call concurrently; adding obstacles is not.
class ObstacleWorld {
 public:
  /// Resource limit: the most bins of the 2-D grid (4,194,304, about 100 MB of empty
  /// bins), at construction and when an obstacle reaching beyond the bounds grows it.
  static constexpr std::int64_t kMaxBins = std::int64_t{1} << 22;

  /// @throws std::invalid_argument if bounds are not finite, or have zero or negative
  /// extent, or bin_size is not finite and > 0, or the bounds need more than kMaxBins
  /// bins of bin_size (the message says so; use a larger bin_size).
  explicit ObstacleWorld(const Aabb& bounds, double bin_size = 1.0);
  ObstacleWorld(const ObstacleWorld& other);
  ObstacleWorld& operator=(const ObstacleWorld& other);
  ObstacleWorld(ObstacleWorld&& other) noexcept;
  ObstacleWorld& operator=(ObstacleWorld&& other) noexcept;
  ~ObstacleWorld();

  /// Adds a cylinder. kInvalidArgument for non-finite values, radius <= 0 or
  /// z_max <= z_min; kOutOfBounds if its footprint does not overlap the bounds, or
  /// reaches so far beyond them that the bin grid would exceed kMaxBins. Nothing is
  /// added on failure. Never throws.
  Check addCylinder(const Cylinder& c);
  /// Adds a box; same rules as addCylinder (max > min on every axis).
  Check addBox(const Box& b);

  const Aabb& bounds() const { return bounds_; }
  bool inBounds(const Vec3& p) const { return bounds_.contains(p); }
  const std::vector<Cylinder>& cylinders() const { return cylinders_; }
  const std::vector<Box>& boxes() const { return boxes_; }
  std::size_t numObstacles() const { return cylinders_.size() + boxes_.size(); }

  /// True if a sphere of `radius` [m] at p intersects an obstacle, decided by FCL
  /// (broad phase + exact sphere-primitive test). Touching counts as collision.
  /// A non-finite p or radius returns true (unsafe is the conservative answer).
  bool collides(const Vec3& p, double radius) const;

  /// Same answer as collides() from the analytic signed distance: distance(p) <= radius.
  bool collidesAnalytic(const Vec3& p, double radius) const;

  /// Exact signed Euclidean distance from p to the nearest obstacle surface [m]:
  /// positive outside every obstacle, negative inside one. +infinity for an empty
  /// world, NaN for a non-finite p. O(number of obstacles).
  double distance(const Vec3& p) const;

  /// min(distance(p), max_distance), visiting only the obstacles within max_distance
  /// of p (through the bin grid). The fast form for collision checking.
  double distance(const Vec3& p, double max_distance) const;

  /// Distance from p to the nearest obstacle as FCL's distance query computes it
  /// (GJK for sphere-cylinder, so agreement with distance() is to FCL's tolerance,
  /// about 1e-6 m). 0 when p is inside an obstacle; +infinity for an empty world.
  double distanceFcl(const Vec3& p) const;

  /// Swept-sphere test along the segment p0 -> p1 by conservative sphere tracing on
  /// the analytic distance: the step is distance - radius, but never below
  /// kSegmentMinStepFraction * radius (and 1 mm). Guarantee: if it returns false, a
  /// sphere of radius (1 - kSegmentMinStepFraction) * radius swept along the
  /// segment touches nothing, i.e. no collision deeper than 5 % of the radius
  /// is missed; a true answer is always a real contact of the full sphere at a
  /// sampled point. Non-finite input returns true.
  bool segmentCollides(const Vec3& p0, const Vec3& p1, double radius) const;

  /// Smallest step of segmentCollides() as a fraction of the radius.
  static constexpr double kSegmentMinStepFraction = 0.05;

  /// Distance along the ray origin + t * dir (dir need not be unit) to the first
  /// obstacle surface, for t in [0, max_range] [m]; +infinity when nothing is hit
  /// within max_range, 0 when the origin is inside an obstacle. Exact ray-cylinder
  /// and slab tests, visiting the bins the ray crosses in order (2-D DDA) and
  /// stopping at the first bin beyond the closest hit. A zero or non-finite dir, a
  /// non-finite origin or a negative max_range return +infinity.
  double raycast(const Vec3& origin, const Vec3& dir, double max_range) const;

  /// raycast() by testing every obstacle: the reference the tests and benchmarks
  /// compare the bin-grid traversal with.
  double raycastBruteForce(const Vec3& origin, const Vec3& dir, double max_range) const;

 private:
  struct Bins {
    double size{1.0};
    Vec2 origin{Vec2::Zero()};  ///< World x-y of the grid's lower corner.
    int nx{0};
    int ny{0};
    std::vector<std::vector<std::uint32_t>> cells;  ///< Obstacle ids per bin, row-major in x.
  };
  double signedDistanceTo(std::uint32_t id, const Vec3& p) const;
  double rayHit(std::uint32_t id, const Vec3& o, const Vec3& d, double max_t) const;
  // Grows the bin grid to cover the footprint; kOutOfBounds (grid unchanged) past kMaxBins.
  Check ensureBinsCover(double xmin, double ymin, double xmax, double ymax);
  void insertIntoBins(std::uint32_t id, double xmin, double ymin, double xmax, double ymax);
  void binRange(double xmin, double ymin, double xmax, double ymax, int* i0, int* j0, int* i1,
                int* j1) const;
  void rebuildFcl();

  Aabb bounds_;
  std::vector<Cylinder> cylinders_;
  std::vector<Box> boxes_;
  /// Obstacle id -> (is a box, index into cylinders_ or boxes_), in insertion order.
  struct Primitive {
    bool is_box{false};
    std::uint32_t index{0};
  };
  std::vector<Primitive> primitives_;
  Bins bins_;
  std::unique_ptr<detail::FclScene> fcl_;
};

}  // namespace kinojgm
