#pragma once
/// @file
/// The map interface the route searchers are templated on (kinojgm::VoxelMap offers
/// it), and a compile-time check of it.

#include <cstdint>
#include <type_traits>
#include <utility>

#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// What KinoRs, KinoJss and GridAstar need from their `Map` type (C++17 has no
/// concepts, so this trait states it and the searchers static_assert it):
///
///   bool isFree(const Vec3& p, bool unknown_is_free) const;
///       p is free in the inflated occupancy layer (unknown cells count as free when
///       unknown_is_free); false outside the map's window and for non-finite p.
///   double resolution() const;
///       Voxel edge [m]. Voxel i covers [i * resolution, (i + 1) * resolution) on each
///       axis (the global grid of VoxelMap); the searchers sample every primitive at
///       most resolution / 2 apart, and GridAstar moves between voxel centres.
///   bool inWindow(const Vec3& p) const;
///       p lies inside the map's window (where the map knows anything).
///
/// Guarantee the searchers then give: every sample of a returned route lies in a voxel
/// that isFree() called free, and consecutive samples are at most resolution / 2
/// apart along the route, so every point of the route is within resolution / 4 of a
/// free-voxel point. With VoxelMap's voxel-gap inflation stencil (clearance() >=
/// inflation), the route keeps a clearance of at least inflation - resolution / 4 from
/// every occupied voxel: inflation 0.3 m at 0.1 m voxels clears a 0.25 m vehicle.
template <class Map, class = void>
struct IsSearchMap : std::false_type {};

/// Specialisation that detects the three members.
template <class Map>
struct IsSearchMap<
    Map, std::void_t<decltype(static_cast<bool>(std::declval<const Map&>().isFree(std::declval<const Vec3&>(), true))),
                     decltype(static_cast<double>(std::declval<const Map&>().resolution())),
                     decltype(static_cast<bool>(std::declval<const Map&>().inWindow(std::declval<const Vec3&>())))>>
    : std::true_type {};

namespace detail {

/// Whether Map offers `window()` returning a box with Vec3 `min` and `max` (VoxelMap does).
template <class Map, class = void>
struct HasWindow : std::false_type {};
template <class Map>
struct HasWindow<Map, std::void_t<decltype(Vec3(std::declval<const Map&>().window().min)),
                                  decltype(Vec3(std::declval<const Map&>().window().max))>> : std::true_type {};

/// Whether Map offers the index query `bool isFree(const Vec3i& voxel, bool) const` on
/// its global grid (VoxelMap does): cheaper than the point query when the voxel is
/// known. Detected by the exact member signature, because Eigen's converting
/// constructors would let a Vec3i "convert" to the point query's const Vec3& in an
/// unevaluated expression.
template <class Map, class = void>
struct HasVoxelQuery : std::false_type {};
template <class Map>
struct HasVoxelQuery<Map, std::void_t<decltype(static_cast<bool (Map::*)(const Vec3i&, bool) const>(&Map::isFree))>>
    : std::true_type {};

/// Whether Map has freeBlockMask(const Vec3i&, int, bool) (VoxelMap's block query).
template <class Map, class = void>
struct HasBlockQuery : std::false_type {};
template <class Map>
struct HasBlockQuery<Map, std::void_t<decltype(std::declval<const Map&>().freeBlockMask(
                              std::declval<const Vec3i&>(), 0, false))>> : std::true_type {};

/// isFree() of global voxel `idx` (edge `res`): the index query when Map has one, the
/// point query at the voxel centre otherwise (the same answer on the concept's grid).
template <class Map>
bool voxelIsFree(const Map& map, const Vec3i& idx, double res, bool unknown_is_free) {
  if constexpr (HasVoxelQuery<Map>::value) {
    return map.isFree(idx, unknown_is_free);
  } else {
    return map.isFree(Vec3((idx.x() + 0.5) * res, (idx.y() + 0.5) * res, (idx.z() + 0.5) * res), unknown_is_free);
  }
}

/// isFree() of the k^3 voxels from `first` as a mask (bit x + k y + k^2 z): the block
/// query when Map has one, k^3 voxelIsFree() calls otherwise.
template <class Map>
std::uint64_t voxelBlockMask(const Map& map, const Vec3i& first, int k, double res, bool unknown_is_free) {
  if constexpr (HasBlockQuery<Map>::value) {
    return map.freeBlockMask(first, k, unknown_is_free);
  } else {
    std::uint64_t mask = 0;
    int bit = 0;
    for (int z = 0; z < k; ++z)
      for (int y = 0; y < k; ++y)
        for (int x = 0; x < k; ++x, ++bit)
          if (voxelIsFree(map, Vec3i(first.x() + x, first.y() + y, first.z() + z), res, unknown_is_free))
            mask |= std::uint64_t{1} << bit;
    return mask;
  }
}

}  // namespace detail
}  // namespace kinojgm
