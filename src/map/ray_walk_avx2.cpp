// The AVX2 ray walk of VoxelMap's scan insertion (see kinojgm/map/ray_walk.hpp).
// This file alone is compiled with -mavx2 (top-level CMakeLists.txt) and is only
// entered after cpuHasAvx2(). It deliberately includes no standard-library headers
// with inline templates: an inline function instantiated here would carry AVX2 code
// and the linker could pick it for callers on CPUs without AVX2.
#include "kinojgm/map/ray_walk.hpp"

#if defined(__x86_64__) && defined(__AVX2__)
#include <immintrin.h>

#include "ray_walk_lanes.hpp"

namespace kinojgm {
namespace detail {
namespace {

constexpr int kGroups = RayWalkLanes::kLanes / 4;  // 4 x int64 per register

inline __m256i min64(__m256i a, __m256i b) {
  return _mm256_blendv_epi8(a, b, _mm256_cmpgt_epi64(a, b));
}
inline __m256i load(const std::int64_t* p) { return _mm256_load_si256(reinterpret_cast<const __m256i*>(p)); }
inline void store(std::int64_t* p, __m256i v) { _mm256_store_si256(reinterpret_cast<__m256i*>(p), v); }

}  // namespace

bool walkRaysAvx2Compiled() { return true; }

RayWalkResult walkRaysAvx2(const RayWalk* rays, std::size_t n, bool last_input, RayWalkLanes* lanes,
                           RayWalkSink* sink) {
  RayWalkLanes& L = *lanes;
  // Room for one vector step (8 misses) and one refill pass (8 finishes).
  constexpr std::size_t kRoom = RayWalkSink::kCapacity - 2 * RayWalkLanes::kLanes;
  const int* const mark_base = reinterpret_cast<const int*>(sink->mark);
  const __m256i never = _mm256_set1_epi64x(kNever);
  const __m128i low_byte = _mm_set1_epi32(0xff);
  // Lanes to examine: all of them on entry, then the ones the vector loop saw stop.
  unsigned check = (1u << RayWalkLanes::kLanes) - 1;
  unsigned busy_mask = 0;
  for (int i = 0; i < RayWalkLanes::kLanes; ++i) busy_mask |= static_cast<unsigned>(L.busy[i]) << i;
  for (;;) {
    // Retire the lanes whose walk stopped and refill them.
    retireAndRefill(lanes, check, rays, n, &busy_mask, sink);
    check = 0;
    if (busy_mask == 0) return last_input ? RayWalkResult::kDone : RayWalkResult::kNeedRays;
    if (!last_input && L.next >= n && busy_mask != (1u << RayWalkLanes::kLanes) - 1)
      return RayWalkResult::kNeedRays;
    if (sink->num_misses > kRoom || sink->num_hits > kRoom) return RayWalkResult::kFlush;

    __m256i kx[kGroups], ky[kGroups], kz[kGroups], dkx[kGroups], dky[kGroups], dkz[kGroups];
    __m256i lx[kGroups], ly[kGroups], lz[kGroups], dlx[kGroups], dly[kGroups], dlz[kGroups];
    __m256i lin[kGroups], ks[kGroups];
    for (int g = 0; g < kGroups; ++g) {
      const int o = 4 * g;
      kx[g] = load(L.kx + o);
      ky[g] = load(L.ky + o);
      kz[g] = load(L.kz + o);
      dkx[g] = load(L.dkx + o);
      dky[g] = load(L.dky + o);
      dkz[g] = load(L.dkz + o);
      lx[g] = load(L.lastx + o);
      ly[g] = load(L.lasty + o);
      lz[g] = load(L.lastz + o);
      dlx[g] = load(L.dlx + o);
      dly[g] = load(L.dly + o);
      dlz[g] = load(L.dlz + o);
      lin[g] = load(L.lin + o);
      ks[g] = load(L.k_stop + o);
    }
    // Step every lane until one busy lane stops (empty lanes idle through the step).
    for (;;) {
      __m256i kmin[kGroups];
      unsigned active = 0;
      for (int g = 0; g < kGroups; ++g) {
        kmin[g] = min64(kx[g], min64(ky[g], kz[g]));
        const __m256i act = _mm256_cmpgt_epi64(ks[g], kmin[g]);
        active |= static_cast<unsigned>(_mm256_movemask_pd(_mm256_castsi256_pd(act))) << (4 * g);
      }
      if (active != busy_mask) {
        check = busy_mask & ~active;
        break;
      }
      // The voxels being left get their miss: find the unmarked ones (rare: each
      // distinct voxel is crossed about 40 times per scan) with one gather per group.
      unsigned fresh = 0;
      for (int g = 0; g < kGroups; ++g) {
        const __m128i m = _mm256_i64gather_epi32(mark_base, lin[g], 1);
        const __m128i z = _mm_cmpeq_epi32(_mm_and_si128(m, low_byte), _mm_setzero_si128());
        fresh |= static_cast<unsigned>(_mm_movemask_ps(_mm_castsi128_ps(z))) << (4 * g);
      }
      fresh &= busy_mask;
      if (fresh != 0) {
        alignas(32) std::int64_t lin_out[RayWalkLanes::kLanes];
        for (int g = 0; g < kGroups; ++g) store(lin_out + 4 * g, lin[g]);
        // Two lanes may stand in the same voxel: queueMiss re-reads the mark.
        for (unsigned f = fresh; f != 0; f &= f - 1) queueMiss(sink, lin_out[__builtin_ctz(f)]);
      }
      // One Amanatides-Woo step per lane, as the scalar step(): the axis of the
      // smallest key (keys are distinct, x before y before z on ties by
      // construction), its next key or kNever past its last crossing.
      for (int g = 0; g < kGroups; ++g) {
        const __m256i cx = _mm256_cmpeq_epi64(kmin[g], kx[g]);
        const __m256i cy = _mm256_cmpeq_epi64(kmin[g], ky[g]);
        const __m256i dk = _mm256_blendv_epi8(_mm256_blendv_epi8(dkz[g], dky[g], cy), dkx[g], cx);
        const __m256i lst = _mm256_blendv_epi8(_mm256_blendv_epi8(lz[g], ly[g], cy), lx[g], cx);
        const __m256i dl = _mm256_blendv_epi8(_mm256_blendv_epi8(dlz[g], dly[g], cy), dlx[g], cx);
        __m256i kn = _mm256_add_epi64(kmin[g], dk);
        kn = _mm256_blendv_epi8(kn, never, _mm256_cmpgt_epi64(kn, lst));
        const __m256i cxy = _mm256_or_si256(cx, cy);
        kx[g] = _mm256_blendv_epi8(kx[g], kn, cx);
        ky[g] = _mm256_blendv_epi8(ky[g], kn, cy);
        kz[g] = _mm256_blendv_epi8(kn, kz[g], cxy);
        lin[g] = _mm256_add_epi64(lin[g], dl);
      }
      if (sink->num_misses > kRoom) break;  // check stays 0: no lane stopped
    }
    for (int g = 0; g < kGroups; ++g) {
      const int o = 4 * g;
      store(L.kx + o, kx[g]);
      store(L.ky + o, ky[g]);
      store(L.kz + o, kz[g]);
      store(L.lin + o, lin[g]);
    }
  }
}

}  // namespace detail
}  // namespace kinojgm

#else  // not x86-64 with AVX2: never dispatched to (cpuHasAvx2() is false)

namespace kinojgm {
namespace detail {
bool walkRaysAvx2Compiled() { return false; }
RayWalkResult walkRaysAvx2(const RayWalk*, std::size_t, bool, RayWalkLanes*, RayWalkSink*) {
  return RayWalkResult::kDone;
}
}  // namespace detail
}  // namespace kinojgm

#endif
