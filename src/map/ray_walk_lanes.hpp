// Lane bookkeeping shared by the vector ray walks (src/map/ray_walk_avx2.cpp,
// ray_walk_avx512.cpp): retiring a lane whose walk stopped, loading a ray into a
// lane, emptying one. Private to those two translation units and in an unnamed
// namespace, so that each TU's copy (compiled with its own -m flags) stays local to it.
#pragma once

#include "kinojgm/map/ray_walk.hpp"

namespace kinojgm {
namespace detail {
namespace {

// detail::kDdaNever (static_assert'ed equal in ray_walk.cpp).
constexpr std::int64_t kNever = std::int64_t{1} << 62;

// Queues a miss at lin unless the voxel is marked already (the scalar queue_miss).
inline void queueMiss(RayWalkSink* s, std::int64_t lin) {
  std::uint8_t& m = s->mark[lin];
  if (m == 0) {
    m = 1;
    s->misses[s->num_misses++] = static_cast<std::uint32_t>(lin);
  }
}

// The scalar finish(): a walk stopped in voxel lin; it left the window when
// k_stop < kNever, else its end voxel gets the hit when `hit`.
inline void finishRay(RayWalkSink* s, std::int64_t lin, std::int64_t k_stop, bool hit) {
  if (k_stop < kNever) {
    queueMiss(s, lin);
    ++s->clipped;
  } else if (hit) {
    std::uint8_t& m = s->mark[lin];
    if (m != 2) {
      m = 2;
      s->hits[s->num_hits++] = static_cast<std::uint32_t>(lin);
    }
  }
}

template <class Lanes>
inline void loadLane(Lanes* l, int i, const RayWalk& r) {
  l->kx[i] = r.kx;
  l->ky[i] = r.ky;
  l->kz[i] = r.kz;
  l->dkx[i] = r.dkx;
  l->dky[i] = r.dky;
  l->dkz[i] = r.dkz;
  l->lastx[i] = r.lastx;
  l->lasty[i] = r.lasty;
  l->lastz[i] = r.lastz;
  l->dlx[i] = r.dlx;
  l->dly[i] = r.dly;
  l->dlz[i] = r.dlz;
  l->lin[i] = r.lin;
  l->k_stop[i] = r.k_stop;
  l->hit[i] = r.hit;
  l->busy[i] = true;
}

// An empty lane never steps: all keys kNever, so kmin = kNever >= k_stop, and
// zero increments keep it there if the vector step runs over it.
template <class Lanes>
inline void emptyLane(Lanes* l, int i) {
  l->kx[i] = l->ky[i] = l->kz[i] = kNever;
  l->dkx[i] = l->dky[i] = l->dkz[i] = 0;
  l->lastx[i] = l->lasty[i] = l->lastz[i] = kNever;
  l->dlx[i] = l->dly[i] = l->dlz[i] = 0;
  l->lin[i] = 0;
  l->k_stop[i] = kNever;
  l->hit[i] = false;
  l->busy[i] = false;
}

// Retires the lanes of `check` whose walk stopped (their finish queued) and refills
// them, and the empty ones of `check`, from rays[l->next, n); updates busy_mask.
template <class Lanes>
inline void retireAndRefill(Lanes* l, unsigned check, const RayWalk* rays, std::size_t n, unsigned* busy_mask,
                            RayWalkSink* sink) {
  for (unsigned c = check; c != 0; c &= c - 1) {
    const int i = __builtin_ctz(c);
    if (l->busy[i]) {
      const std::int64_t kmin = l->kx[i] < l->ky[i] ? (l->kx[i] < l->kz[i] ? l->kx[i] : l->kz[i])
                                                    : (l->ky[i] < l->kz[i] ? l->ky[i] : l->kz[i]);
      if (kmin < l->k_stop[i]) continue;
      finishRay(sink, l->lin[i], l->k_stop[i], l->hit[i]);
      l->busy[i] = false;
      *busy_mask &= ~(1u << i);
    }
    if (l->next < n) {
      loadLane(l, i, rays[l->next++]);
      *busy_mask |= 1u << i;  // a fresh ray may stop at once; the next pass retires it
    } else {
      emptyLane(l, i);
    }
  }
}

}  // namespace
}  // namespace detail
}  // namespace kinojgm
