#pragma once
/// @file
/// GeodesicGuide: KinoJss's obstacle-aware heuristic field (internal). An A* from the
/// goal over a coarse abstraction of the map's voxels, exact in connectivity, gives
/// the geodesic distance to the goal.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "kinojgm/core/types.hpp"
#include "kinojgm/search/map_concept.hpp"

namespace kinojgm {
namespace detail {

template <class Map>
void probeWindowAlongAxes(const Map& map, const Vec3& p, double precision, double max_extent, Vec3* lo, Vec3* hi);

/// Extent of the map's window: Map::window() when it has one; otherwise, along the
/// axis lines through p, the largest offsets t- and t+ with inWindow(p -/+ t e_i),
/// found by doubling then bisection to `precision` (at most `max_extent` per side),
/// which is exact for a box window.
template <class Map>
void probeWindow(const Map& map, const Vec3& p, double precision, double max_extent, Vec3* lo, Vec3* hi) {
  if constexpr (HasWindow<Map>::value) {
    const auto box = map.window();
    *lo = box.min;
    *hi = box.max;
  } else {
    probeWindowAlongAxes(map, p, precision, max_extent, lo, hi);
  }
}

/// The probing part of probeWindow() (for maps without window()).
template <class Map>
void probeWindowAlongAxes(const Map& map, const Vec3& p, double precision, double max_extent, Vec3* lo, Vec3* hi) {
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      Vec3 dir = Vec3::Zero();
      dir[axis] = sign;
      double inside = 0.0, outside = precision;
      while (outside < max_extent && map.inWindow(Vec3(p + outside * dir))) {
        inside = outside;
        outside *= 2.0;
      }
      if (outside >= max_extent) {
        outside = max_extent;
        if (map.inWindow(Vec3(p + outside * dir))) inside = outside;
      }
      while (outside - inside > precision) {
        const double mid = 0.5 * (inside + outside);
        (map.inWindow(Vec3(p + mid * dir)) ? inside : outside) = mid;
      }
      if (sign < 0)
        (*lo)[axis] = p[axis] - inside;
      else
        (*hi)[axis] = p[axis] + inside;
    }
  }
}

/// The geodesic guide.
///
/// Abstraction: cells of k x k x k map voxels (k in [1, 4], so k^3 <= 64), aligned with
/// the map's global grid. A cell's free voxels (voxel centres free in the map) form a
/// 64-bit mask, split into its 26-connected components by bit-parallel flood fill
/// (separable 3 x 3 x 3 dilation by shifts). The graph's nodes are these components;
/// two components of 26-neighbouring cells are joined when some free voxel of one is
/// 26-adjacent to some free voxel of the other, at the distance between the cell
/// centres. Hence a node path exists exactly when a 26-connected path of free voxels
/// does: the abstraction neither leaks through thin walls (as "a cell is free if any
/// voxel is" would) nor closes narrow gaps (as "if its centre is" would). Every route
/// the searchers accept (samples in free voxels at most half a voxel apart) runs
/// through 26-adjacent free voxels, so a state whose component the search exhausted
/// without reaching cannot reach the goal.
///
/// Cost: one block query per cell touched (VoxelMap::freeBlockMask; k^3 point queries
/// on maps without it), no flood fill for all-free cells; no allocation after allocate() for regions
/// up to max_cells cells and max_nodes components.
class GeodesicGuide {
 public:
  /// Allocates for regions of up to max_cells cells (a larger region turns the guide
  /// off for that build).
  void allocate(std::size_t max_cells) {
    max_cells_ = max_cells;
    first_.reserve(max_cells);
    count_.reserve(max_cells);
    comps_.reserve(std::min<std::size_t>(max_cells, 1u << 22));
    heap_.reserve(std::min<std::size_t>(max_cells, 1u << 22));
  }

  /// Builds the field for `goal` over the window region [lo, hi] with cells of k
  /// voxels, by A* from the goal towards `start` (key d + |c - start|, consistent, so
  /// settled distances are exact graph distances). The search stops once its smallest
  /// key exceeds stretch * d(start) + margin, or the region is exhausted. False (guide
  /// off) when the region has more than max_cells cells or the goal or start voxel is
  /// outside it or not free.
  template <class Map>
  bool build(const Map& map, bool unknown_is_free, const Vec3& lo, const Vec3& hi, int k, const Vec3& start,
             const Vec3& goal, double stretch, double margin, std::size_t* queries) {
    active_ = false;
    if (k < 1 || k > 4) return false;
    setupMasks(k);
    res_ = map.resolution();
    cell_ = k * res_;
    inv_cell_ = 1.0 / cell_;
    inv_res_ = 1.0 / res_;
    goal_ = goal;
    start_ = start;
    for (int i = 0; i < 3; ++i) {
      origin_[i] = static_cast<int>(std::floor(lo[i] * inv_cell_));
      n_[i] = static_cast<int>(std::floor(hi[i] * inv_cell_)) - origin_[i] + 1;
      if (n_[i] < 1) return false;
    }
    const std::size_t total = static_cast<std::size_t>(n_[0]) * n_[1] * n_[2];
    if (total > max_cells_) return false;
    first_.assign(total, kUntouched);
    count_.assign(total, 0);
    comps_.clear();
    heap_.clear();
    settled_ = 0;
    complete_ = false;
    stop_ = 0.0;

    const std::int64_t gc = cellIndex(goal), sc = cellIndex(start);
    if (gc < 0 || sc < 0) return false;
    touch(map, unknown_is_free, gc, queries);
    const std::uint32_t gcomp = componentOf(goal, gc);
    if (gcomp == kNone) return false;
    const std::uint32_t scomp_cell = static_cast<std::uint32_t>(sc);
    active_ = true;
    comps_[gcomp].dist = 0.0f;
    heap_.push_back(Entry{static_cast<float>((centre(gc) - start).norm()), gcomp});

    constexpr double kS2 = 1.4142135623730951, kS3 = 1.7320508075688772;
    const float step[4] = {0.0f, static_cast<float>(cell_), static_cast<float>(kS2 * cell_),
                           static_cast<float>(kS3 * cell_)};
    double limit = std::numeric_limits<double>::infinity();
    const int nx = n_[0], ny = n_[1], nz = n_[2];
    while (!heap_.empty()) {
      std::pop_heap(heap_.begin(), heap_.end(), greater);
      const Entry e = heap_.back();
      heap_.pop_back();
      Comp& cur = comps_[e.comp];
      if (cur.settled) continue;
      if (e.f > limit) {
        stop_ = e.f;
        return true;  // stopped early, see distance()
      }
      cur.settled = 1;
      ++settled_;
      const float cd = cur.dist;
      const std::uint64_t cmask = cur.mask;
      const std::uint32_t ccell = cur.cell;
      if (ccell == scomp_cell && (cmask & voxelBit(start)) != 0) limit = stretch * cd + margin;
      const int cz = static_cast<int>(ccell / (static_cast<std::size_t>(nx) * ny));
      const int rem = static_cast<int>(ccell - static_cast<std::size_t>(cz) * nx * ny);
      const int cy = rem / nx, cx = rem % nx;
      for (int dz = -1; dz <= 1; ++dz) {
        const int z = cz + dz;
        if (z < 0 || z >= nz) continue;
        for (int dy = -1; dy <= 1; ++dy) {
          const int y = cy + dy;
          if (y < 0 || y >= ny) continue;
          for (int dx = -1; dx <= 1; ++dx) {
            const int x = cx + dx;
            if (x < 0 || x >= nx || (dx == 0 && dy == 0 && dz == 0)) continue;
            // Which voxels of the neighbour this component touches; none: no query.
            const std::uint64_t reach = cmask == full_ ? across_full_[(dz + 1) * 9 + (dy + 1) * 3 + dx + 1]
                                                       : across(cmask, dx, dy, dz);
            if (reach == 0) continue;
            const std::size_t c = (static_cast<std::size_t>(z) * ny + y) * nx + x;
            touch(map, unknown_is_free, static_cast<std::int64_t>(c), queries);
            if (count_[c] == 0) continue;
            const float nd = cd + step[(dx != 0) + (dy != 0) + (dz != 0)];
            float h = -1.0f;
            for (std::uint32_t j = first_[c]; j < first_[c] + count_[c]; ++j) {
              Comp& nb = comps_[j];
              if (nb.settled || (nb.mask & reach) == 0 || nd >= nb.dist) continue;
              nb.dist = nd;
              if (h < 0.0f) {
                const Vec3 q((origin_[0] + x + 0.5) * cell_, (origin_[1] + y + 0.5) * cell_,
                             (origin_[2] + z + 0.5) * cell_);
                h = static_cast<float>((q - start).norm());
              }
              heap_.push_back(Entry{nd + h, j});
              std::push_heap(heap_.begin(), heap_.end(), greater);
            }
          }
        }
      }
    }
    complete_ = true;
    return true;
  }

  bool active() const { return active_; }
  /// Components settled by the last build().
  std::size_t settled() const { return settled_; }

  /// Geodesic distance estimate from p to the goal [m], never below |p - goal|: the
  /// settled distance of p's component, corrected by how much nearer p is to the goal
  /// than its cell centre, minus the quantisation slack sqrt(3) cell. +infinity when the
  /// build exhausted the region without settling p's component (no route from p).
  /// |p - goal| when the guide is off, p is outside the region or its voxel is not
  /// free. For a component the early-stopped A* did not settle, the bound
  /// max(|p - goal|, F - |p - start| - slack), F the smallest key left (every unsettled
  /// node c has d(c) + |c - start| >= F).
  double distance(const Vec3& p) const {
    const double euclid = (p - goal_).norm();
    if (!active_) return euclid;
    const std::int64_t c = cellIndex(p);
    if (c < 0) return euclid;
    const double slack = 1.7320508075688772 * cell_;
    const std::uint32_t comp = first_[c] == kUntouched ? kNone : componentOf(p, c);
    if (comp == kNone || !comps_[comp].settled) {
      if (first_[c] != kUntouched && comp == kNone) return euclid;  // p's voxel is not free
      return complete_ ? std::numeric_limits<double>::infinity()
                       : std::max(stop_ - (p - start_).norm() - slack, euclid);
    }
    const double d = comps_[comp].dist + euclid - (centre(c) - goal_).norm() - slack;
    return std::max(d, euclid);
  }

 private:
  static constexpr std::uint32_t kUntouched = std::numeric_limits<std::uint32_t>::max();
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  struct Comp {
    std::uint64_t mask;
    float dist;
    std::uint32_t cell;
    std::uint8_t settled;
  };
  struct Entry {
    float f;  ///< d + |cell centre - start|
    std::uint32_t comp;
  };
  static bool greater(const Entry& a, const Entry& b) { return a.f > b.f || (a.f == b.f && a.comp > b.comp); }

  void setupMasks(int k) {
    if (k == k_ && full_ != 0) return;
    k_ = k;
    shift_[0] = 1;
    shift_[1] = k;
    shift_[2] = k * k;
    full_ = 0;
    for (int a = 0; a < 3; ++a) low_[a] = high_[a] = 0;
    for (int z = 0; z < k; ++z)
      for (int y = 0; y < k; ++y)
        for (int x = 0; x < k; ++x) {
          const std::uint64_t bit = std::uint64_t{1} << (x + k * y + k * k * z);
          full_ |= bit;
          const int c[3] = {x, y, z};
          for (int a = 0; a < 3; ++a) {
            if (c[a] == 0) low_[a] |= bit;
            if (c[a] == k - 1) high_[a] |= bit;
          }
        }
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) across_full_[(dz + 1) * 9 + (dy + 1) * 3 + dx + 1] = across(full_, dx, dy, dz);
  }
  std::uint64_t dilate1(std::uint64_t m, int a) const {
    return m | ((m & ~high_[a]) << shift_[a]) | ((m & ~low_[a]) >> shift_[a]);
  }
  std::uint64_t dilate(std::uint64_t m) const { return dilate1(dilate1(dilate1(m, 0), 1), 2); }
  /// Voxels of the neighbour cell at offset (dx, dy, dz) 26-adjacent to a voxel of m.
  std::uint64_t across(std::uint64_t m, int dx, int dy, int dz) const {
    const int d[3] = {dx, dy, dz};
    for (int a = 0; a < 3; ++a) {
      const int s = (k_ - 1) * shift_[a];
      if (d[a] > 0)
        m = (m & high_[a]) >> s;
      else if (d[a] < 0)
        m = (m & low_[a]) << s;
      else
        m = dilate1(m, a);
      if (m == 0) return 0;
    }
    return m;
  }

  /// Computes the free mask and components of cell c (once per build).
  template <class Map>
  void touch(const Map& map, bool unknown_is_free, std::int64_t c, std::size_t* queries) {
    if (first_[c] != kUntouched) return;
    const int nx = n_[0], ny = n_[1];
    const int cz = static_cast<int>(c / (static_cast<std::int64_t>(nx) * ny));
    const int rem = static_cast<int>(c - static_cast<std::int64_t>(cz) * nx * ny);
    const int cy = rem / nx, cx = rem % nx;
    const Vec3i v0((origin_[0] + cx) * k_, (origin_[1] + cy) * k_, (origin_[2] + cz) * k_);  // first voxel
    const std::uint64_t mask = voxelBlockMask(map, v0, k_, res_, unknown_is_free);
    *queries += static_cast<std::size_t>(k_ * k_ * k_);
    first_[c] = static_cast<std::uint32_t>(comps_.size());
    std::uint8_t n = 0;
    if (mask == full_) {  // the common case in open space: one component, no flood fill
      comps_.push_back(Comp{mask, std::numeric_limits<float>::infinity(), static_cast<std::uint32_t>(c), 0});
      count_[c] = 1;
      return;
    }
    std::uint64_t left = mask;
    while (left != 0) {
      std::uint64_t comp = left & (~left + 1);  // lowest free voxel
      for (;;) {
        const std::uint64_t grown = dilate(comp) & mask;
        if (grown == comp) break;
        comp = grown;
      }
      comps_.push_back(Comp{comp, std::numeric_limits<float>::infinity(), static_cast<std::uint32_t>(c), 0});
      ++n;
      left &= ~comp;
    }
    count_[c] = n;
  }

  std::uint64_t voxelBit(const Vec3& p) const {
    int local[3];
    for (int a = 0; a < 3; ++a) {
      const int v = static_cast<int>(std::floor(p[a] * inv_res_));
      const int base = static_cast<int>(std::floor(p[a] * inv_cell_)) * k_;
      local[a] = std::min(std::max(v - base, 0), k_ - 1);  // clamp guards rounding at cell borders
    }
    return std::uint64_t{1} << (local[0] + k_ * local[1] + k_ * k_ * local[2]);
  }
  std::uint32_t componentOf(const Vec3& p, std::int64_t c) const {
    const std::uint64_t bit = voxelBit(p);
    for (std::uint32_t j = first_[c]; j < first_[c] + count_[c]; ++j)
      if (comps_[j].mask & bit) return j;
    return kNone;
  }
  std::int64_t cellIndex(const Vec3& p) const {
    if (!p.allFinite()) return -1;
    int c[3];
    for (int i = 0; i < 3; ++i) {
      c[i] = static_cast<int>(std::floor(p[i] * inv_cell_)) - origin_[i];
      if (c[i] < 0 || c[i] >= n_[i]) return -1;
    }
    return (static_cast<std::int64_t>(c[2]) * n_[1] + c[1]) * n_[0] + c[0];
  }
  Vec3 centre(std::int64_t c) const {
    const std::int64_t z = c / (static_cast<std::int64_t>(n_[0]) * n_[1]);
    const std::int64_t rem = c - z * n_[0] * n_[1];
    const std::int64_t y = rem / n_[0], x = rem % n_[0];
    return Vec3((origin_[0] + x + 0.5) * cell_, (origin_[1] + y + 0.5) * cell_, (origin_[2] + z + 0.5) * cell_);
  }

  std::vector<std::uint32_t> first_;  ///< Per cell: index of its first component, or kUntouched.
  std::vector<std::uint8_t> count_;   ///< Per cell: number of components (0: no free voxel).
  std::vector<Comp> comps_;
  std::vector<Entry> heap_;
  std::size_t max_cells_{0};
  int origin_[3]{0, 0, 0};
  int n_[3]{0, 0, 0};
  int k_{0};
  int shift_[3]{1, 1, 1};
  std::uint64_t low_[3]{0, 0, 0};
  std::uint64_t high_[3]{0, 0, 0};
  std::uint64_t full_{0};
  std::uint64_t across_full_[27]{};  ///< across(full_, d) for the 27 offsets d.
  double res_{0.1};
  double cell_{0.4};
  double inv_cell_{2.5};
  double inv_res_{10.0};
  Vec3 goal_{Vec3::Zero()};
  Vec3 start_{Vec3::Zero()};
  std::size_t settled_{0};
  double stop_{0.0};
  bool complete_{false};
  bool active_{false};
};

}  // namespace detail
}  // namespace kinojgm
