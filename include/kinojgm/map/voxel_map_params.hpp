#pragma once
/// @file
/// VoxelMapParams (resolution, sliding window, inflation, the log-odds sensor model,
/// ray range, distance field) and CellState, the answer of a map query.

#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// What a VoxelMap knows about one voxel. The numeric values are the two low bits
/// the map stores per cell (kOutOfWindow is never stored).
enum class CellState : std::uint8_t {
  kUnknown = 0,       ///< Never observed since the voxel entered the window.
  kFree = 1,          ///< Observed, and the occupancy policy says not occupied.
  kOccupied = 2,      ///< Observed, and the occupancy policy says occupied.
  kOutOfWindow = 3,   ///< The point lies outside the sliding window (or is not finite).
};

/// Stable name of a CellState ("Unknown", "Free", "Occupied", "OutOfWindow").
constexpr std::string_view toString(CellState s) noexcept {
  switch (s) {
    case CellState::kUnknown: return "Unknown";
    case CellState::kFree: return "Free";
    case CellState::kOccupied: return "Occupied";
    case CellState::kOutOfWindow: return "OutOfWindow";
  }
  return "Invalid";
}

/// How the inflation radius becomes the inflation stencil S, the set of voxel offsets
/// d (in voxels) such that an occupied voxel u makes every voxel u + d "inflated".
///
/// Both rules give a hard clearance guarantee, returned exactly by
/// BasicVoxelMap::clearance(): every point of a voxel that is free in the inflated
/// layer lies at least `clearance` from every point of every occupied voxel, where
///   clearance = resolution * min over d not in S of || max(|d| - 1, 0) ||
/// (componentwise; the distance between two closed voxel boxes offset by d).
enum class InflationStencil : std::uint8_t {
  /// d is in S iff the closed voxel boxes offset by d come closer than the inflation
  /// radius: resolution * ||max(|d| - 1, 0)|| < inflation. Guarantee:
  /// clearance >= inflation (equal to it up to 1e-9 relative rounding). For 0.3 m at
  /// 0.1 m the stencil has 7 x 7 rows, 311 voxels. The default: "inflation" then
  /// means the clearance the planner gets, e.g. vehicle radius plus margin.
  kVoxelGap,
  /// d is in S iff resolution * ||d|| <= inflation (voxel centres within the radius;
  /// the classical sphere stencil). Smaller stencil (123 voxels for 0.3 m at 0.1 m),
  /// weaker guarantee: clearance >= inflation - sqrt(3) * resolution (0.173 m for
  /// 0.3 m at 0.1 m; clearance() gives the exact figure).
  kCentreDistance,
};

/// Which implementation walks the rays of BasicVoxelMap::insertPointCloud. All give
/// the same map bit for bit (tests/voxel_map_test.cpp checks it on random scans).
enum class RayKernel : std::uint8_t {
  kAuto,    ///< AVX-512 when the CPU has it, else AVX2, else scalar (checked at run time).
  kScalar,  ///< The portable one-ray-at-a-time walk.
  kAvx2,    ///< The 8-ray AVX2 walk; validate() rejects it on a CPU without AVX2.
  kAvx512,  ///< The 16-ray AVX-512F walk; validate() rejects it on a CPU without AVX-512F.
};

/// Parameters of a VoxelMap. Defaults: 0.1 m voxels in a 20 x 20 x 5 m window,
/// OctoMap's sensor model (hit 0.7, miss 0.4, clamping 0.12 / 0.97, threshold 0.5),
/// 0.3 m inflation by the voxel-gap rule, 5 m ray range.
///
/// The window is centred on the vehicle in x and y (recenter()) and spans a fixed
/// z range. Voxels sit on a fixed global grid (voxel i covers
/// [i * resolution, (i + 1) * resolution) on each axis), so recentering never
/// resamples a cell.
struct VoxelMapParams {
  double resolution{0.1};            ///< Voxel edge [m], > 0.
  /// Window extent x, y, z [m]; each is rounded to a whole number of voxels (>= 1).
  /// x and y are centred on the last recenter() point, z is fixed.
  Vec3 window_size{20.0, 20.0, 5.0};
  /// Bottom of the fixed z range [m], rounded to the voxel grid: the window spans
  /// z in [round(z_min / res) * res, that + window voxels * res). The default -0.5 m
  /// keeps the ground plane z = 0 (where a forest's floor is) inside the window.
  double z_min{-0.5};
  /// Inflation radius [m], >= 0 and <= 20 voxels: the clearance the inflated layer
  /// guarantees (see InflationStencil for the exact rule).
  double inflation{0.3};
  InflationStencil stencil{InflationStencil::kVoxelGap};  ///< Rule that builds the stencil.
  double prob_hit{0.7};              ///< P(occupied | ray end in voxel), in (0.5, 1).
  double prob_miss{0.4};             ///< P(occupied | ray passes through voxel), in (0, 0.5).
  double clamp_min{0.12};            ///< Lower clamping probability of a cell, in (0, threshold).
  double clamp_max{0.97};            ///< Upper clamping probability, in (threshold, 1).
  double occupancy_threshold{0.5};   ///< A cell is occupied iff P >= this, in (0, 1).
  /// Longest ray [m], > 0 (+infinity allowed: no limit). A point farther than this
  /// from the sensor clears free space up to max_range along its ray and marks
  /// nothing occupied (OctoMap's insertPointCloud rule).
  double max_range{5.0};
  /// Maintain a Euclidean distance field (4 bytes per voxel more, and
  /// updateDistanceField() to refresh it).
  bool distance_field{false};
  /// Distances are capped at this value [m] (> 0, finite): it bounds the region an
  /// incremental update of the distance field must recompute.
  double distance_max{2.0};
  /// Ray walk used by insertPointCloud() (a speed choice only: the map is the same).
  RayKernel ray_kernel{RayKernel::kAuto};
  /// Threads insertPointCloud() walks the rays on, 1..64 (1: the calling thread
  /// only). With more, a scan of at least 2048 rays per thread is split into
  /// contiguous parts walked at once, each with its own per-scan marks (a window's
  /// worth of bytes per extra thread), merged once; the map and the InsertStats are
  /// the same as with one thread. Threads are started per scan (tens of
  /// microseconds each); the apply pass stays on the calling thread.
  int insert_threads{1};

  /// Ok, or kInvalidArgument naming the first offending field: non-finite values,
  /// resolution <= 0, window sizes <= 0 or more than 2^27 voxels in total, a window or
  /// z_min beyond 2^29 voxels from the origin, inflation < 0 or > 20 voxels,
  /// probabilities outside the ranges above, max_range <= 0, distance_max <= 0,
  /// ray_kernel kAvx2 (kAvx512) on a CPU or build without AVX2 (AVX-512F),
  /// insert_threads outside 1..64.
  Check validate() const;

  /// Voxels per axis: max(1, round(window_size / resolution)).
  Vec3i windowCells() const;
};

namespace detail {

/// One x-run of the inflation stencil: the offsets (dx, dy, dz) with |dx| <= half_width.
struct StencilRow {
  int dy{0};
  int dz{0};
  int half_width{0};
};

/// The inflation stencil of VoxelMapParams, as x-runs. Symmetric in every axis, and
/// every row is an interval (membership is monotone in |dx| under both rules).
struct InflationStencilTable {
  std::vector<StencilRow> rows;
  Vec3i extent{Vec3i::Zero()};  ///< Largest |d| per axis [voxels].
  std::size_t size{0};          ///< Number of offsets.
  double clearance{0.0};        ///< The guarantee of InflationStencil [m].
};

/// Builds the stencil for (valid) params and its exact clearance guarantee.
InflationStencilTable makeInflationStencil(const VoxelMapParams& params);

/// True when offset d belongs to the stencil of `rule` with radius r = inflation /
/// resolution [voxels]. The offset 0 always belongs.
bool inStencil(InflationStencil rule, double r, int dx, int dy, int dz);

}  // namespace detail
}  // namespace kinojgm
