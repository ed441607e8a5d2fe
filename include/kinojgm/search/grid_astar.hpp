#pragma once
/// @file
/// GridAstar: geometric A* over the voxels of a map's inflated layer. It decides
/// whether a route query is solvable at all (DESIGN.md: "a query is solvable when a
/// geometric grid A* at the map's inflated resolution finds a path"), for the Table I
/// reproduction, the tests and users.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/status.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/search/detail/search_core.hpp"
#include "kinojgm/search/map_concept.hpp"

namespace kinojgm {

/// Parameters of GridAstar.
struct GridAstarParams {
  /// Weight w of the heuristic, f = g + w h, >= 1. 1 gives shortest grid paths; any
  /// w >= 1 answers solvability exactly (A* is complete on a finite graph whatever the
  /// weight), larger w just faster.
  double heuristic_weight{1.0};
  /// Whether unknown cells count as free.
  bool unknown_is_free{true};
  /// Bound on expanded cells (the window size bounds it anyway), >= 1; reaching it
  /// returns kMaxIterations.
  std::size_t max_expansions{20000000};
  /// Wall-clock budget [s]; <= 0 means unlimited. Past it: kTimeout.
  double time_budget{0.0};
  /// When the map's window (probed along the axes through the start) has at most this
  /// many voxels, cells are indexed by a dense array over it (4 bytes per voxel, with
  /// one voxel of headroom per axis; allocated at construction for a map with window(),
  /// else at the first search that needs it), else by a hash table. 0: always hash.
  std::size_t dense_max_cells{1u << 25};

  /// kInvalidArgument for heuristic_weight < 1 or not finite, max_expansions < 1, NaN budget.
  Check validate() const;
};

/// Result of GridAstar::search.
struct GridPath {
  /// kOk (path found), kNoPath (the goal's component is not reachable), kTimeout,
  /// kMaxIterations, kStartInCollision / kGoalInCollision (the voxel of the start /
  /// goal is not free), kOutOfBounds (outside the window), kInvalidArgument (NaN).
  Status status{Status::kNoPath};
  std::string message;
  /// Voxel centres from the start's voxel to the goal's [m] (empty unless kOk).
  std::vector<Vec3> points;
  double length{0.0};          ///< Length of the polyline of voxel centres [m].
  std::size_t expanded{0};     ///< Cells expanded.
  double time_s{0.0};          ///< Wall time [s].

  bool ok() const { return status == Status::kOk; }
};

/// 26-connected A* on the global voxel grid of `Map` (voxel i covers
/// [i r, (i + 1) r), r = map.resolution()), a voxel being traversable when its centre
/// is free in the inflated layer (map.isFree(centre, unknown_is_free)).
///
/// No corner cutting: a move to a diagonal neighbour is allowed only when every voxel
/// of the 2 x 2 (x 2) block it crosses is traversable, so the polyline of voxel
/// centres lies entirely inside traversable voxels, which is exactly what the
/// kinodynamic searchers' collision check accepts: a query GridAstar calls
/// unsolvable has no route for them either (up to the voxelisation of the start and
/// goal). Costs: r, sqrt(2) r, sqrt(3) r; heuristic the exact 26-connected octile
/// distance (consistent). Ties break towards larger g, then insertion order.
///
/// Memory: the cells touched (index, g, parent, open-list position, flags: 40 bytes
/// each), reserved at construction for `expected_cells` and grown beyond, indexed by a
/// dense array over the window when it fits GridAstarParams::dense_max_cells (allocated
/// at construction for a map with window(), else at the first search), by a hash
/// table otherwise; the open list, one 24-byte entry per open cell (an indexed binary
/// heap: a better g moves the cell's entry, so the list holds the frontier only, and a
/// pop costs log of the frontier, not of every push; 1.4x faster than a heap of
/// duplicates on BM_GridAstarSolvability, the same expansions). Cost per expansion: one
/// 3 x 3 x 3 block query of the map (freeBlockMask when it has one) and the heap; a
/// cell whose block lies inside the dense index finds its neighbours' entries by fixed
/// offsets (1.22x on BM_GridAstarSolvability, the same expansions). Not thread-safe.
template <class Map>
class GridAstar {
  static_assert(IsSearchMap<Map>::value,
                "GridAstar<Map>: Map needs isFree(const Vec3&, bool), resolution() and inWindow(const Vec3&)");

 public:
  /// @throws std::invalid_argument with GridAstarParams::validate()'s message.
  explicit GridAstar(const Map& map, const GridAstarParams& params = GridAstarParams{},
                     std::size_t expected_cells = 1u << 20);

  const GridAstarParams& params() const { return params_; }
  void setMap(const Map& map) { map_ = &map; }

  /// Searches from the voxel of `start` to the voxel of `goal`, into *out (its storage
  /// reused). Returns out->status.
  Status search(const Vec3& start, const Vec3& goal, GridPath* out);
  /// By value.
  GridPath search(const Vec3& start, const Vec3& goal);

 private:
  struct Cell {
    Vec3i idx;
    double g;
    std::uint32_t parent;
    std::uint32_t slot;  ///< Its slot in the hash table or the dense index.
    bool closed;
    bool dense;          ///< Indexed by the dense array (else by the hash table).
    std::uint32_t heap_pos{detail::kNoNode};  ///< Index of its open-list entry, kNoNode when none.
  };
  struct HeapEntry {
    double f;
    double g;
    std::uint32_t seq;
    std::uint32_t cell;
  };
  /// One of the 26 moves: offset, non-zero axes, and the block bits it needs free.
  struct Move {
    Vec3i d{Vec3i::Zero()};
    int nnz{0};
    std::uint32_t need{0};
  };
  /// Pop order: smaller f first, then larger g, then earlier insertion.
  static bool before(const HeapEntry& a, const HeapEntry& b) {
    if (a.f != b.f) return a.f < b.f;
    if (a.g != b.g) return a.g > b.g;
    return a.seq < b.seq;
  }
  // The open list: a binary heap holding one entry per open cell (Cell::heap_pos is
  // its index), so a better g moves the cell's entry instead of adding another.
  /// Grows the dense index to hold a window of n voxels (with headroom), within
  /// dense_max_cells.
  void growDense(const Vec3i& n);
  void heapPlace(std::size_t i, const HeapEntry& e);
  void siftUp(std::size_t i);
  void siftDown(std::size_t i);
  void pushHeap(const HeapEntry& e);
  void updateHeap(std::size_t i, const HeapEntry& e);
  HeapEntry popHeap();
  bool traversable(const Vec3i& c) const;
  Vec3 centre(const Vec3i& c) const;
  std::uint32_t findOrAdd(const Vec3i& c, bool* added);
  void growTable();

  const Map* map_;
  GridAstarParams params_;
  std::array<Move, 26> moves_{};
  std::vector<Cell> cells_;
  std::vector<std::int64_t> keys_;
  std::vector<std::uint32_t> slots_;
  std::size_t mask_{0};
  std::vector<HeapEntry> heap_;
  // Dense index over the window, when active.
  bool dense_{false};
  Vec3i dense_lo_{Vec3i::Zero()};
  Vec3i dense_n_{Vec3i::Zero()};
  std::vector<std::uint32_t> dense_index_;
  std::size_t hashed_{0};
};

}  // namespace kinojgm

#include "kinojgm/search/grid_astar-inl.hpp"
