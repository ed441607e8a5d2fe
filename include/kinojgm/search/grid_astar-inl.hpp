#pragma once
/// @file
/// Implementation of GridAstar<Map> (included by grid_astar.hpp).

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "kinojgm/core/timing.hpp"
#include "kinojgm/search/detail/geodesic_guide.hpp"
#include "kinojgm/search/grid_astar.hpp"

namespace kinojgm {

namespace detail {

/// Exact 26-connected grid distance between cells offset by d, in cell edges.
inline double octileDistance(const Vec3i& d) {
  int a = std::abs(d.x()), b = std::abs(d.y()), c = std::abs(d.z());
  if (a < b) std::swap(a, b);
  if (b < c) std::swap(b, c);
  if (a < b) std::swap(a, b);
  // a >= b >= c
  constexpr double kS2 = 1.4142135623730951, kS3 = 1.7320508075688772;
  return kS3 * c + kS2 * (b - c) + (a - b);
}

inline std::int64_t cellKey(const Vec3i& c) {
  constexpr std::int64_t kMask = (std::int64_t{1} << 21) - 1;
  return ((static_cast<std::int64_t>(c.x()) & kMask) << 42) | ((static_cast<std::int64_t>(c.y()) & kMask) << 21) |
         (static_cast<std::int64_t>(c.z()) & kMask);
}

inline std::size_t cellHash(std::int64_t key, std::size_t mask) {
  return static_cast<std::size_t>((static_cast<std::uint64_t>(key) * 0x9E3779B97F4A7C15ull) >> 20) & mask;
}

}  // namespace detail

template <class Map>
GridAstar<Map>::GridAstar(const Map& map, const GridAstarParams& params, std::size_t expected_cells)
    : map_(&map), params_(params) {
  if (Check c = params_.validate(); !c) throw std::invalid_argument(c.message());
  // The 26 moves in a fixed order (it decides ties through the insertion sequence).
  int m = 0;
  for (int k = 0; k < 27; ++k) {
    if (k == 13) continue;
    Move& mv = moves_[static_cast<std::size_t>(m++)];
    mv.d = Vec3i(k / 9 - 1, (k / 3) % 3 - 1, k % 3 - 1);
    mv.nnz = (mv.d.x() != 0) + (mv.d.y() != 0) + (mv.d.z() != 0);
    // Every voxel of the block the move crosses: each sub-move of d (its own voxel
    // included, the start's excluded), as bits x + 3 y + 9 z of the block around it.
    mv.need = 0;
    for (int mx = 0; mx <= (mv.d.x() != 0); ++mx)
      for (int my = 0; my <= (mv.d.y() != 0); ++my)
        for (int mz = 0; mz <= (mv.d.z() != 0); ++mz) {
          if (mx + my + mz == 0) continue;
          const int bit = (mx * mv.d.x() + 1) + 3 * (my * mv.d.y() + 1) + 9 * (mz * mv.d.z() + 1);
          mv.need |= std::uint32_t{1} << bit;
        }
  }
  // The dense index for the map's window as it is now, so that the first search does
  // not pay for it (5-6 ms at 20 x 20 x 1.4 m and 0.1 m).
  if constexpr (detail::HasWindow<Map>::value) {
    if (params_.dense_max_cells > 0) {
      const auto box = map.window();
      const double r = map.resolution();
      const Vec3i n = detail::voxelIndex(box.max, 1.0 / r) - detail::voxelIndex(box.min, 1.0 / r) + Vec3i::Ones();
      if ((n.array() > 0).all()) growDense(n);
    }
  }
  expected_cells = std::max<std::size_t>(expected_cells, 1024);
  std::size_t cap = 16;
  while (cap < 2 * expected_cells) cap <<= 1;
  keys_.assign(cap, 0);
  slots_.assign(cap, detail::kNoNode);
  mask_ = cap - 1;
  cells_.reserve(expected_cells);
  heap_.reserve(expected_cells);
}

template <class Map>
Vec3 GridAstar<Map>::centre(const Vec3i& c) const {
  return (c.cast<double>().array() + 0.5).matrix() * map_->resolution();
}

template <class Map>
bool GridAstar<Map>::traversable(const Vec3i& c) const {
  return detail::voxelIsFree(*map_, c, map_->resolution(), params_.unknown_is_free);
}

template <class Map>
void GridAstar<Map>::growTable() {
  const std::size_t cap = 2 * keys_.size();
  keys_.assign(cap, 0);
  slots_.assign(cap, detail::kNoNode);
  mask_ = cap - 1;
  for (std::uint32_t i = 0; i < cells_.size(); ++i) {
    if (cells_[i].dense) continue;
    const std::int64_t key = detail::cellKey(cells_[i].idx);
    std::size_t s = detail::cellHash(key, mask_);
    while (slots_[s] != detail::kNoNode) s = (s + 1) & mask_;
    keys_[s] = key;
    slots_[s] = i;
    cells_[i].slot = static_cast<std::uint32_t>(s);
  }
}

template <class Map>
std::uint32_t GridAstar<Map>::findOrAdd(const Vec3i& c, bool* added) {
  if (dense_) {
    const Vec3i r = c - dense_lo_;
    if ((r.array() >= 0).all() && (r.array() < dense_n_.array()).all()) {
      const std::size_t at = (static_cast<std::size_t>(r.z()) * dense_n_.y() + r.y()) * dense_n_.x() + r.x();
      std::uint32_t& slot = dense_index_[at];
      *added = slot == detail::kNoNode;
      if (*added) {
        slot = static_cast<std::uint32_t>(cells_.size());
        cells_.push_back(Cell{c, std::numeric_limits<double>::infinity(), detail::kNoNode,
                              static_cast<std::uint32_t>(at), false, true});
      }
      return slot;
    }
    // Outside the probed window (a non-box window): fall through to the hash table.
  }
  const std::int64_t key = detail::cellKey(c);
  std::size_t s = detail::cellHash(key, mask_);
  while (slots_[s] != detail::kNoNode) {
    if (keys_[s] == key) {
      *added = false;
      return slots_[s];
    }
    s = (s + 1) & mask_;
  }
  *added = true;
  const auto id = static_cast<std::uint32_t>(cells_.size());
  cells_.push_back(Cell{c, std::numeric_limits<double>::infinity(), detail::kNoNode, static_cast<std::uint32_t>(s), false,
                        false});
  keys_[s] = key;
  slots_[s] = id;
  if (2 * ++hashed_ > keys_.size()) growTable();
  return id;
}

template <class Map>
void GridAstar<Map>::growDense(const Vec3i& n) {
  // One more voxel per axis than needed: the same window probed from another start or
  // after a recentre can round to one voxel more along an axis, and every growth
  // refills the whole array (5-7 ms of a 20 x 20 m guide search that expands a few
  // hundred cells).
  const double total = static_cast<double>(n.x()) * n.y() * n.z();
  if (total > static_cast<double>(params_.dense_max_cells) || static_cast<double>(dense_index_.size()) >= total) return;
  const double padded = static_cast<double>(n.x() + 1) * (n.y() + 1) * (n.z() + 1);
  const double cap = padded <= static_cast<double>(params_.dense_max_cells) ? padded : total;
  dense_index_.assign(static_cast<std::size_t>(cap), detail::kNoNode);
}

template <class Map>
void GridAstar<Map>::heapPlace(std::size_t i, const HeapEntry& e) {
  heap_[i] = e;
  cells_[e.cell].heap_pos = static_cast<std::uint32_t>(i);
}

template <class Map>
void GridAstar<Map>::siftUp(std::size_t i) {
  const HeapEntry e = heap_[i];
  while (i > 0) {
    const std::size_t parent = (i - 1) / 2;
    if (!before(e, heap_[parent])) break;
    heapPlace(i, heap_[parent]);
    i = parent;
  }
  heapPlace(i, e);
}

template <class Map>
void GridAstar<Map>::siftDown(std::size_t i) {
  const HeapEntry e = heap_[i];
  const std::size_t n = heap_.size();
  for (;;) {
    std::size_t c = 2 * i + 1;
    if (c >= n) break;
    if (c + 1 < n && before(heap_[c + 1], heap_[c])) ++c;
    if (!before(heap_[c], e)) break;
    heapPlace(i, heap_[c]);
    i = c;
  }
  heapPlace(i, e);
}

template <class Map>
void GridAstar<Map>::pushHeap(const HeapEntry& e) {
  heap_.push_back(e);
  siftUp(heap_.size() - 1);
}

template <class Map>
void GridAstar<Map>::updateHeap(std::size_t i, const HeapEntry& e) {
  const bool earlier = before(e, heap_[i]);
  heap_[i] = e;
  if (earlier)
    siftUp(i);
  else
    siftDown(i);
}

template <class Map>
typename GridAstar<Map>::HeapEntry GridAstar<Map>::popHeap() {
  const HeapEntry top = heap_.front();
  cells_[top.cell].heap_pos = detail::kNoNode;
  const HeapEntry last = heap_.back();
  heap_.pop_back();
  if (!heap_.empty()) {
    heap_[0] = last;
    siftDown(0);
  }
  return top;
}

template <class Map>
GridPath GridAstar<Map>::search(const Vec3& start, const Vec3& goal) {
  GridPath out;
  search(start, goal, &out);
  return out;
}

template <class Map>
Status GridAstar<Map>::search(const Vec3& start, const Vec3& goal, GridPath* out) {
  Stopwatch watch;
  const Deadline deadline(params_.time_budget);
  out->points.clear();
  out->message.clear();
  out->length = 0.0;
  out->expanded = 0;
  auto finish = [&](Status s, const char* msg) {
    out->status = s;
    if (msg) out->message = msg;
    out->time_s = watch.seconds();
    return s;
  };
  if (!start.allFinite() || !goal.allFinite()) return finish(Status::kInvalidArgument, "GridAstar: non-finite input");
  if (!map_->inWindow(start) || !map_->inWindow(goal))
    return finish(Status::kOutOfBounds, "GridAstar: start or goal outside the map window");
  const double r = map_->resolution();
  const Vec3i s_idx = detail::voxelIndex(start, 1.0 / r);
  const Vec3i g_idx = detail::voxelIndex(goal, 1.0 / r);
  if (!traversable(s_idx)) return finish(Status::kStartInCollision, "GridAstar: start voxel not free");
  if (!traversable(g_idx)) return finish(Status::kGoalInCollision, "GridAstar: goal voxel not free");

  // Reset the table in O(cells used).
  // (Every used slot is cleared, so the tables are empty again and linear probing
  // needs no tombstones.)
  for (const Cell& c : cells_) {
    if (c.dense)
      dense_index_[c.slot] = detail::kNoNode;
    else
      slots_[c.slot] = detail::kNoNode;
  }
  cells_.clear();
  hashed_ = 0;
  dense_ = false;
  if (params_.dense_max_cells > 0) {
    Vec3 lo, hi;
    detail::probeWindow(*map_, start, 0.25 * r, 1e4, &lo, &hi);
    const Vec3i ilo = detail::voxelIndex(lo, 1.0 / r), ihi = detail::voxelIndex(hi, 1.0 / r);
    const Vec3i n = ihi - ilo + Vec3i::Ones();
    const double total = static_cast<double>(n.x()) * n.y() * n.z();
    if (total <= static_cast<double>(params_.dense_max_cells)) {
      growDense(n);
      dense_lo_ = ilo;
      dense_n_ = n;
      dense_ = true;
    }
  }
  heap_.clear();
  std::uint32_t seq = 0;
  const double w = params_.heuristic_weight;
  bool added = false;
  const std::uint32_t s_id = findOrAdd(s_idx, &added);
  cells_[s_id].g = 0.0;
  pushHeap(HeapEntry{w * r * detail::octileDistance(g_idx - s_idx), 0.0, seq++, s_id});

  constexpr double kS2 = 1.4142135623730951, kS3 = 1.7320508075688772;
  const double step_cost[4] = {0.0, r, kS2 * r, kS3 * r};
  // Offsets of the 26 moves in the dense index, for cells whose whole 3 x 3 x 3 block
  // lies inside it (the neighbour's slot is then the cell's plus the offset).
  std::array<std::ptrdiff_t, 26> dense_off{};
  if (dense_) {
    for (std::size_t m = 0; m < moves_.size(); ++m) {
      const Vec3i& d = moves_[m].d;
      dense_off[m] = (static_cast<std::ptrdiff_t>(d.z()) * dense_n_.y() + d.y()) * dense_n_.x() + d.x();
    }
  }
  while (!heap_.empty()) {
    const HeapEntry e = popHeap();
    Cell& cur = cells_[e.cell];
    if (cur.closed || e.g > cur.g) continue;
    cur.closed = true;
    const Vec3i ci = cur.idx;
    const double cg = cur.g;
    const std::uint32_t cid = e.cell;
    ++out->expanded;
    if (ci == g_idx) {
      for (std::uint32_t i = cid; i != detail::kNoNode; i = cells_[i].parent) out->points.push_back(centre(cells_[i].idx));
      std::reverse(out->points.begin(), out->points.end());
      out->length = cg;
      return finish(Status::kOk, nullptr);
    }
    if (out->expanded >= params_.max_expansions)
      return finish(Status::kMaxIterations, "GridAstar: expansion bound reached");
    if ((out->expanded & 1023u) == 0 && deadline.expired())
      return finish(Status::kTimeout, "GridAstar: time budget exhausted");
    // The 3 x 3 x 3 block around the cell in one map query.
    const auto block = static_cast<std::uint32_t>(
        detail::voxelBlockMask(*map_, Vec3i(ci - Vec3i::Ones()), 3, r, params_.unknown_is_free));
    const Vec3i rel = ci - dense_lo_;
    const bool interior = cur.dense && (rel.array() >= 1).all() && (rel.array() < dense_n_.array() - 1).all();
    const std::size_t cslot = cur.slot;
    for (std::size_t m = 0; m < moves_.size(); ++m) {
      const Move& mv = moves_[m];
      if ((block & mv.need) != mv.need) continue;
      const Vec3i& d = mv.d;
      const int nnz = mv.nnz;
      const Vec3i ni = ci + d;
      const double ng = cg + step_cost[nnz];
      std::uint32_t nid;
      if (interior) {
        // findOrAdd's dense branch without its bounds test and index arithmetic.
        const std::size_t at = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(cslot) + dense_off[m]);
        std::uint32_t& slot = dense_index_[at];
        if (slot == detail::kNoNode) {
          slot = static_cast<std::uint32_t>(cells_.size());
          cells_.push_back(Cell{ni, std::numeric_limits<double>::infinity(), detail::kNoNode,
                                static_cast<std::uint32_t>(at), false, true});
        }
        nid = slot;
      } else {
        nid = findOrAdd(ni, &added);
      }
      Cell& n = cells_[nid];  // after findOrAdd: cells_ may have grown
      if (n.closed || ng >= n.g) continue;
      n.g = ng;
      n.parent = cid;
      const HeapEntry ne{ng + w * r * detail::octileDistance(g_idx - ni), ng, seq++, nid};
      if (n.heap_pos == detail::kNoNode)
        pushHeap(ne);
      else
        updateHeap(n.heap_pos, ne);  // its one entry moves (decrease-key), with a new seq
    }
  }
  return finish(Status::kNoPath, "GridAstar: goal not reachable");
}

}  // namespace kinojgm
