// The AVX-512 ray walk of VoxelMap's scan insertion (see kinojgm/map/ray_walk.hpp):
// 16 rays in two groups of 8 x int64. This file alone is compiled with -mavx512f
// (top-level CMakeLists.txt) and is only entered after cpuHasAvx512(). Like the AVX2
// kernel it includes no standard-library headers with inline templates, so no
// AVX-512 instantiation of an inline function can leak into callers on other CPUs.
//
// It takes the AVX2 kernel's decisions step for step (and so the scalar walk's):
// kmin by vpminsq, the stopped lanes by a mask compare, the axis of the smallest key
// by two equality masks (keys are distinct, x before y before z, by construction),
// its next key or kNever past its last crossing, one gather per group for the marks.
// With 32 vector registers both groups' 28 state vectors stay in registers, which
// the AVX2 kernel (16 registers) cannot do for its 8 rays.
#include "kinojgm/map/ray_walk.hpp"

#if defined(__x86_64__) && defined(__AVX512F__)
#include <immintrin.h>

#include "ray_walk_lanes.hpp"

namespace kinojgm {
namespace detail {
namespace {

constexpr int kGroups = RayWalkLanes16::kLanes / 8;  // 8 x int64 per register

constexpr __mmask8 kAll8 = 0xff;
// The all-lanes forms of vpminsq and the gather, written with an explicit mask and
// source: GCC 12's unmasked intrinsics start from an "undefined" register that its
// -Wmaybe-uninitialized flags (a false positive; the same instructions result).
inline __m512i min64(__m512i a, __m512i b) { return _mm512_maskz_min_epi64(kAll8, a, b); }
inline __m512i load(const std::int64_t* p) { return _mm512_load_si512(p); }
inline void store(std::int64_t* p, __m512i v) { _mm512_store_si512(p, v); }

}  // namespace

bool walkRaysAvx512Compiled() { return true; }

RayWalkResult walkRaysAvx512(const RayWalkBatch& batch, bool last_input, RayWalkLanes16* lanes, RayWalkSink* sink) {
  RayWalkLanes16& L = *lanes;
  constexpr int kLanes = RayWalkLanes16::kLanes;
  // Room for one vector step (16 misses) and one finish pass (16 finishes).
  constexpr std::size_t kRoom = RayWalkSink::kCapacity - 2 * kLanes;
  constexpr unsigned kAll = (1u << kLanes) - 1;
  const std::size_t n = batch.size;
  const void* const mark_base = sink->mark;
  const __m512i never = _mm512_set1_epi64(kNever);
  const __m512i zero = _mm512_setzero_si512();
  const __m256i low_byte = _mm256_set1_epi32(0xff);
  const __m256i zero256 = _mm256_setzero_si256();
  unsigned busy = L.busy;
  std::size_t next = L.next;

  __m512i kx[kGroups], ky[kGroups], kz[kGroups], dkx[kGroups], dky[kGroups], dkz[kGroups];
  __m512i lx[kGroups], ly[kGroups], lz[kGroups], dlx[kGroups], dly[kGroups], dlz[kGroups];
  __m512i lin[kGroups], ks[kGroups];
  for (int g = 0; g < kGroups; ++g) {
    const int o = 8 * g;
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
  const auto save = [&] {
    for (int g = 0; g < kGroups; ++g) {
      const int o = 8 * g;
      store(L.kx + o, kx[g]);
      store(L.ky + o, ky[g]);
      store(L.kz + o, kz[g]);
      store(L.dkx + o, dkx[g]);
      store(L.dky + o, dky[g]);
      store(L.dkz + o, dkz[g]);
      store(L.lastx + o, lx[g]);
      store(L.lasty + o, ly[g]);
      store(L.lastz + o, lz[g]);
      store(L.dlx + o, dlx[g]);
      store(L.dly + o, dly[g]);
      store(L.dlz + o, dlz[g]);
      store(L.lin + o, lin[g]);
      store(L.k_stop + o, ks[g]);
    }
    L.busy = busy;
    L.next = next;
  };
  bool refill = true;  // on entry: fill the idle lanes from the (new) batch
  for (;;) {
    __m512i kmin[kGroups];
    unsigned active = 0;
    for (int g = 0; g < kGroups; ++g) {
      kmin[g] = min64(kx[g], min64(ky[g], kz[g]));
      active |= static_cast<unsigned>(_mm512_cmpgt_epi64_mask(ks[g], kmin[g])) << (8 * g);
    }
    const unsigned stopped = busy & ~active;
    if (stopped != 0 || refill) {
      refill = false;
      // Finish the lanes that stopped.
      if (stopped != 0) {
        alignas(64) std::int64_t lin_o[kLanes], ks_o[kLanes];
        for (int g = 0; g < kGroups; ++g) {
          store(lin_o + 8 * g, lin[g]);
          store(ks_o + 8 * g, ks[g]);
        }
        for (unsigned c = stopped; c != 0; c &= c - 1) {
          const int i = __builtin_ctz(c);
          finishRay(sink, lin_o[i], ks_o[i], L.hit[i] != 0);
        }
        busy &= ~stopped;
      }
      // Refill the idle lanes with the batch's next rays, in lane order.
      unsigned fill = kAll & ~busy;
      const std::size_t avail = n - next;
      while (static_cast<std::size_t>(__builtin_popcount(fill)) > avail) fill &= ~(1u << (31 - __builtin_clz(fill)));
      for (int g = 0; g < kGroups && fill != 0; ++g) {
        const __mmask8 m = static_cast<__mmask8>(fill >> (8 * g));
        if (m == 0) continue;
        kx[g] = _mm512_mask_expandloadu_epi64(kx[g], m, batch.kx + next);
        ky[g] = _mm512_mask_expandloadu_epi64(ky[g], m, batch.ky + next);
        kz[g] = _mm512_mask_expandloadu_epi64(kz[g], m, batch.kz + next);
        dkx[g] = _mm512_mask_expandloadu_epi64(dkx[g], m, batch.dkx + next);
        dky[g] = _mm512_mask_expandloadu_epi64(dky[g], m, batch.dky + next);
        dkz[g] = _mm512_mask_expandloadu_epi64(dkz[g], m, batch.dkz + next);
        lx[g] = _mm512_mask_expandloadu_epi64(lx[g], m, batch.lastx + next);
        ly[g] = _mm512_mask_expandloadu_epi64(ly[g], m, batch.lasty + next);
        lz[g] = _mm512_mask_expandloadu_epi64(lz[g], m, batch.lastz + next);
        dlx[g] = _mm512_mask_expandloadu_epi64(dlx[g], m, batch.dlx + next);
        dly[g] = _mm512_mask_expandloadu_epi64(dly[g], m, batch.dly + next);
        dlz[g] = _mm512_mask_expandloadu_epi64(dlz[g], m, batch.dlz + next);
        lin[g] = _mm512_mask_expandloadu_epi64(lin[g], m, batch.lin + next);
        ks[g] = _mm512_mask_expandloadu_epi64(ks[g], m, batch.k_stop + next);
        store(L.hit + 8 * g, _mm512_mask_expandloadu_epi64(load(L.hit + 8 * g), m, batch.hit + next));
        next += static_cast<std::size_t>(__builtin_popcount(m));
      }
      busy |= fill;
      // A stopped lane left without a ray idles: zero steps keep it where it stopped
      // (its keys never fall below its stop, its gathers stay inside the marks).
      const unsigned idle = stopped & ~fill;
      for (int g = 0; g < kGroups && idle != 0; ++g) {
        const __mmask8 m = static_cast<__mmask8>(idle >> (8 * g));
        dkx[g] = _mm512_mask_mov_epi64(dkx[g], m, zero);
        dky[g] = _mm512_mask_mov_epi64(dky[g], m, zero);
        dkz[g] = _mm512_mask_mov_epi64(dkz[g], m, zero);
        dlx[g] = _mm512_mask_mov_epi64(dlx[g], m, zero);
        dly[g] = _mm512_mask_mov_epi64(dly[g], m, zero);
        dlz[g] = _mm512_mask_mov_epi64(dlz[g], m, zero);
      }
      if (busy == 0) {
        save();
        return last_input ? RayWalkResult::kDone : RayWalkResult::kNeedRays;
      }
      if (!last_input && next >= n && busy != kAll) {
        save();
        return RayWalkResult::kNeedRays;
      }
      if (sink->num_misses > kRoom || sink->num_hits > kRoom) {
        save();
        return RayWalkResult::kFlush;
      }
      continue;  // a fresh ray may stop at once: the next pass finishes it
    }
    // The voxels being left get their miss: find the unmarked ones (rare: each
    // distinct voxel is crossed about 40 times per scan) with one gather per group.
    unsigned fresh = 0;
    for (int g = 0; g < kGroups; ++g) {
      const __m256i m = _mm512_mask_i64gather_epi32(zero256, kAll8, lin[g], mark_base, 1);
      const __m256i z = _mm256_cmpeq_epi32(_mm256_and_si256(m, low_byte), zero256);
      fresh |= static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(z))) << (8 * g);
    }
    fresh &= busy;
    if (fresh != 0) {
      alignas(64) std::int64_t lin_out[kLanes];
      for (int g = 0; g < kGroups; ++g) store(lin_out + 8 * g, lin[g]);
      // Two lanes may stand in the same voxel: queueMiss re-reads the mark.
      for (unsigned f = fresh; f != 0; f &= f - 1) queueMiss(sink, lin_out[__builtin_ctz(f)]);
    }
    // One Amanatides-Woo step per lane, as the scalar step().
    for (int g = 0; g < kGroups; ++g) {
      const __mmask8 cx = _mm512_cmpeq_epi64_mask(kmin[g], kx[g]);
      const __mmask8 cy = _mm512_cmpeq_epi64_mask(kmin[g], ky[g]);
      const __m512i dk = _mm512_mask_blend_epi64(cx, _mm512_mask_blend_epi64(cy, dkz[g], dky[g]), dkx[g]);
      const __m512i lst = _mm512_mask_blend_epi64(cx, _mm512_mask_blend_epi64(cy, lz[g], ly[g]), lx[g]);
      const __m512i dl = _mm512_mask_blend_epi64(cx, _mm512_mask_blend_epi64(cy, dlz[g], dly[g]), dlx[g]);
      __m512i kn = _mm512_add_epi64(kmin[g], dk);
      kn = _mm512_mask_mov_epi64(kn, _mm512_cmpgt_epi64_mask(kn, lst), never);
      kx[g] = _mm512_mask_mov_epi64(kx[g], cx, kn);
      ky[g] = _mm512_mask_mov_epi64(ky[g], cy, kn);
      kz[g] = _mm512_mask_mov_epi64(kn, static_cast<__mmask8>(cx | cy), kz[g]);
      lin[g] = _mm512_add_epi64(lin[g], dl);
    }
    if (sink->num_misses > kRoom) {
      save();
      return RayWalkResult::kFlush;
    }
  }
}

}  // namespace detail
}  // namespace kinojgm

#else  // not x86-64 with AVX-512F: never dispatched to (cpuHasAvx512() is false)

namespace kinojgm {
namespace detail {
bool walkRaysAvx512Compiled() { return false; }
RayWalkResult walkRaysAvx512(const RayWalkBatch&, bool, RayWalkLanes16*, RayWalkSink*) {
  return RayWalkResult::kDone;
}
}  // namespace detail
}  // namespace kinojgm

#endif
