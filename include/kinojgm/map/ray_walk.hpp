#pragma once
/// @file
/// The batched ray walk behind VoxelMap's scan insertion: the per-ray state of the
/// fixed-point Amanatides-Woo walk (detail::RayWalk), an AVX2 kernel that walks 8
/// rays at once (two 4 x int64 lane groups) and an AVX-512 kernel that walks 16 (two
/// 8 x int64 groups), with run-time dispatch.
///
/// The kernel takes exactly the decisions of the scalar walk in
/// BasicVoxelMap::insertPointCloud (same keys, same comparisons, in integers), so the
/// set of voxels each ray marks is the same; only the order in which voxels enter the
/// per-scan lists differs, and the update applied from those lists does not depend on
/// it. Each kernel lives in its own translation unit compiled with -mavx2 or
/// -mavx512f (src/map/ray_walk_avx2.cpp, ray_walk_avx512.cpp); this header and its
/// callers stay baseline x86-64. The kernels' TUs include no standard-library
/// templates, so no AVX instantiation of an inline function can leak into the rest
/// of the program.

#include <cstddef>
#include <cstdint>

namespace kinojgm {
namespace detail {

/// One ray walk in fixed-point crossing keys (see detail::Dda), over window-local
/// linear indices (z * ny + y) * nx + x.
struct RayWalk {
  std::int64_t kx, ky, kz;           ///< Key of the next crossing per axis.
  std::int64_t dkx, dky, dkz;        ///< Key step per axis.
  std::int64_t lastx, lasty, lastz;  ///< Key of the last allowed crossing per axis.
  std::ptrdiff_t dlx, dly, dlz;      ///< Local linear index step per axis.
  std::ptrdiff_t lin;                ///< Current voxel (local linear index).
  std::int64_t k_stop;               ///< Key of the window exit, kDdaNever when the end is inside.
  bool hit;                          ///< A real return: its end voxel gets the hit.
};

/// Lanes of the AVX2 walk (structure of arrays), kept by the caller between calls, so
/// that the kernel can stop to have its output flushed or its input refilled.
/// Initialise with reset() before the first call of a scan.
struct RayWalkLanes {
  static constexpr int kLanes = 8;  ///< Rays walked at once.
  alignas(32) std::int64_t kx[kLanes], ky[kLanes], kz[kLanes];
  alignas(32) std::int64_t dkx[kLanes], dky[kLanes], dkz[kLanes];
  alignas(32) std::int64_t lastx[kLanes], lasty[kLanes], lastz[kLanes];
  alignas(32) std::int64_t dlx[kLanes], dly[kLanes], dlz[kLanes];
  alignas(32) std::int64_t lin[kLanes], k_stop[kLanes];
  bool hit[kLanes];
  bool busy[kLanes];    ///< The lane holds a ray.
  std::size_t next{0};  ///< First ray of the current input not yet taken into a lane.
  /// Empties every lane and rewinds the input.
  void reset() {
    for (int i = 0; i < kLanes; ++i) busy[i] = false;
    next = 0;
  }
};

/// Rays set up for the AVX-512 walk, as a structure of arrays (the fields of
/// RayWalk, `hit` as 0 / 1), so that the kernel refills its stopped lanes with
/// expand-loads without leaving its registers. Fill with clear() and push().
struct RayWalkBatch {
  static constexpr std::size_t kCapacity = 128;  ///< Rays per batch.
  alignas(64) std::int64_t kx[kCapacity], ky[kCapacity], kz[kCapacity];
  alignas(64) std::int64_t dkx[kCapacity], dky[kCapacity], dkz[kCapacity];
  alignas(64) std::int64_t lastx[kCapacity], lasty[kCapacity], lastz[kCapacity];
  alignas(64) std::int64_t dlx[kCapacity], dly[kCapacity], dlz[kCapacity];
  alignas(64) std::int64_t lin[kCapacity], k_stop[kCapacity], hit[kCapacity];
  std::size_t size{0};
  void clear() { size = 0; }
  bool full() const { return size == kCapacity; }
  /// Appends r (the caller checks full() first).
  void push(const RayWalk& r) {
    const std::size_t i = size++;
    kx[i] = r.kx;
    ky[i] = r.ky;
    kz[i] = r.kz;
    dkx[i] = r.dkx;
    dky[i] = r.dky;
    dkz[i] = r.dkz;
    lastx[i] = r.lastx;
    lasty[i] = r.lasty;
    lastz[i] = r.lastz;
    dlx[i] = r.dlx;
    dly[i] = r.dly;
    dlz[i] = r.dlz;
    lin[i] = r.lin;
    k_stop[i] = r.k_stop;
    hit[i] = r.hit ? 1 : 0;
  }
};

/// Lanes of the AVX-512 walk: 16 rays, the fields of RayWalkBatch. A lane that holds
/// no ray has zero key and index steps (it never moves, so its gathers stay inside
/// the marks) and keys at or past its stop. Initialise with reset() before the first
/// call of a scan.
struct RayWalkLanes16 {
  static constexpr int kLanes = 16;  ///< Rays walked at once.
  alignas(64) std::int64_t kx[kLanes], ky[kLanes], kz[kLanes];
  alignas(64) std::int64_t dkx[kLanes], dky[kLanes], dkz[kLanes];
  alignas(64) std::int64_t lastx[kLanes], lasty[kLanes], lastz[kLanes];
  alignas(64) std::int64_t dlx[kLanes], dly[kLanes], dlz[kLanes];
  alignas(64) std::int64_t lin[kLanes], k_stop[kLanes], hit[kLanes];
  std::uint32_t busy{0};  ///< Bit i: lane i holds a ray.
  std::size_t next{0};    ///< First ray of the current batch not yet taken into a lane.
  /// Empties every lane and rewinds the input.
  void reset() {
    for (int i = 0; i < kLanes; ++i) {
      kx[i] = ky[i] = kz[i] = lastx[i] = lasty[i] = lastz[i] = k_stop[i] = std::int64_t{1} << 62;
      dkx[i] = dky[i] = dkz[i] = dlx[i] = dly[i] = dlz[i] = lin[i] = hit[i] = 0;
    }
    busy = 0;
    next = 0;
  }
};

/// Output of the walk: the per-scan marks (0 untouched, 1 miss queued, 2 hit queued;
/// the array must have 3 readable bytes past the last cell, read by the gathers) and
/// bounded staging lists the caller appends to its own lists after each call.
struct RayWalkSink {
  static constexpr std::size_t kCapacity = 2048;  ///< Entries per staging list.
  std::uint8_t* mark{nullptr};
  std::uint32_t misses[kCapacity];
  std::uint32_t hits[kCapacity];
  std::size_t num_misses{0};
  std::size_t num_hits{0};
  std::size_t clipped{0};  ///< Rays that left the window (accumulates).
};

/// Why a walk kernel (walkRaysAvx2(), walkRaysAvx512()) returned.
enum class RayWalkResult : std::uint8_t {
  kFlush,     ///< A staging list is nearly full: append and clear it, call again.
  kNeedRays,  ///< Every given ray is in a lane or done: give the next rays (next = 0).
  kDone,      ///< `last_input` was set and every lane is empty.
};

/// True when the CPU running the program supports AVX2 and the AVX2 kernel was
/// compiled in (x86-64 with GCC or Clang; false elsewhere).
bool cpuHasAvx2();
/// True when walkRaysAvx2() holds the AVX2 kernel (its TU was built with -mavx2).
bool walkRaysAvx2Compiled();
/// True when the CPU (and the operating system: the ZMM state) supports AVX-512F and
/// the AVX-512 kernel was compiled in.
bool cpuHasAvx512();
/// True when walkRaysAvx512() holds the AVX-512 kernel (its TU was built with -mavx512f).
bool walkRaysAvx512Compiled();

/// Walks rays[lanes->next, n) and the rays already in the lanes, 8 at a time: every
/// voxel a ray leaves gets a miss queued unless already marked, the end voxel of a
/// ray that ends inside the window with `hit` gets a hit queued unless marked 2, and
/// a ray that leaves the window queues a miss at its last voxel inside (and counts in
/// `clipped`), exactly as the scalar walk. `last_input`: no rays follow these, so
/// drain the lanes. Only call when cpuHasAvx2() (otherwise returns kDone at once).
RayWalkResult walkRaysAvx2(const RayWalk* rays, std::size_t n, bool last_input, RayWalkLanes* lanes,
                           RayWalkSink* sink);

/// walkRaysAvx2() with 16 rays at once in two groups of 8 x int64 (AVX-512F: 32
/// vector registers hold both groups' state, min and compares into mask registers,
/// masked moves instead of blends), over a RayWalkBatch: lanes that stop are
/// finished and refilled with expand-loads from the batch inside the vector loop. The
/// same decisions and the same marked voxels. Returns kNeedRays when the batch is
/// used up (give the next one, next = 0). Only call when cpuHasAvx512() (otherwise
/// returns kDone at once).
RayWalkResult walkRaysAvx512(const RayWalkBatch& batch, bool last_input, RayWalkLanes16* lanes, RayWalkSink* sink);

}  // namespace detail
}  // namespace kinojgm
