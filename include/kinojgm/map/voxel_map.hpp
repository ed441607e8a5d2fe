#pragma once
/// @file
/// BasicVoxelMap (VoxelMap for the default log-odds policy): a body-centred
/// sliding-window occupancy grid filled from depth points, with an incrementally
/// maintained inflated layer and an optional Euclidean distance field.
///
/// This is the only view of the world the planners get (the environment is unknown
/// and revealed by the sensor, KinoJGM Sec. II; a body-centred sliding window as in
/// FASTER, Tordesillas et al., T-RO 2021, Sec. IV, to bound drift and memory).
///
/// Storage. The window is a box of nx x ny x nz voxels on the fixed global grid
/// (voxel g covers [g * res, (g + 1) * res) per axis). Cells live in ring buffers
/// along x and y: global voxel g is stored in slot (g mod n) on each axis, so
/// recenter() only resets the slots of the cells that leave (they are the slots of
/// the cells that enter) and never copies the window. Per voxel the map keeps the
/// policy value (4 bytes for log-odds), a 32-bit word holding the CellState in its
/// two low bits and the inflation count above them, and one byte of per-scan
/// bookkeeping: 9 bytes per voxel, 18 MB for the default 20 x 20 x 5 m window at
/// 0.1 m, 72 MB for the 40 x 40 x 5 m known map of Table I. The distance field adds
/// 8 bytes per voxel (the distances and the transform's scratch).
///
/// Ray casting. Each point's ray is walked with Amanatides & Woo's 3-D DDA in fixed
/// point (detail::Dda): crossing parameters are integers, so the walk is exact by
/// construction (it ends in the end point's voxel after exactly |delta index|_1
/// steps) and takes the same decisions as traceVoxels() for the same segment, ties
/// at edges and corners included. The per-scan marks that make every voxel update
/// once live in window-local order, so the walk never meets the ring's seams.
/// Insertion costs one step per voxel crossed per ray. On CPUs with AVX2 the walk
/// runs 8 rays at once (detail::walkRaysAvx2), on CPUs with AVX-512F 16
/// (detail::walkRaysAvx512), chosen at run time; same decisions, same map bit for
/// bit; VoxelMapParams::ray_kernel forces any walk. Measured in docs/BENCHMARKS.md
/// ("Hot kernels"): AVX2 1.1-1.4x the scalar walk, AVX-512 a further 5-20 %, 7.4-7.6x
/// OctoMap's insertPointCloud on one core.
///
/// Inflated layer and its guarantee. Each cell counts the occupied voxels u of the
/// window with u - cell in the stencil S of VoxelMapParams::stencil (occupied cells
/// count themselves). The count changes only when a cell flips between occupied and
/// not (one stencil pass, O(|S|)), so queries never dilate. isFree() is true iff the
/// count is 0 (and the cell is known free, or unknown with unknown_is_free). Then:
///
///   every point of a voxel that is free in the inflated layer lies at least
///   clearance() from every point of every occupied voxel of the window, where
///   clearance() = res * min over d not in S of ||max(|d| - 1, 0)||
///   (>= inflation for kVoxelGap, >= inflation - sqrt(3) * res for kCentreDistance).
///
/// What this means for the real obstacles depends on how voxels became occupied:
/// - loadWorld() is conservative: a voxel is occupied iff its closed box (grown by
///   1e-6 res) touches an obstacle, so every obstacle point of the window lies in an
///   occupied voxel, and a point whose voxel is free in the inflated layer is at
///   least clearance() from every obstacle inside the window (ObstacleWorld::distance
///   >= clearance() - 1e-9 m). Obstacles outside the window are not represented.
/// - insertPointCloud() marks the voxel of each end point, so the guarantee holds
///   with respect to the observed surface points still occupied; unobserved parts of
///   an obstacle are unknown, and unknown cells near a free one do not inflate it
///   (query with unknown_is_free = false to stay within observed free space).
/// A segment whose voxels are all free (segmentIsFree()) inherits the guarantee at
/// every point; points sampled every h along a path inherit it at the samples only,
/// so between samples the clearance can drop by h / 2.
///
/// Picking the inflation. To keep a sphere of radius r clear of a loaded world at
/// every sample a planner checks, any kVoxelGap inflation > r does (clearance() >=
/// inflation); the tests check r = 0.25 m with 0.26 m against FCL. kCentreDistance
/// needs inflation >= r + sqrt(3) * res, or read clearance() for the exact figure.
///
/// Thread safety: const queries may run concurrently; updates may not.
/// Errors: the constructor throws std::invalid_argument for invalid params; run-time
/// calls return a Status and never throw, print or abort.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/map/distance_transform.hpp"
#include "kinojgm/map/occupancy.hpp"
#include "kinojgm/map/ray_walk.hpp"
#include "kinojgm/map/voxel_map_params.hpp"
#include "kinojgm/map/voxel_traversal.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {

/// Diagnostics of one insertPointCloud() call.
struct InsertStats {
  std::size_t points{0};       ///< Points given.
  std::size_t rejected{0};     ///< Points skipped as not finite (or too far to represent).
  std::size_t truncated{0};    ///< Rays longer than max_range: cleared up to max_range, no hit.
  std::size_t clipped{0};      ///< Rays that left the window before their end (no hit).
  std::size_t hit_voxels{0};   ///< Distinct voxels updated with a hit.
  std::size_t miss_voxels{0};  ///< Distinct voxels updated with a miss (a hit in the same scan wins).
  std::size_t flipped{0};      ///< Voxels that became occupied or stopped being occupied.
};

/// Sliding-window occupancy grid, templated on the occupancy policy (see
/// occupancy.hpp for the policy interface). Use VoxelMap for OctoMap's log-odds.
///
/// Query interface for the searchers (template parameter `Map`): isFree(p,
/// unknown_is_free), state(p), inWindow(p), window(), resolution(),
/// segmentIsFree(a, b, unknown_is_free); for the corridor decomposer:
/// forEachOccupied(box, f) and distance(p).
template <class Occupancy = LogOddsOccupancy>
class BasicVoxelMap {
 public:
  using Value = typename Occupancy::Value;  ///< Per-cell value of the policy.

  /// Allocates the window (all cells Unknown) centred on x = y = 0.
  /// @throws std::invalid_argument with VoxelMapParams::validate()'s message.
  explicit BasicVoxelMap(const VoxelMapParams& params = VoxelMapParams{});

  // ---------------------------------------------------------------- geometry
  const VoxelMapParams& params() const { return params_; }
  const Occupancy& occupancy() const { return occ_; }
  /// The ray walk insertPointCloud() runs: kAvx512, kAvx2 or kScalar
  /// (params().ray_kernel with kAuto resolved for this CPU).
  RayKernel rayKernel() const {
    const RayKernel k = params_.ray_kernel;
    if (k == RayKernel::kScalar) return RayKernel::kScalar;
    if ((k == RayKernel::kAuto || k == RayKernel::kAvx512) && detail::cpuHasAvx512()) return RayKernel::kAvx512;
    return detail::cpuHasAvx2() ? RayKernel::kAvx2 : RayKernel::kScalar;
  }
  /// Voxel edge [m].
  double resolution() const { return res_; }
  /// Voxels per axis of the window.
  Vec3i windowCells() const { return Vec3i(nx_, ny_, nz_); }
  /// Global index of the window's lowest voxel.
  Vec3i windowOrigin() const { return origin_; }
  /// The window [m]: [origin * res, (origin + cells) * res]; points on the upper
  /// faces are outside (voxels are half-open).
  Aabb window() const {
    const Vec3 lo(origin_d_[0] * res_, origin_d_[1] * res_, origin_d_[2] * res_);
    const Vec3 hi((origin_d_[0] + dims_d_[0]) * res_, (origin_d_[1] + dims_d_[1]) * res_,
                  (origin_d_[2] + dims_d_[2]) * res_);
    return Aabb{lo, hi};
  }
  /// Number of voxels in the window.
  std::size_t numCells() const { return num_cells_; }
  /// Bytes held by the map's buffers (capacity, including scratch).
  std::size_t memoryBytes() const;

  /// The clearance the inflated layer guarantees [m] (see the file comment). Exact
  /// for the stencil in use.
  double clearance() const { return stencil_.clearance; }
  /// Number of offsets in the inflation stencil.
  std::size_t stencilSize() const { return stencil_.size; }
  /// Largest |offset| of the stencil per axis [voxels].
  Vec3i stencilExtent() const { return stencil_.extent; }

  /// Global voxel index floor(p / res) (computed as floor(p * (1 / res))). p must be
  /// finite and within 2^30 voxels of 0.
  Vec3i toIndex(const Vec3& p) const {
    return Vec3i(static_cast<int>(std::floor(p.x() * inv_res_)), static_cast<int>(std::floor(p.y() * inv_res_)),
                 static_cast<int>(std::floor(p.z() * inv_res_)));
  }
  /// Centre of voxel `idx` [m].
  Vec3 toCenter(const Vec3i& idx) const { return (idx.cast<double>().array() + 0.5).matrix() * res_; }
  /// True if p is finite and its voxel lies in the window.
  bool inWindow(const Vec3& p) const {
    std::size_t i = 0;
    return locate(p, &i);
  }
  /// True if voxel idx lies in the window.
  bool inWindow(const Vec3i& idx) const {
    std::size_t i = 0;
    return locate(idx, &i);
  }

  // ---------------------------------------------------------------- queries
  /// Occupancy of p's voxel: Unknown / Free / Occupied, or OutOfWindow (also for
  /// non-finite p). O(1).
  CellState state(const Vec3& p) const {
    std::size_t i = 0;
    return locate(p, &i) ? static_cast<CellState>(info_[i] & 3u) : CellState::kOutOfWindow;
  }
  /// state() of voxel idx.
  CellState state(const Vec3i& idx) const {
    std::size_t i = 0;
    return locate(idx, &i) ? static_cast<CellState>(info_[i] & 3u) : CellState::kOutOfWindow;
  }
  /// True iff p's voxel is in the window, no occupied voxel lies within its inflation
  /// stencil, and it is Free (or Unknown and unknown_is_free). The planners' query:
  /// one table load (about 7 ns with the index arithmetic), no dilation. See the
  /// file comment for the guarantee.
  bool isFree(const Vec3& p, bool unknown_is_free) const {
    std::size_t i = 0;
    if (!locate(p, &i)) return false;
    // info = count << 2 | state; an occupied cell counts itself, so the cell is
    // free iff info == kFree, or info == kUnknown when unknown cells are free.
    return (info_[i] | static_cast<std::uint32_t>(unknown_is_free)) == 1u;
  }
  /// isFree() of voxel idx.
  bool isFree(const Vec3i& idx, bool unknown_is_free) const {
    std::size_t i = 0;
    if (!locate(idx, &i)) return false;
    return (info_[i] | static_cast<std::uint32_t>(unknown_is_free)) == 1u;
  }
  /// isFree() of the k x k x k voxels from `first` (k in [1, 4]) as a bit mask, bit
  /// x + k y + k^2 z for voxel first + (x, y, z); voxels out of the window are not
  /// free. One call instead of k^3 (the route search's geodesic guide reads the map
  /// this way); k outside [1, 4] gives 0.
  std::uint64_t freeBlockMask(const Vec3i& first, int k, bool unknown_is_free) const {
    if (k < 1 || k > 4) return 0;
    const std::uint32_t unknown_bit = static_cast<std::uint32_t>(unknown_is_free);
    const long long lx0 = static_cast<long long>(first.x()) - origin_.x();
    std::uint64_t mask = 0;
    for (int z = 0; z < k; ++z) {
      const long long lz = static_cast<long long>(first.z()) + z - origin_.z();
      if (lz < 0 || lz >= nz_) continue;
      for (int y = 0; y < k; ++y) {
        const long long ly = static_cast<long long>(first.y()) + y - origin_.y();
        if (ly < 0 || ly >= ny_) continue;
        int sy = static_cast<int>(ly) + shift_y_;
        sy -= sy >= ny_ ? ny_ : 0;
        const std::size_t row = (static_cast<std::size_t>(lz) * static_cast<std::size_t>(ny_) +
                                 static_cast<std::size_t>(sy)) * static_cast<std::size_t>(nx_);
        for (int x = 0; x < k; ++x) {
          const long long lx = lx0 + x;
          if (lx < 0 || lx >= nx_) continue;
          int sx = static_cast<int>(lx) + shift_x_;
          sx -= sx >= nx_ ? nx_ : 0;
          if ((info_[row + static_cast<std::size_t>(sx)] | unknown_bit) == 1u)
            mask |= std::uint64_t{1} << (x + k * y + k * k * z);
        }
      }
    }
    return mask;
  }
  /// Occupied voxels of the window whose offset from idx lies in the stencil (0 out of
  /// the window). isFree() is "count == 0 and known (or unknown allowed)".
  std::uint32_t inflationCount(const Vec3i& idx) const {
    std::size_t i = 0;
    return locate(idx, &i) ? info_[i] >> 2 : 0u;
  }
  /// The policy value of voxel idx (log-odds for VoxelMap); prior() when unknown or
  /// out of the window.
  Value value(const Vec3i& idx) const {
    std::size_t i = 0;
    return locate(idx, &i) ? value_[i] : occ_.prior();
  }
  /// True iff a and b are in the window and every voxel the segment a -> b passes
  /// through (exact 3-D DDA, see traceVoxels()) is free in the sense of isFree(), so
  /// every point of the segment has the clearance guarantee. O(voxels crossed).
  bool segmentIsFree(const Vec3& a, const Vec3& b, bool unknown_is_free) const;

  /// Calls f(const Vec3& centre) for every Occupied voxel of the window whose centre
  /// lies in the closed box (Aabb::contains). Cost O(voxels of box ∩ window). Nothing
  /// for an invalid box.
  template <class F>
  void forEachOccupied(const Aabb& box, F&& f) const;
  /// Calls f(const Vec3i& idx, CellState s) for every voxel idx of the window with
  /// lo <= idx < hi per axis (global indices), x fastest, then y, then z; s is never
  /// kOutOfWindow. Voxels of the range outside the window are skipped. For callers
  /// that need every state of a box at once (the corridor decomposer reads Unknown as
  /// an obstacle on request). Cost O(voxels of [lo, hi) ∩ window), no allocation.
  template <class F>
  void forEachVoxel(const Vec3i& lo, const Vec3i& hi, F&& f) const;
  /// The states of `count` consecutive voxels along x (a row of forEachVoxelRow()).
  class StateRow {
   public:
    /// State of the k-th voxel of the row (k in [0, count)).
    CellState operator[](int k) const { return static_cast<CellState>(info_[k] & 3u); }

   private:
    friend class BasicVoxelMap;
    explicit StateRow(const std::uint32_t* info) : info_(info) {}
    const std::uint32_t* info_;
  };
  /// forEachVoxel() by rows: f(const Vec3i& first, int count, const StateRow& row) for
  /// each run of window voxels first + (k, 0, 0), k in [0, count), of the range (a row
  /// may come in two runs where it crosses the ring buffer's seam). For loops that
  /// classify many voxels (a tight loop over row[k] vectorises). No allocation.
  template <class F>
  void forEachVoxelRow(const Vec3i& lo, const Vec3i& hi, F&& f) const;
  /// Replaces *out by the centres forEachOccupied() visits (reusing its storage);
  /// returns their number.
  std::size_t occupiedCentres(const Aabb& box, PointCloud* out) const;

  /// Euclidean distance [m] from p's voxel centre to the nearest Occupied voxel
  /// centre of the window, capped at distance_max; 0 on occupied voxels. Unknown
  /// voxels count as free. As of the last updateDistanceField(). 0 outside the window
  /// or when the distance field is disabled (the conservative answer).
  double distance(const Vec3& p) const {
    std::size_t i = 0;
    return (!dist_.empty() && locate(p, &i)) ? static_cast<double>(dist_[i]) : 0.0;
  }
  /// distance() of voxel idx.
  double distance(const Vec3i& idx) const {
    std::size_t i = 0;
    return (!dist_.empty() && locate(idx, &i)) ? static_cast<double>(dist_[i]) : 0.0;
  }
  /// True when no insert, recenter, load or setState has changed occupancy since the
  /// last updateDistanceField() (always false when the field is disabled).
  bool distanceFieldUpToDate() const { return !dist_.empty() && num_dirty_ == 0; }

  // ---------------------------------------------------------------- updates
  /// Integrates one scan taken from `origin_W` (KinoJGM Sec. II's depth input):
  /// for each point a 3-D DDA ray (Amanatides & Woo) from the origin's voxel; the
  /// voxel of the end point gets a hit, every other traversed voxel a miss. Each
  /// voxel is updated at most once per call, hits winning over misses (OctoMap's
  /// computeUpdate()). Points farther than max_range clear free space up to
  /// max_range and mark nothing occupied (the voxel holding the truncated end gets
  /// no update, as in OctoMap). Rays are clipped to the window: a ray leaving it
  /// marks its voxels up to the boundary free and nothing occupied. Zero-length rays
  /// hit the origin's voxel. Non-finite points are skipped (counted in `rejected`).
  ///
  /// Cost O(voxels traversed) plus one stencil pass per flipped voxel; no allocation
  /// after the first calls (per-scan lists keep their capacity).
  /// kInvalidArgument for a non-finite origin or a null array with n > 0,
  /// kOutOfBounds when the origin is outside the window (recenter first, and keep
  /// the sensor within the z range); nothing is inserted then. The voxels a ray
  /// updates are exactly those traceVoxels(origin, end, resolution) visits inside
  /// the window.
  Result<InsertStats> insertPointCloud(const Vec3& origin_W, const Vec3* points_W, std::size_t n);
  /// insertPointCloud() of a whole point cloud.
  Result<InsertStats> insertPointCloud(const Vec3& origin_W, const PointCloud& points_W) {
    return insertPointCloud(origin_W, points_W.data(), points_W.size());
  }

  /// Moves the window so that its x-y centre is the voxel of c (z stays fixed): the
  /// cells that leave are reset to Unknown, the cells in both windows keep their
  /// values exactly, and the inflation counts near the moving faces are recomputed.
  /// O(cells leaving + cells within the stencil extent of the trailing faces); a move
  /// by a window width or more resets the whole window. A map that has not been
  /// written since construction or clear() only moves its origin (O(1): the first
  /// recenter on the vehicle). No allocation after warm-up.
  /// kInvalidArgument for non-finite c, kOutOfBounds beyond 2^29 voxels from 0.
  Check recenter(const Vec3& c);

  /// Loads the whole ground truth inside the window at once (for a known map, as in
  /// the paper's Table I route search): every voxel becomes known, Occupied
  /// (certainlyOccupied()) iff its closed box grown by 1e-6 * res touches an obstacle
  /// (cylinders and boxes, exactly), Free (certainlyFree()) otherwise. Replaces the
  /// previous contents; then rebuilds the inflated layer in bulk (second differences
  /// of runs of occupied voxels, O(cells + runs * stencil rows)). About 75 ms for
  /// 40 x 40 x 5 m at 0.1 m (8 M voxels, 499 pillars). Returns the number of
  /// occupied voxels.
  std::size_t loadWorld(const ObstacleWorld& world);

  /// Sets voxel idx to Occupied (certainlyOccupied()), Free (certainlyFree()) or
  /// Unknown (prior()), updating the inflated layer. kOutOfBounds outside the window,
  /// kInvalidArgument for CellState::kOutOfWindow.
  Check setState(const Vec3i& idx, CellState s);

  /// Resets every cell to Unknown (the window stays where it is). No work when no cell
  /// has been written since construction or the last clear().
  void clear();

  /// Makes this map's occupancy that of `other` while keeping this map's own
  /// inflation (and distance field settings): the window origin, every cell's policy
  /// value and state are copied, then the inflated layer is rebuilt in bulk (as
  /// loadWorld()) and the distance field marked for a full update. The result is the
  /// map this one would be had it been given the same scans, recenters and setState()
  /// calls as `other` (tested), so a second inflation of one sensor stream can be
  /// brought up to date only when it is read instead of at every scan. Cost: a copy
  /// of the window, a pass over its cells, and the stencils of the cells whose
  /// occupied bit differs (this map first follows other's window as recenter() does);
  /// when those are many (a first copy, a loaded world), the bulk rebuild instead:
  /// O(cells + runs * stencil rows), about 13 ms for the default 20 x 20 x 5 m window
  /// (BM_CopyOccupancy has both). kInvalidArgument unless both maps have the same
  /// resolution, window cells, z_min and occupancy probabilities; nothing changes then.
  Check copyOccupancyFrom(const BasicVoxelMap& other);

  /// Brings the distance field up to date: exact Felzenszwalb-Huttenlocher EDT over
  /// the regions changed since the last call, each grown by distance_max (what can
  /// change under the cap) and computed from the occupancy within a further
  /// distance_max (what can matter), so the result equals a full recomputation.
  /// After recenter() the entering slabs and trailing bands are recomputed.
  /// kInvalidArgument when distance_field is off.
  Check updateDistanceField();

 private:
  /// Half-open integer box [lo, hi).
  struct Box3i {
    Vec3i lo{Vec3i::Zero()};
    Vec3i hi{Vec3i::Zero()};
    bool empty() const { return (hi.array() <= lo.array()).any(); }
    long long volume() const {
      return empty() ? 0 : static_cast<long long>(hi.x() - lo.x()) * (hi.y() - lo.y()) * (hi.z() - lo.z());
    }
  };

  // Storage slot of local coordinates (0 <= l < n).
  std::size_t slot(int lx, int ly, int lz) const {
    int sx = lx + shift_x_;
    sx -= sx >= nx_ ? nx_ : 0;
    int sy = ly + shift_y_;
    sy -= sy >= ny_ ? ny_ : 0;
    return (static_cast<std::size_t>(lz) * static_cast<std::size_t>(ny_) + static_cast<std::size_t>(sy)) *
               static_cast<std::size_t>(nx_) +
           static_cast<std::size_t>(sx);
  }
  // Slot of p, or false when p is outside the window or not finite. The comparisons
  // run in double so that NaN and huge coordinates fail them before any conversion.
  bool locate(const Vec3& p, std::size_t* i) const {
    const double x = p.x() * inv_res_, y = p.y() * inv_res_, z = p.z() * inv_res_;
    // |v| < 2^52 rejects NaN and anything too far to convert; below that,
    // detail::floorToInt is exactly floor().
    constexpr double kLim = 4503599627370496.0;
    // (Bitwise on purpose: no branch per coordinate.)
    if (!(int{std::abs(x) < kLim} & int{std::abs(y) < kLim} & int{std::abs(z) < kLim})) return false;
    const auto lx = static_cast<std::uint64_t>(detail::floorToInt(x) - origin_.x());
    const auto ly = static_cast<std::uint64_t>(detail::floorToInt(y) - origin_.y());
    const auto lz = static_cast<std::uint64_t>(detail::floorToInt(z) - origin_.z());
    // Negative local coordinates wrap to huge unsigned values.
    if (!((lx < static_cast<std::uint64_t>(nx_)) & (ly < static_cast<std::uint64_t>(ny_)) &
          (lz < static_cast<std::uint64_t>(nz_))))
      return false;
    *i = slot(static_cast<int>(lx), static_cast<int>(ly), static_cast<int>(lz));
    return true;
  }
  bool locate(const Vec3i& g, std::size_t* i) const {
    const long long lx = static_cast<long long>(g.x()) - origin_.x();
    const long long ly = static_cast<long long>(g.y()) - origin_.y();
    const long long lz = static_cast<long long>(g.z()) - origin_.z();
    if (!((lx >= 0) & (lx < nx_) & (ly >= 0) & (ly < ny_) & (lz >= 0) & (lz < nz_))) return false;
    *i = slot(static_cast<int>(lx), static_cast<int>(ly), static_cast<int>(lz));
    return true;
  }
  // Local coordinates of a storage slot.
  void localOf(std::size_t i, int* lx, int* ly, int* lz) const;

  // Per-scan constants of the ray walks.
  struct RayContext {
    Vec3 origin{Vec3::Zero()};
    double o_vox[3]{0.0, 0.0, 0.0};  // origin in voxel units
    double fa[3]{0.0, 0.0, 0.0};     // its voxel (global, as doubles)
    int start[3]{0, 0, 0};           // its voxel (local)
    std::ptrdiff_t start_lin{0};     // its local linear index
    double range{0.0};
    double range2{0.0};
  };
  // One ray walk in fixed-point crossing keys (see detail::Dda), over local linear
  // indices; the same layout feeds the AVX2 and AVX-512 kernels.
  using RayLane = detail::RayWalk;
  bool setupRay(const RayContext& ctx, const Vec3& p, RayLane* lane, InsertStats* st) const;
  // Where one walk queues its voxels: per-scan marks (0 / 1 miss / 2 hit queued, by
  // local linear index, num_cells_ + 3 bytes), the hit and miss lists, and the
  // counters setupRay() and the walk keep (rejected, truncated, clipped).
  struct WalkOut {
    std::uint8_t* mark{nullptr};
    std::vector<std::uint32_t>* hits{nullptr};
    std::vector<std::uint32_t>* misses{nullptr};
    InsertStats* st{nullptr};
  };
  // An extra thread's walk buffers (params_.insert_threads > 1); its marks are all
  // zero between scans.
  struct WalkScratch {
    std::vector<std::uint8_t> mark;
    std::vector<std::uint32_t> hits, misses;
    InsertStats st;
  };
  void walk(const RayContext& ctx, const Vec3* points, std::size_t n, const WalkOut& out) const;
  void walkScalar(const RayContext& ctx, const Vec3* points, std::size_t n, const WalkOut& out) const;
  void walkAvx2(const RayContext& ctx, const Vec3* points, std::size_t n, const WalkOut& out) const;
  void walkAvx512(const RayContext& ctx, const Vec3* points, std::size_t n, const WalkOut& out) const;
  void walkThreaded(const RayContext& ctx, const Vec3* points, std::size_t n, InsertStats* st);
  std::size_t walkScratchBytes() const {
    std::size_t b = 0;
    for (const WalkScratch& w : walk_scratch_)
      b += w.mark.capacity() + (w.hits.capacity() + w.misses.capacity()) * sizeof(std::uint32_t);
    return b;
  }
  // Slot of the cell at local linear index lin = (z * ny + y) * nx + x.
  std::size_t slotOfLocal(std::uint32_t lin) const;
  // The apply pass of insertPointCloud over one queued list (hits, then misses).
  void applyQueued(const std::vector<std::uint32_t>& list, bool hit, InsertStats* st);
  void updateCell(std::size_t i, bool hit, InsertStats* st);
  void addStencil(std::size_t i, int delta);
  void addStencilClipped(int lx, int ly, int lz, std::uint32_t inc, const Box3i& clip);
  // recenter(): the incremental count update is used while (occupied cells it moves) x
  // (stencil rows) <= this x (cells a rebuild reads); measured with BM_Recenter.
  static constexpr double kRecenterBreakEven = 1.0;
  // copyOccupancyFrom(): the incremental count update is used while (cells whose
  // occupied bit flips) x (stencil rows) <= this x (cells of the window).
  static constexpr double kCopyBreakEven = 1.0;
  void recomputeCounts(const Box3i& local);
  /// recenter() to the window whose lowest corner is voxel `next` (same z): the same
  /// exact count update.
  void moveOrigin(const Vec3i& next);
  template <class F>
  void forEachRowSegment(const Box3i& local, F&& f) const;
  void resetLocalBox(const Box3i& local);
  void setOrigin(const Vec3i& origin);
  void markDirtyGlobal(const Box3i& global);
  void markDirtyLocal(const Box3i& local) {
    markDirtyGlobal(Box3i{local.lo + origin_, local.hi + origin_});
  }
  Box3i fullLocal() const { return Box3i{Vec3i::Zero(), windowCells()}; }

  VoxelMapParams params_;
  Occupancy occ_;
  detail::InflationStencilTable stencil_;
  double res_{0.1};
  double inv_res_{10.0};
  int nx_{1}, ny_{1}, nz_{1};
  std::size_t num_cells_{1};
  Vec3i origin_{Vec3i::Zero()};
  double origin_d_[3]{0.0, 0.0, 0.0};
  double dims_d_[3]{1.0, 1.0, 1.0};
  int shift_x_{0}, shift_y_{0};

  std::vector<Value> value_;
  std::vector<std::uint32_t> info_;  // count << 2 | CellState
  // True while no cell has been written since construction or clear(): every cell is
  // Unknown at the prior with count 0, every mark 0, the distance field at
  // distance_max. A move of the window then only sets the origin (the first recenter
  // on the vehicle reset most of the window's cells: 2-4 ms on the demo's 2 M cells).
  // Every writer of a cell resets it (conservatively: before it writes).
  bool pristine_{true};
  // Per scan, indexed by local linear index (z * ny + y) * nx + x: 0 untouched, 1
  // miss queued, 2 hit queued; the lists hold local linear indices. Three bytes of
  // padding past the last cell for the vector walks' 4-byte gathers.
  std::vector<std::uint8_t> mark_;
  std::vector<std::uint32_t> hit_list_;
  std::vector<std::uint32_t> miss_list_;
  std::vector<WalkScratch> walk_scratch_;  // params_.insert_threads - 1, made at the first threaded scan
  double inv_nx_{1.0}, inv_nxy_{1.0};
  // Flipped-cell bounding box of the current scan (local), for the distance field.
  Vec3i flip_lo_{Vec3i::Zero()}, flip_hi_{Vec3i::Zero()};

  // Scratch of recomputeCounts(): x-runs of occupied cells per source row (CSR).
  std::vector<std::uint32_t> run_begin_;
  std::vector<std::int32_t> runs_;
  std::vector<std::int32_t> row_buf_;
  // Scratch of recenter(): occupied cells near the moving faces, (x, y, z) local.
  std::vector<std::int32_t> moved_;
  // Scratch of copyOccupancyFrom(): the slots whose occupied bit flips.
  std::vector<std::uint32_t> flips_;

  // Distance field.
  int dist_cells_{0};                 // ceil(distance_max / res)
  std::vector<float> dist_;
  std::vector<std::int32_t> edt_grid_;
  Edt1dWorkspace edt_ws_;
  static constexpr int kMaxDirty = 4;
  std::array<Box3i, kMaxDirty> dirty_{};  // global coordinates
  int num_dirty_{0};
};

/// The map the planners use: OctoMap's clamped log-odds per voxel.
using VoxelMap = BasicVoxelMap<LogOddsOccupancy>;

}  // namespace kinojgm

#include "kinojgm/map/voxel_map-inl.hpp"

namespace kinojgm {
extern template class BasicVoxelMap<LogOddsOccupancy>;
}  // namespace kinojgm
