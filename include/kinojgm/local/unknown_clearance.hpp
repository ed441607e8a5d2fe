#pragma once
/// @file
/// UnknownClearance: keeps routes that must be safe (they end at rest in known free
/// space) a vehicle radius away from unknown space as well as from obstacles.
///
/// Why. VoxelMap's inflated layer counts observed occupied voxels only, so a voxel can
/// be known free and free in the inflated layer right next to unknown voxels, and
/// unknown space can hide an obstacle: the side of a trunk seen at a grazing angle, a
/// surface just outside the camera's field of view. A route through such voxels has
/// the inflation's clearance from what was seen, not from what is there (issue 10: a
/// route planned at 0.45 m inflation brought the vehicle to 0.31 m of a trunk that
/// was observed 0.25 s later, and to 0.19 m during the recovery). Checking, along a
/// route, that no unknown voxel lies within `radius` gives it that clearance from
/// everything unobserved too, so every obstacle point is either observed (and kept at
/// the inflation) or at least `radius` away.
///
/// Unknown space only shrinks while the vehicle looks around (the window's entering
/// slabs are far away), so a route that passed the check stays clear of unknown space
/// until it is replaced; new obstacles are the blocked-route check's business.
///
/// Cost: one map state query per stencil voxel (about 4/3 pi (r / res)^3, 123 for
/// r = 0.3 m at 0.1 m) per checked point; a route check samples every `spacing`
/// metres. The stencil is built once at construction.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "kinojgm/core/types.hpp"
#include "kinojgm/map/occupancy.hpp"
#include "kinojgm/search/route.hpp"

namespace kinojgm {

class UnknownClearance {
 public:
  /// Voxels whose cube comes within `radius` [m] of the centre voxel's cube (a
  /// conservative stencil: every voxel holding a point within radius of any point of
  /// the centre voxel), for a map of resolution `resolution` [m]; `blind` and `ramp`
  /// [m] as above.
  UnknownClearance(double radius, double resolution, double blind = 0.5, double ramp = 1.0)
      : radius_(radius), resolution_(resolution), blind_(blind), ramp_(std::max(ramp, 1e-9)) {
    const double reach = radius + resolution;  // isClearAround() looks up to radius + resolution / 2
    const int k = static_cast<int>(std::ceil(reach / resolution)) + 1;  // the gap is |d| - 1 voxels
    for (int z = -k; z <= k; ++z)
      for (int y = -k; y <= k; ++y)
        for (int x = -k; x <= k; ++x) {
          // Gap between the two cubes, in voxels, per axis: max(|d| - 1, 0).
          const Vec3 gap(std::max(std::abs(x) - 1, 0), std::max(std::abs(y) - 1, 0), std::max(std::abs(z) - 1, 0));
          const double g = gap.norm() * resolution;
          if (g <= reach + 1e-9) stencil_.push_back({Vec3i(x, y, z), g});
        }
    std::sort(stencil_.begin(), stencil_.end(), [](const Offset& a, const Offset& b) { return a.gap < b.gap; });
  }

  /// A direct-mapped memo of one double per voxel index (2^bits slots, the last value
  /// stored in a slot wins), cleared in O(1) by a generation count. For values that stay
  /// valid while a map does not change, here unknownGap().
  class Memo {
   public:
    explicit Memo(int bits = 12)
        : mask_((std::size_t{1} << bits) - 1), keys_(mask_ + 1, 0), values_(mask_ + 1, 0.0), gens_(mask_ + 1, 0) {}
    /// Forgets every value.
    void clear() {
      if (++gen_ == 0) {  // wrapped: reset the slots
        std::fill(gens_.begin(), gens_.end(), 0u);
        gen_ = 1;
      }
    }
    bool find(const Vec3i& c, double* value) const {
      const std::uint64_t k = key(c);
      const std::size_t i = slot(k);
      if (gens_[i] != gen_ || keys_[i] != k) return false;
      *value = values_[i];
      return true;
    }
    void store(const Vec3i& c, double value) {
      const std::uint64_t k = key(c);
      const std::size_t i = slot(k);
      keys_[i] = k;
      values_[i] = value;
      gens_[i] = gen_;
    }

   private:
    static std::uint64_t key(const Vec3i& c) {
      auto u = [](int v) { return static_cast<std::uint64_t>(static_cast<std::uint32_t>(v) & 0x1FFFFFu); };
      return u(c.x()) | (u(c.y()) << 21) | (u(c.z()) << 42);
    }
    std::size_t slot(std::uint64_t k) const {
      return static_cast<std::size_t>((k * 0x9E3779B97F4A7C15ull) >> 40) & mask_;
    }
    std::size_t mask_;
    std::vector<std::uint64_t> keys_;
    std::vector<double> values_;
    std::vector<std::uint32_t> gens_;
    std::uint32_t gen_{1};
  };

  /// Stencil query "is any voxel within radius of p unknown (or outside the window)?".
  ///
  /// Near the vehicle the radius is ramped down: no check within `blind` of it, then
  /// radius * (d - blind) / ramp up to the full radius at distance d = blind + ramp. A
  /// depth camera's frustum is narrow close to the lens (at 0.3 m the 60 deg vertical
  /// field of view spans 0.35 m) and the voxels around the vehicle itself are often never
  /// observed (behind and beside the lens), while the vehicle is there already and the
  /// space was in front of the camera on the way.

  double radius() const { return radius_; }
  std::size_t stencilSize() const { return stencil_.size(); }

  /// True when no voxel of the stencil within `radius` [m] (at most radius()) around
  /// p's voxel is Unknown or out of the window. `Map` needs toIndex(p) and state(idx).
  template <class Map>
  bool isClear(const Map& map, const Vec3& p, double radius) const {
    const Vec3i c = map.toIndex(p);
    for (const Offset& o : stencil_) {
      if (o.gap > radius + 1e-9) break;
      const CellState s = map.state(Vec3i(c + o.d));
      if (s == CellState::kUnknown || s == CellState::kOutOfWindow) return false;
    }
    return true;
  }

  /// True when no voxel whose centre lies within `radius` [m] of p is Unknown or out of
  /// the window, leaving out the voxels whose centre lies within `exempt_radius` [m] of
  /// `exempt` (the vehicle's own surroundings: it is there) that p is not heading for:
  /// p is no nearer to it than `exempt` or `anchor` (the start of the route p is on)
  /// is, or p - anchor points more than 60 deg away from it. So a route may leave or
  /// pass the unknown voxels the vehicle is beside (an unobserved voxel above a vehicle
  /// moving sideways), and come to rest where it starts, but not head for them:
  /// otherwise a vehicle could creep on, a few centimetres per replan, each route
  /// within the exempt radius of where the vehicle then was, into a face it never saw
  /// (issue 13, Table II seed 91 [0,2,0]: 0.04 m per replan backwards for 5 s, the
  /// camera 65 deg away, to 0.05 m of a trunk). The anchor keeps a route that starts
  /// where the vehicle should be (on its committed route, a few centimetres from where
  /// a hover drifted) from being refused for that drift. Centre distances,
  /// not the conservative cube gaps of isClear(), so that a point at `exempt` itself is
  /// clear whenever radius <= exempt_radius. radius <= radius() + resolution / 2. `Map`
  /// needs toCenter(idx) as well.
  template <class Map>
  bool isClearAround(const Map& map, const Vec3& p, double radius, const Vec3& exempt, double exempt_radius,
                     const Vec3& anchor) const {
    const Vec3i c = map.toIndex(p);
    const Vec3 centre = map.toCenter(c);
    const double r2 = radius * radius, e2 = exempt_radius * exempt_radius;
    for (const Offset& o : stencil_) {
      if (o.gap > radius + 1e-9) break;  // centre distances are >= the cube gap
      const Vec3 q = centre + o.d.cast<double>() * resolution_;
      const double dp2 = (q - p).squaredNorm();
      if (dp2 > r2) continue;
      const double de2 = (q - exempt).squaredNorm();
      if (de2 <= e2) {
        const Vec3 to_q = q - anchor, moved = p - anchor;
        const double da2 = to_q.squaredNorm();
        // Not nearer than before, or moving past it: more than 60 deg off its direction.
        if (dp2 >= std::min(de2, da2) || 4.0 * std::pow(std::max(moved.dot(to_q), 0.0), 2) <= moved.squaredNorm() * da2)
          continue;
      }
      const CellState s = map.state(Vec3i(c + o.d));
      if (s == CellState::kUnknown || s == CellState::kOutOfWindow) return false;
    }
    return true;
  }

  /// isClearAround() with the anchor at `exempt`.
  template <class Map>
  bool isClearAround(const Map& map, const Vec3& p, double radius, const Vec3& exempt, double exempt_radius) const {
    return isClearAround(map, p, radius, exempt, exempt_radius, exempt);
  }

  /// isClear() of a point at distance `from_vehicle` [m] from the vehicle, with the
  /// ramped radius.
  template <class Map>
  bool isClearAt(const Map& map, const Vec3& p, double from_vehicle) const {
    const double r = radius_ * std::clamp((from_vehicle - blind_) / ramp_, 0.0, 1.0);
    return r <= 0.0 || isClear(map, p, r);
  }

  /// The smallest stencil gap [m] from voxel c to an Unknown or out-of-window voxel, up
  /// to radius(); +infinity when there is none that near. isClear(map, p, r) for r <=
  /// radius() is exactly unknownGap(map, toIndex(p)) > r + 1e-9 (the same stencil in
  /// the same order), so one value per voxel answers every radius.
  template <class Map>
  double unknownGap(const Map& map, const Vec3i& c) const {
    for (const Offset& o : stencil_) {
      if (o.gap > radius_ + 1e-9) break;
      const CellState s = map.state(Vec3i(c + o.d));
      if (s == CellState::kUnknown || s == CellState::kOutOfWindow) return o.gap;
    }
    return std::numeric_limits<double>::infinity();
  }

  /// isClearAt() through `memo`, which remembers unknownGap() per voxel: the answers
  /// are the same while the map does not change (clear the memo when it does).
  template <class Map>
  bool isClearAt(const Map& map, const Vec3& p, double from_vehicle, Memo* memo) const {
    const double r = radius_ * std::clamp((from_vehicle - blind_) / ramp_, 0.0, 1.0);
    if (r <= 0.0) return true;
    const Vec3i c = map.toIndex(p);
    double gap;
    if (!memo->find(c, &gap)) {
      gap = unknownGap(map, c);
      memo->store(c, gap);
    }
    return gap > r + 1e-9;
  }

  /// True when every point of `route` from route time t0 on, sampled at most
  /// `spacing` [m] apart, isClearAt() with its distance from the route's position at t0
  /// (where the vehicle is).
  template <class Map>
  bool routeIsClear(const Map& map, const Route& route, double t0, double spacing = 0.05) const {
    const Vec3 first = route.sample(t0).p;
    const double dt = spacing / std::max(route.maxSpeed(), 0.1);
    for (double t = t0; t <= route.duration() + dt; t += dt) {
      const Vec3 p = route.sample(t).p;
      if (!isClearAt(map, p, (p - first).norm())) return false;
    }
    return true;
  }

 private:
  struct Offset {
    Vec3i d;
    double gap;  ///< Smallest distance between the two voxel cubes [m].
  };
  double radius_;
  double resolution_;
  double blind_;
  double ramp_;
  std::vector<Offset> stencil_;
};

}  // namespace kinojgm
