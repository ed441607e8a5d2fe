#pragma once
/// @file
/// AltitudeBandMap: a view of a search map that is free only within an altitude band.
///
/// Every vehicle knows its height above the ground, and a forward-looking depth camera
/// sees the ground only from a few metres ahead (at 1.3 m height and a 30 deg half
/// field of view, from 2.3 m on): a route diving towards the ground runs through
/// space the inflated layer knows nothing of (issue 10's soak: a flight came to 0.22 m
/// of the floor at 3 m/s). Planning on this view keeps every route, and the geometric
/// guide that picks the local goal, inside [z_min, z_max], as Fast-Planner and FASTER
/// do with their ground and ceiling limits.
///
/// The band is applied per voxel of the map's global grid (a voxel is in the band when
/// its centre is), so the point and the index queries agree, as the search map concept
/// (search/map_concept.hpp) requires. The view forwards VoxelMap's optional fast
/// queries (the voxel-index query, the 4x4x4 block query and window()), so KinoJss's
/// geodesic guide keeps its block reads. It holds a pointer to the map, which must
/// outlive it.

#include <algorithm>
#include <cstdint>
#include <utility>

#include "kinojgm/core/types.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {

/// The view (see the file comment). `Map` needs isFree (point and index), toIndex,
/// resolution, inWindow, window and freeBlockMask: VoxelMap.
template <class Map>
class AltitudeBandMap {
 public:
  /// The band [z_min, z_max] [m] of `map`.
  AltitudeBandMap(const Map& map, double z_min, double z_max) : map_(&map), z_min_(z_min), z_max_(z_max) {}

  const Map& map() const { return *map_; }
  double zMin() const { return z_min_; }
  double zMax() const { return z_max_; }

  /// Voxel edge [m].
  double resolution() const { return map_->resolution(); }
  /// The map's window.
  bool inWindow(const Vec3& p) const { return map_->inWindow(p); }
  /// The map's window, its z range cut to the band's voxels.
  Aabb window() const {
    Aabb w = map_->window();
    w.min.z() = std::max(w.min.z(), z_min_);
    w.max.z() = std::max(w.min.z(), std::min(w.max.z(), z_max_));
    return w;
  }
  /// The map's isFree() for voxels whose centre lies in the band, false otherwise.
  bool isFree(const Vec3& p, bool unknown_is_free) const {
    return p.allFinite() && isFree(map_->toIndex(p), unknown_is_free);
  }
  /// isFree() of global voxel idx.
  bool isFree(const Vec3i& idx, bool unknown_is_free) const {
    return inBand(idx.z()) && map_->isFree(idx, unknown_is_free);
  }
  /// The map's window test on a global voxel (the band changes no indices).
  bool inWindow(const Vec3i& idx) const { return map_->inWindow(idx); }
  /// The map's occupied voxels in `box` (obstacles exist whatever the band; used by
  /// planEscape's clearance).
  template <class F>
  void forEachOccupied(const Aabb& box, F&& f) const {
    map_->forEachOccupied(box, std::forward<F>(f));
  }
  /// Global voxel of p, and a voxel's centre: the map's (the band changes no indices).
  Vec3i toIndex(const Vec3& p) const { return map_->toIndex(p); }
  Vec3 toCenter(const Vec3i& idx) const { return map_->toCenter(idx); }
  /// The map's cell state (occupancy knowledge does not depend on the band; used by
  /// UnknownClearance, which asks what has been observed).
  auto state(const Vec3i& idx) const { return map_->state(idx); }
  /// The map's block query with the layers outside the band cleared.
  std::uint64_t freeBlockMask(const Vec3i& first, int k, bool unknown_is_free) const {
    std::uint64_t mask = map_->freeBlockMask(first, k, unknown_is_free);
    for (int z = 0; z < k; ++z) {
      if (inBand(first.z() + z)) continue;
      for (int i = 0; i < k * k; ++i) mask &= ~(std::uint64_t{1} << (z * k * k + i));
    }
    return mask;
  }

 private:
  bool inBand(int iz) const {
    const double zc = (iz + 0.5) * map_->resolution();
    return zc >= z_min_ && zc <= z_max_;
  }
  const Map* map_;
  double z_min_;
  double z_max_;
};

}  // namespace kinojgm
