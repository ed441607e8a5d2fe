#pragma once
/// @file
/// Template bodies of BasicVoxelMap (included by voxel_map.hpp).

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <utility>

namespace kinojgm {

namespace detail {
/// Mathematical modulo (result in [0, n)) for n > 0.
inline int positiveMod(long long a, int n) {
  const long long m = a % n;
  return static_cast<int>(m < 0 ? m + n : m);
}
/// Largest window origin or recenter voxel we accept, 2^29.
inline constexpr double kMaxVoxelIndex = 536870912.0;
}  // namespace detail

template <class O>
BasicVoxelMap<O>::BasicVoxelMap(const VoxelMapParams& params) : params_(params), occ_(params) {
  const Check c = params.validate();
  if (!c) throw std::invalid_argument(c.message());
  stencil_ = detail::makeInflationStencil(params);
  res_ = params.resolution;
  inv_res_ = 1.0 / res_;
  const Vec3i n = params.windowCells();
  nx_ = n.x();
  ny_ = n.y();
  nz_ = n.z();
  num_cells_ = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_) * static_cast<std::size_t>(nz_);
  dims_d_[0] = nx_;
  dims_d_[1] = ny_;
  dims_d_[2] = nz_;
  inv_nx_ = 1.0 / nx_;
  inv_nxy_ = 1.0 / (static_cast<double>(nx_) * ny_);
  value_.assign(num_cells_, occ_.prior());
  info_.assign(num_cells_, 0u);
  mark_.assign(num_cells_ + 3, 0u);  // + the AVX2 gathers' padding
  // Enough for a 320 x 240 scan at 5 m without growing; larger scans grow once.
  hit_list_.reserve(std::min<std::size_t>(num_cells_, std::size_t{1} << 17));
  miss_list_.reserve(std::min<std::size_t>(num_cells_, std::size_t{1} << 18));
  if (params.distance_field) {
    dist_cells_ = static_cast<int>(std::ceil(params.distance_max * inv_res_));
    dist_.assign(num_cells_, static_cast<float>(params.distance_max));
    edt_grid_.resize(num_cells_);
    edt_ws_.resize(std::max({nx_, ny_, nz_}));
  }
  const int oz = static_cast<int>(std::lround(params.z_min * inv_res_));
  setOrigin(Vec3i(-nx_ / 2, -ny_ / 2, oz));
}

template <class O>
std::size_t BasicVoxelMap<O>::memoryBytes() const {
  return value_.capacity() * sizeof(Value) + info_.capacity() * sizeof(std::uint32_t) + mark_.capacity() +
         (hit_list_.capacity() + miss_list_.capacity() + run_begin_.capacity()) * sizeof(std::uint32_t) +
         (runs_.capacity() + row_buf_.capacity() + edt_grid_.capacity() + moved_.capacity()) * sizeof(std::int32_t) +
         dist_.capacity() * sizeof(float) + walkScratchBytes() +
         (edt_ws_.v.capacity() + edt_ws_.f.capacity()) * sizeof(int) + edt_ws_.z.capacity() * sizeof(double);
}

template <class O>
void BasicVoxelMap<O>::setOrigin(const Vec3i& origin) {
  origin_ = origin;
  for (int i = 0; i < 3; ++i) origin_d_[i] = origin[i];
  // Global voxel g sits in slot g mod n, so slot(l) = (origin + l) mod n.
  shift_x_ = detail::positiveMod(origin.x(), nx_);
  shift_y_ = detail::positiveMod(origin.y(), ny_);
}

template <class O>
void BasicVoxelMap<O>::localOf(std::size_t i, int* lx, int* ly, int* lz) const {
  const std::size_t nxy = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
  const std::size_t z = i / nxy;
  const std::size_t r = i - z * nxy;
  const std::size_t sy = r / static_cast<std::size_t>(nx_);
  const std::size_t sx = r - sy * static_cast<std::size_t>(nx_);
  int x = static_cast<int>(sx) - shift_x_;
  x += x < 0 ? nx_ : 0;
  int y = static_cast<int>(sy) - shift_y_;
  y += y < 0 ? ny_ : 0;
  *lx = x;
  *ly = y;
  *lz = static_cast<int>(z);
}

// Calls f(first_slot, count, lx_first, ly, lz) for the runs of consecutive slots that
// cover each x-row of a local box (at most two per row: the ring wraps once).
template <class O>
template <class F>
void BasicVoxelMap<O>::forEachRowSegment(const Box3i& b, F&& f) const {
  if (b.empty()) return;
  for (int z = b.lo.z(); z < b.hi.z(); ++z) {
    for (int y = b.lo.y(); y < b.hi.y(); ++y) {
      const std::size_t first = slot(b.lo.x(), y, z);
      const int count = b.hi.x() - b.lo.x();
      int sx = b.lo.x() + shift_x_;
      sx -= sx >= nx_ ? nx_ : 0;
      const int head = std::min(count, nx_ - sx);
      f(first, head, b.lo.x(), y, z);
      if (head < count) f(first - static_cast<std::size_t>(sx), count - head, b.lo.x() + head, y, z);
    }
  }
}

// ------------------------------------------------------------------ queries

template <class O>
bool BasicVoxelMap<O>::segmentIsFree(const Vec3& a, const Vec3& b, bool unknown_is_free) const {
  std::size_t ia = 0, ib = 0;
  if (!locate(a, &ia) || !locate(b, &ib)) return false;
  const std::uint32_t uif = static_cast<std::uint32_t>(unknown_is_free);
  if ((info_[ia] | uif) != 1u || (info_[ib] | uif) != 1u) return false;
  detail::Dda dda;
  dda.init(a * inv_res_, b * inv_res_);
  // The window is a box and both end voxels are inside it, so every voxel between
  // them (indices between the end indices on each axis) is inside too.
  for (int axis = dda.nextAxis(); axis >= 0; axis = dda.nextAxis()) {
    dda.advance(axis);
    const std::size_t i = slot(static_cast<int>(dda.voxel[0] - origin_.x()), static_cast<int>(dda.voxel[1] - origin_.y()),
                               static_cast<int>(dda.voxel[2] - origin_.z()));
    if ((info_[i] | uif) != 1u) return false;
  }
  return true;
}

template <class O>
template <class F>
void BasicVoxelMap<O>::forEachOccupied(const Aabb& box, F&& f) const {
  if (!box.valid()) return;
  // Candidate voxels: centres within the box up to rounding, plus one voxel of
  // margin; the exact test is Aabb::contains on the centre.
  Box3i b;
  for (int i = 0; i < 3; ++i) {
    const double lo = std::floor(box.min[i] * inv_res_ - 0.5) - origin_d_[i];
    const double hi = std::floor(box.max[i] * inv_res_ - 0.5) - origin_d_[i] + 2.0;
    b.lo[i] = static_cast<int>(std::clamp(lo, 0.0, dims_d_[i]));
    b.hi[i] = static_cast<int>(std::clamp(hi, 0.0, dims_d_[i]));
  }
  forEachRowSegment(b, [&](std::size_t first, int count, int lx, int ly, int lz) {
    for (int k = 0; k < count; ++k) {
      if ((info_[first + static_cast<std::size_t>(k)] & 3u) != static_cast<std::uint32_t>(CellState::kOccupied)) continue;
      const Vec3 c = toCenter(origin_ + Vec3i(lx + k, ly, lz));
      if (box.contains(c)) f(c);
    }
  });
}

template <class O>
template <class F>
void BasicVoxelMap<O>::forEachVoxel(const Vec3i& lo, const Vec3i& hi, F&& f) const {
  Box3i b;
  for (int i = 0; i < 3; ++i) {
    const long long l = static_cast<long long>(lo[i]) - origin_[i];
    const long long h = static_cast<long long>(hi[i]) - origin_[i];
    const long long n = static_cast<long long>(windowCells()[i]);
    b.lo[i] = static_cast<int>(std::clamp(l, 0LL, n));
    b.hi[i] = static_cast<int>(std::clamp(h, 0LL, n));
  }
  forEachRowSegment(b, [&](std::size_t first, int count, int lx, int ly, int lz) {
    Vec3i idx = origin_ + Vec3i(lx, ly, lz);
    for (int k = 0; k < count; ++k, ++idx.x())
      f(static_cast<const Vec3i&>(idx), static_cast<CellState>(info_[first + static_cast<std::size_t>(k)] & 3u));
  });
}

template <class O>
template <class F>
void BasicVoxelMap<O>::forEachVoxelRow(const Vec3i& lo, const Vec3i& hi, F&& f) const {
  Box3i b;
  for (int i = 0; i < 3; ++i) {
    const long long l = static_cast<long long>(lo[i]) - origin_[i];
    const long long h = static_cast<long long>(hi[i]) - origin_[i];
    const long long n = static_cast<long long>(windowCells()[i]);
    b.lo[i] = static_cast<int>(std::clamp(l, 0LL, n));
    b.hi[i] = static_cast<int>(std::clamp(h, 0LL, n));
  }
  forEachRowSegment(b, [&](std::size_t first, int count, int lx, int ly, int lz) {
    const Vec3i idx = origin_ + Vec3i(lx, ly, lz);
    f(idx, count, StateRow(info_.data() + first));
  });
}

template <class O>
std::size_t BasicVoxelMap<O>::occupiedCentres(const Aabb& box, PointCloud* out) const {
  out->clear();
  forEachOccupied(box, [out](const Vec3& c) { out->push_back(c); });
  return out->size();
}

// ------------------------------------------------------------------ insertion

template <class O>
Result<InsertStats> BasicVoxelMap<O>::insertPointCloud(const Vec3& origin_W, const Vec3* points, std::size_t n) {
  if (!origin_W.allFinite()) return Error(Status::kInvalidArgument, "VoxelMap::insertPointCloud: origin is not finite");
  if (n > 0 && points == nullptr)
    return Error(Status::kInvalidArgument, "VoxelMap::insertPointCloud: null point array");
  RayContext ctx;
  ctx.origin = origin_W;
  for (int i = 0; i < 3; ++i) {
    ctx.o_vox[i] = origin_W[i] * inv_res_;
    ctx.fa[i] = std::floor(ctx.o_vox[i]);
    const double l = ctx.fa[i] - origin_d_[i];
    if (!(l >= 0.0 && l < dims_d_[i]))
      return Error(Status::kOutOfBounds, "VoxelMap::insertPointCloud: sensor origin is outside the window");
    ctx.start[i] = static_cast<int>(l);
  }
  ctx.start_lin = (static_cast<std::ptrdiff_t>(ctx.start[2]) * ny_ + ctx.start[1]) * nx_ + ctx.start[0];
  ctx.range = params_.max_range;
  ctx.range2 = ctx.range * ctx.range;

  InsertStats st;
  st.points = n;
  if (n > 0) pristine_ = false;
  constexpr std::size_t kMinRaysPerThread = 2048;
  if (params_.insert_threads > 1 && n >= 2 * kMinRaysPerThread) {
    walkThreaded(ctx, points, n, &st);
  } else {
    walk(ctx, points, n, WalkOut{mark_.data(), &hit_list_, &miss_list_, &st});
  }

  // Apply: every queued voxel once, hits first; a voxel queued as a miss and later
  // as a hit carries mark 2 and is skipped in the miss pass (its mark is 0 by then).
  flip_lo_ = Vec3i::Constant(std::numeric_limits<int>::max());
  flip_hi_ = Vec3i::Constant(std::numeric_limits<int>::min());
  applyQueued(hit_list_, true, &st);
  st.hit_voxels = hit_list_.size();
  applyQueued(miss_list_, false, &st);
  hit_list_.clear();
  miss_list_.clear();
  if (st.flipped > 0 && !dist_.empty()) {
    markDirtyLocal(Box3i{flip_lo_ - Vec3i::Constant(dist_cells_), flip_hi_ + Vec3i::Constant(dist_cells_ + 1)});
  }
  return st;
}

template <class O>
void BasicVoxelMap<O>::walk(const RayContext& ctx, const Vec3* points, std::size_t n, const WalkOut& out) const {
  switch (rayKernel()) {
    case RayKernel::kAvx512:
      walkAvx512(ctx, points, n, out);
      break;
    case RayKernel::kAvx2:
      walkAvx2(ctx, points, n, out);
      break;
    default:
      walkScalar(ctx, points, n, out);
  }
}

// The rays split into insert_threads contiguous parts (at least kMinRaysPerThread
// each), part 0 on the calling thread into the map's own marks and lists, the others
// on threads started here into their WalkScratch; then the extra parts' voxels are
// merged into the map's lists through its marks, hits first (a hit wins), and their
// marks cleared. The apply pass that follows treats every voxel once whatever part
// queued it, so the map and the counters are those of one thread. A thread that
// cannot be started walks its part on the calling thread afterwards.
template <class O>
void BasicVoxelMap<O>::walkThreaded(const RayContext& ctx, const Vec3* points, std::size_t n, InsertStats* st) {
  constexpr std::size_t kMinRaysPerThread = 2048;
  const std::size_t parts = std::min<std::size_t>(params_.insert_threads, n / kMinRaysPerThread);
  if (walk_scratch_.size() < parts - 1) {
    walk_scratch_.resize(parts - 1);
    for (WalkScratch& w : walk_scratch_) {
      if (w.mark.size() != mark_.size()) w.mark.assign(mark_.size(), 0u);
    }
  }
  const std::size_t per = n / parts;
  auto range = [&](std::size_t p, std::size_t* first, std::size_t* count) {
    *first = p * per;
    *count = p + 1 == parts ? n - *first : per;
  };
  std::vector<std::thread> threads;
  std::vector<std::size_t> inline_parts;
  threads.reserve(parts - 1);
  for (std::size_t p = 1; p < parts; ++p) {
    WalkScratch& w = walk_scratch_[p - 1];
    w.st = InsertStats{};
    std::size_t first = 0, count = 0;
    range(p, &first, &count);
    const WalkOut out{w.mark.data(), &w.hits, &w.misses, &w.st};
    try {
      threads.emplace_back([this, &ctx, points, first, count, out] { walk(ctx, points + first, count, out); });
    } catch (const std::system_error&) {
      inline_parts.push_back(p);
    }
  }
  {
    std::size_t first = 0, count = 0;
    range(0, &first, &count);
    walk(ctx, points + first, count, WalkOut{mark_.data(), &hit_list_, &miss_list_, st});
  }
  for (const std::size_t p : inline_parts) {
    WalkScratch& w = walk_scratch_[p - 1];
    std::size_t first = 0, count = 0;
    range(p, &first, &count);
    walk(ctx, points + first, count, WalkOut{w.mark.data(), &w.hits, &w.misses, &w.st});
  }
  for (std::thread& t : threads) t.join();
  std::uint8_t* const mark = mark_.data();
  std::size_t clipped = st->clipped;
  for (std::size_t p = 1; p < parts; ++p) {
    WalkScratch& w = walk_scratch_[p - 1];
    for (const std::uint32_t lin : w.hits) {
      w.mark[lin] = 0;
      if (mark[lin] != 2) {
        mark[lin] = 2;
        hit_list_.push_back(lin);
      }
    }
    st->rejected += w.st.rejected;
    st->truncated += w.st.truncated;
    clipped += w.st.clipped;
    w.hits.clear();
  }
  for (std::size_t p = 1; p < parts; ++p) {
    WalkScratch& w = walk_scratch_[p - 1];
    for (const std::uint32_t lin : w.misses) {
      w.mark[lin] = 0;
      if (mark[lin] == 0) {
        mark[lin] = 1;
        miss_list_.push_back(lin);
      }
    }
    w.misses.clear();
  }
  st->clipped = clipped;
}

// The portable walk: one ray at a time, setup and walk interleaved.
template <class O>
void BasicVoxelMap<O>::walkScalar(const RayContext& ctx, const Vec3* points, std::size_t n, const WalkOut& out) const {
  // The walks below run on local copies (lanes, counters, the mark array's base
  // pointer) whose addresses never escape, so the byte stores into the marks cannot
  // alias them and the lane state stays in registers.
  std::uint8_t* const mark = out.mark;
  std::vector<std::uint32_t>& hit_list = *out.hits;
  std::vector<std::uint32_t>& miss_list = *out.misses;
  InsertStats* const st = out.st;
  std::size_t clipped = 0;
  const auto queue_miss = [&](std::ptrdiff_t lin) {
    std::uint8_t& m = mark[lin];
    if (m == 0) {
      m = 1;
      miss_list.push_back(static_cast<std::uint32_t>(lin));
    }
  };
  // One Amanatides-Woo step, branch-free but for the loop exit: the same keys and
  // decisions as detail::Dda. The voxel left behind gets a miss.
  const auto step = [&](RayLane& r) {
    const std::int64_t kmin = std::min(r.kx, std::min(r.ky, r.kz));
    // k_stop is the key of the crossing that leaves the window, or kDdaNever: then
    // every axis has made its last crossing and the walk stands in the end voxel.
    if (kmin >= r.k_stop) return false;
    queue_miss(r.lin);
    const bool cx = kmin == r.kx;
    const bool cy = kmin == r.ky;
    const bool cz = !(cx | cy);
    const std::int64_t dk = cx ? r.dkx : (cy ? r.dky : r.dkz);
    const std::int64_t lst = cx ? r.lastx : (cy ? r.lasty : r.lastz);
    const std::ptrdiff_t dl = cx ? r.dlx : (cy ? r.dly : r.dlz);
    std::int64_t kn = kmin + dk;
    kn = kn > lst ? detail::kDdaNever : kn;
    r.kx = cx ? kn : r.kx;
    r.ky = cy ? kn : r.ky;
    r.kz = cz ? kn : r.kz;
    r.lin += dl;
    return true;
  };
  const auto finish = [&](const RayLane& r) {
    if (r.k_stop < detail::kDdaNever) {
      // Left the window: the last voxel inside was traversed, nothing is hit.
      queue_miss(r.lin);
      ++clipped;
    } else if (r.hit) {
      std::uint8_t& m = mark[r.lin];
      if (m != 2) {
        m = 2;
        hit_list.push_back(static_cast<std::uint32_t>(r.lin));
      }
    }
  };
  std::size_t k = 0;
  RayLane fresh{};  // setupRay writes here, so that the lanes' addresses never escape
  const auto next = [&](RayLane& lane) {
    while (k < n) {
      if (setupRay(ctx, points[k++], &fresh, st)) {
        lane = fresh;
        return true;
      }
    }
    return false;
  };
  // (Interleaving two walks in one loop was tried: the extra lane state spills out
  // of the registers and the single walk is faster.)
  RayLane lane{};
  while (next(lane)) {
    while (step(lane)) {
    }
    finish(lane);
  }
  st->clipped += clipped;
}

namespace detail {
// Runs a vector ray walk to its end: refill() gives the kernel its first and next
// rays, walk() calls it once; after each call its staging lists go to the per-scan
// lists.
template <class Refill, class Walk>
void driveRayWalk(RayWalkSink* sink, std::vector<std::uint32_t>* hits, std::vector<std::uint32_t>* misses,
                  Refill&& refill, Walk&& walk) {
  refill();
  for (;;) {
    const RayWalkResult r = walk();
    hits->insert(hits->end(), sink->hits, sink->hits + sink->num_hits);
    misses->insert(misses->end(), sink->misses, sink->misses + sink->num_misses);
    sink->num_hits = 0;
    sink->num_misses = 0;
    if (r == RayWalkResult::kDone) break;
    if (r == RayWalkResult::kNeedRays) refill();
  }
}
}  // namespace detail

// The AVX2 walk (detail::walkRaysAvx2, 8 rays at once): rays are set up in chunks
// small enough to stay in L1 and the kernel's staging lists are appended to the
// per-scan lists whenever it stops. Marks the same voxels as walkScalar().
template <class O>
void BasicVoxelMap<O>::walkAvx2(const RayContext& ctx, const Vec3* points, std::size_t n, const WalkOut& out) const {
  InsertStats* const st = out.st;
  constexpr std::size_t kChunk = 64;
  RayLane chunk[kChunk];
  detail::RayWalkLanes lanes;
  lanes.reset();
  detail::RayWalkSink sink;
  sink.mark = out.mark;
  std::size_t k = 0, m = 0;
  const auto refill = [&] {
    m = 0;
    while (k < n && m < kChunk) {
      if (setupRay(ctx, points[k++], &chunk[m], st)) ++m;
    }
    lanes.next = 0;
  };
  detail::driveRayWalk(&sink, out.hits, out.misses, refill,
                       [&] { return detail::walkRaysAvx2(chunk, m, k >= n, &lanes, &sink); });
  st->clipped += sink.clipped;
}

// The AVX-512 walk (detail::walkRaysAvx512, 16 rays at once) over batches of rays set
// up as a structure of arrays; otherwise as walkAvx2(). Marks the same voxels as
// walkScalar().
template <class O>
void BasicVoxelMap<O>::walkAvx512(const RayContext& ctx, const Vec3* points, std::size_t n,
                                  const WalkOut& out) const {
  InsertStats* const st = out.st;
  detail::RayWalkBatch batch;
  detail::RayWalkLanes16 lanes;
  lanes.reset();
  detail::RayWalkSink sink;
  sink.mark = out.mark;
  std::size_t k = 0;
  const auto refill = [&] {
    batch.clear();
    RayLane r;
    while (k < n && !batch.full()) {
      if (setupRay(ctx, points[k++], &r, st)) batch.push(r);
    }
    lanes.next = 0;
  };
  detail::driveRayWalk(&sink, out.hits, out.misses, refill,
                       [&] { return detail::walkRaysAvx512(batch, k >= n, &lanes, &sink); });
  st->clipped += sink.clipped;
}

// Prepares the walk of one point's ray in window-local linear indices (the per-scan
// marks are indexed locally, so the walk never meets the ring's seams). Returns
// false for a rejected point.
template <class O>
bool BasicVoxelMap<O>::setupRay(const RayContext& ctx, const Vec3& p, RayLane* lane, InsertStats* st) const {
  const double dx = p.x() - ctx.origin.x(), dy = p.y() - ctx.origin.y(), dz = p.z() - ctx.origin.z();
  const double len2 = dx * dx + dy * dy + dz * dz;
  // NaN or infinite coordinates, and distances whose square overflows, land here.
  if (!std::isfinite(len2)) {
    ++st->rejected;
    return false;
  }
  double e_vox[3];
  lane->hit = true;
  if (len2 > ctx.range2) {
    const double s = ctx.range / std::sqrt(len2);
    e_vox[0] = (ctx.origin.x() + dx * s) * inv_res_;
    e_vox[1] = (ctx.origin.y() + dy * s) * inv_res_;
    e_vox[2] = (ctx.origin.z() + dz * s) * inv_res_;
    lane->hit = false;
    ++st->truncated;
  } else {
    e_vox[0] = p.x() * inv_res_;
    e_vox[1] = p.y() * inv_res_;
    e_vox[2] = p.z() * inv_res_;
  }
  const int dims[3] = {nx_, ny_, nz_};
  const std::ptrdiff_t stride[3] = {1, nx_, static_cast<std::ptrdiff_t>(nx_) * ny_};
  std::int64_t key[3], dkey[3], last[3];
  std::ptrdiff_t dl[3];
  std::int64_t k_stop = detail::kDdaNever;
  for (int i = 0; i < 3; ++i) {
    // One voxel beyond the window is as far as the walk can need: clamping there
    // keeps any far end (even 1e300) safe to convert, and changes no decision
    // inside the window (the crossing keys do not depend on fb).
    const double fb = std::clamp(std::floor(e_vox[i]), origin_d_[i] - 1.0, origin_d_[i] + dims_d_[i]);
    const detail::DdaAxis ax = detail::ddaAxis(i, ctx.o_vox[i], e_vox[i], ctx.fa[i], fb);
    const double lb = fb - origin_d_[i];
    key[i] = ax.key0;
    dkey[i] = ax.dkey;
    dl[i] = ax.step * stride[i];
    if (lb < 0.0 || lb >= dims_d_[i]) {
      // The end lies beyond this face: stop at the crossing that leaves the window
      // (its key carries the axis, so ties with it follow traceVoxels' order).
      const std::int64_t inside = ax.step > 0 ? dims[i] - 1 - ctx.start[i] : ctx.start[i];
      k_stop = std::min(k_stop, ax.key(inside));
      last[i] = detail::kDdaNever;
    } else {
      last[i] = ax.count > 0 ? ax.key(ax.count - 1) : detail::kDdaNever;
    }
  }
  lane->kx = key[0];
  lane->ky = key[1];
  lane->kz = key[2];
  lane->dkx = dkey[0];
  lane->dky = dkey[1];
  lane->dkz = dkey[2];
  lane->lastx = last[0];
  lane->lasty = last[1];
  lane->lastz = last[2];
  lane->dlx = dl[0];
  lane->dly = dl[1];
  lane->dlz = dl[2];
  lane->lin = ctx.start_lin;
  lane->k_stop = k_stop;
  return true;
}

template <class O>
std::size_t BasicVoxelMap<O>::slotOfLocal(std::uint32_t lin) const {
  // The quotients come from a double reciprocal and a one-step correction (exact for
  // lin < 2^31), cheaper than two integer divisions.
  const std::int64_t nxy = static_cast<std::int64_t>(nx_) * ny_;
  std::int64_t z = static_cast<std::int64_t>(static_cast<double>(lin) * inv_nxy_);
  std::int64_t r = static_cast<std::int64_t>(lin) - z * nxy;
  if (r < 0) {
    --z;
    r += nxy;
  } else if (r >= nxy) {
    ++z;
    r -= nxy;
  }
  std::int64_t y = static_cast<std::int64_t>(static_cast<double>(r) * inv_nx_);
  std::int64_t x = r - y * nx_;
  if (x < 0) {
    --y;
    x += nx_;
  } else if (x >= nx_) {
    ++y;
    x -= nx_;
  }
  return slot(static_cast<int>(x), static_cast<int>(y), static_cast<int>(z));
}

// Every queued voxel once, in list order. A voxel queued as a miss and later as a hit
// carries mark 2 and is skipped in the miss pass (its mark is 0 by then). The queued
// cells are random accesses into the window's arrays, which in flight are cold (the
// control step's other work evicts them between scans): the slots are computed
// kAhead entries ahead and their cache lines prefetched, so that the loads overlap.
// The updates themselves run in the same order as without it (the same map bit for bit).
template <class O>
void BasicVoxelMap<O>::applyQueued(const std::vector<std::uint32_t>& list, bool hit, InsertStats* st) {
  constexpr std::size_t kAhead = 16;  // a power of two
  const std::size_t n = list.size();
  const std::uint32_t* q = list.data();
  std::size_t ring[kAhead];
  const auto fetch = [&](std::size_t k) {
    const std::size_t s = slotOfLocal(q[k]);
    ring[k & (kAhead - 1)] = s;
#if defined(__GNUC__) || defined(__clang__)
    __builtin_prefetch(value_.data() + s, 1);
    __builtin_prefetch(info_.data() + s, 1);
    __builtin_prefetch(mark_.data() + q[k], 1);
#endif
  };
  for (std::size_t k = 0; k < std::min(n, kAhead); ++k) fetch(k);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t s = ring[k & (kAhead - 1)];
    if (k + kAhead < n) fetch(k + kAhead);  // overwrites ring[k & (kAhead - 1)], read above
    const std::uint32_t lin = q[k];
    if (!hit && mark_[lin] != 1) continue;
    mark_[lin] = 0;
    updateCell(s, hit, st);
    if (!hit) ++st->miss_voxels;
  }
}

template <class O>
void BasicVoxelMap<O>::updateCell(std::size_t i, bool hit, InsertStats* st) {
  const Value v = occ_.update(value_[i], hit);
  value_[i] = v;
  const std::uint32_t info = info_[i];
  const std::uint32_t old_state = info & 3u;
  const std::uint32_t new_state = static_cast<std::uint32_t>(occ_.occupied(v) ? CellState::kOccupied : CellState::kFree);
  if (old_state == new_state) return;
  info_[i] = (info & ~3u) | new_state;
  constexpr std::uint32_t kOcc = static_cast<std::uint32_t>(CellState::kOccupied);
  if (old_state != kOcc && new_state != kOcc) return;  // Unknown -> Free
  addStencil(i, new_state == kOcc ? 1 : -1);
  ++st->flipped;
}

// Adds delta to the inflation count of every window cell in the stencil around
// slot i: one contiguous run of slots per stencil row (two where the ring wraps).
template <class O>
void BasicVoxelMap<O>::addStencil(std::size_t i, int delta) {
  int lx, ly, lz;
  localOf(i, &lx, &ly, &lz);
  if (!dist_.empty()) {
    flip_lo_ = flip_lo_.cwiseMin(Vec3i(lx, ly, lz));
    flip_hi_ = flip_hi_.cwiseMax(Vec3i(lx, ly, lz));
  }
  addStencilClipped(lx, ly, lz, static_cast<std::uint32_t>(delta) << 2, fullLocal());  // wraps for -1
}

// Adds inc (delta << 2, wrapping for negative deltas) to the inflation count of the
// cells of local box `clip` in the stencil around local coordinates (lx, ly, lz),
// which may lie outside the window (a cell that has just left it).
template <class O>
void BasicVoxelMap<O>::addStencilClipped(int lx, int ly, int lz, std::uint32_t inc, const Box3i& clip) {
  if (clip.empty()) return;
  std::uint32_t* info = info_.data();
  for (const detail::StencilRow& row : stencil_.rows) {
    const int ty = ly + row.dy;
    const int tz = lz + row.dz;
    if (ty < clip.lo.y() || ty >= clip.hi.y() || tz < clip.lo.z() || tz >= clip.hi.z()) continue;
    const int xa = std::max(clip.lo.x(), lx - row.half_width);
    const int xb = std::min(clip.hi.x() - 1, lx + row.half_width);
    if (xa > xb) continue;
    const int count = xb - xa + 1;
    int sx = xa + shift_x_;
    sx -= sx >= nx_ ? nx_ : 0;
    int sy = ty + shift_y_;
    sy -= sy >= ny_ ? ny_ : 0;
    std::uint32_t* rowp = info + (static_cast<std::size_t>(tz) * ny_ + sy) * nx_;
    const int head = std::min(count, nx_ - sx);
    for (int k = 0; k < head; ++k) rowp[sx + k] += inc;
    for (int k = 0; k < count - head; ++k) rowp[k] += inc;
  }
}

// Rewrites the inflation count of every cell of a local box from the occupancy.
// Along a run axis u (x or y, whichever the box is longer in; the stencil is
// symmetric under swapping x and y, so the same row table serves both), with v the
// other horizontal axis:
//   count(u, v, z) = sum over stencil rows (dv, dz, w) of the occupied cells of
//   source row (v + dv, z + dz) within [u - w, u + w].
// Per source row the occupied cells form runs [a, b]; a run contributes a trapezoid
// in u whose second difference is four impulses (+1 at a - w, -1 at a + w + 1, -1 at
// b - w + 1, +1 at b + w + 2), and two prefix sums turn the impulses back into
// counts. O(cells of the box grown by the stencil extent + target rows * stencil
// rows * runs): long rows keep the per-row overhead small, which is why the run
// axis follows the box.
template <class O>
void BasicVoxelMap<O>::recomputeCounts(const Box3i& box) {
  if (box.empty()) return;
  const int ua = box.hi.x() - box.lo.x() >= box.hi.y() - box.lo.y() ? 0 : 1;  // run axis
  const int va = 1 - ua;
  const int nu = ua == 0 ? nx_ : ny_, nv = ua == 0 ? ny_ : nx_;
  const Vec3i R = stencil_.extent;  // R.x() == R.y()
  const int ru = ua == 0 ? R.x() : R.y(), rv = ua == 0 ? R.y() : R.x();
  const int u0 = box.lo[ua], u1 = box.hi[ua];
  const int su0 = std::max(0, u0 - ru), su1 = std::min(nu, u1 + ru);
  const int sv0 = std::max(0, box.lo[va] - rv), sv1 = std::min(nv, box.hi[va] + rv);
  const int sz0 = std::max(0, box.lo.z() - R.z()), sz1 = std::min(nz_, box.hi.z() + R.z());
  const auto slot_uv = [&](int u, int v, int z) { return ua == 0 ? slot(u, v, z) : slot(v, u, z); };

  const int rows_v = sv1 - sv0;
  const std::size_t num_rows = static_cast<std::size_t>(rows_v) * static_cast<std::size_t>(sz1 - sz0);
  run_begin_.resize(num_rows + 1);
  runs_.clear();
  constexpr std::uint32_t kOcc = static_cast<std::uint32_t>(CellState::kOccupied);
  std::size_t r = 0;
  for (int z = sz0; z < sz1; ++z) {
    for (int v = sv0; v < sv1; ++v, ++r) {
      run_begin_[r] = static_cast<std::uint32_t>(runs_.size() / 2);
      int open = -1;  // start of the current run, or -1
      for (int u = su0; u < su1; ++u) {
        const bool occ = (info_[slot_uv(u, v, z)] & 3u) == kOcc;
        if (occ && open < 0) {
          open = u;
        } else if (!occ && open >= 0) {
          runs_.push_back(open);
          runs_.push_back(u - 1);
          open = -1;
        }
      }
      if (open >= 0) {
        runs_.push_back(open);
        runs_.push_back(su1 - 1);
      }
    }
  }
  run_begin_[num_rows] = static_cast<std::uint32_t>(runs_.size() / 2);

  // The row buffer covers u in [base, u1): every impulse that can affect [u0, u1)
  // lies at or after base = u0 - 2 ru (runs start at >= u0 - ru, w <= ru).
  const int base = u0 - 2 * ru;
  const int len = u1 - base;
  row_buf_.resize(static_cast<std::size_t>(len));
  std::int32_t* buf = row_buf_.data();
  const auto impulse = [&](int u, std::int32_t value) {
    const int k = u - base;
    if (k < len) buf[k] += value;
  };
  for (int z = box.lo.z(); z < box.hi.z(); ++z) {
    for (int v = box.lo[va]; v < box.hi[va]; ++v) {
      std::fill(buf, buf + len, 0);
      for (const detail::StencilRow& row : stencil_.rows) {
        const int vv = v + row.dy, zz = z + row.dz;
        if (vv < sv0 || vv >= sv1 || zz < sz0 || zz >= sz1) continue;
        const std::size_t rr = static_cast<std::size_t>(zz - sz0) * static_cast<std::size_t>(rows_v) +
                               static_cast<std::size_t>(vv - sv0);
        const int w = row.half_width;
        for (std::uint32_t q = run_begin_[rr]; q < run_begin_[rr + 1]; ++q) {
          const int a = runs_[2 * q], b = runs_[2 * q + 1];
          impulse(a - w, 1);
          impulse(a + w + 1, -1);
          impulse(b - w + 1, -1);
          impulse(b + w + 2, 1);
        }
      }
      std::int32_t d1 = 0, f = 0;
      for (int k = 0; k < u0 - base; ++k) {
        d1 += buf[k];
        f += d1;
      }
      for (int u = u0; u < u1; ++u) {
        d1 += buf[u - base];
        f += d1;
        std::uint32_t& info = info_[slot_uv(u, v, z)];
        info = (static_cast<std::uint32_t>(f) << 2) | (info & 3u);
      }
    }
  }
}

// ------------------------------------------------------------------ window

template <class O>
void BasicVoxelMap<O>::resetLocalBox(const Box3i& b) {
  const Value prior = occ_.prior();
  forEachRowSegment(b, [&](std::size_t first, int count, int, int, int) {
    std::fill_n(value_.begin() + static_cast<std::ptrdiff_t>(first), count, prior);
    std::fill_n(info_.begin() + static_cast<std::ptrdiff_t>(first), count, 0u);
  });
}

template <class O>
Check BasicVoxelMap<O>::recenter(const Vec3& c) {
  if (!c.allFinite()) return Error(Status::kInvalidArgument, "VoxelMap::recenter: centre is not finite");
  const double gx = std::floor(c.x() * inv_res_), gy = std::floor(c.y() * inv_res_);
  if (!(std::abs(gx) < detail::kMaxVoxelIndex && std::abs(gy) < detail::kMaxVoxelIndex))
    return Error(Status::kOutOfBounds, "VoxelMap::recenter: centre is more than 2^29 voxels from the origin");
  const Vec3i next(static_cast<int>(gx) - nx_ / 2, static_cast<int>(gy) - ny_ / 2, origin_.z());
  moveOrigin(next);
  return ok();
}

template <class O>
void BasicVoxelMap<O>::moveOrigin(const Vec3i& next) {
  const int dx = next.x() - origin_.x(), dy = next.y() - origin_.y();
  if (dx == 0 && dy == 0) return;
  if (pristine_ || std::abs(dx) >= nx_ || std::abs(dy) >= ny_) {
    clear();  // (nothing to reset in a map not yet written: every cell is Unknown)
    setOrigin(next);
    return;
  }
  // 1. Reset the slots of the cells that leave (old local coordinates); they are the
  //    slots of the cells that enter.
  const Vec3i n = windowCells();
  const Vec3i R = stencil_.extent;
  Box3i leave_x{Vec3i::Zero(), n}, leave_y{Vec3i::Zero(), n};
  if (dx > 0) leave_x.hi.x() = dx; else leave_x.lo.x() = nx_ + dx;
  if (dy > 0) leave_y.hi.y() = dy; else leave_y.lo.y() = ny_ + dy;
  // The leaving cells near enough to the new window to count in it (old local
  // coordinates; leave_y without the corner leave_x already holds), and the overlap
  // cells near enough to the entering cells to count in them (new local coordinates).
  Box3i near_x = leave_x, near_y = leave_y;
  if (dx > 0) near_x.lo.x() = std::max(0, dx - R.x()); else near_x.hi.x() = std::min(nx_, nx_ + dx + R.x());
  if (dy > 0) near_y.lo.y() = std::max(0, dy - R.y()); else near_y.hi.y() = std::min(ny_, ny_ + dy + R.y());
  if (dx > 0) near_y.lo.x() = dx; else near_y.hi.x() = nx_ + dx;
  Box3i overlap{Vec3i::Zero(), n};  // new local coordinates
  overlap.lo.x() = std::max(0, -dx);
  overlap.hi.x() = nx_ - std::max(0, dx);
  overlap.lo.y() = std::max(0, -dy);
  overlap.hi.y() = ny_ - std::max(0, dy);
  Box3i enter_x{Vec3i::Zero(), n}, enter_y{Vec3i::Zero(), n};
  if (dx > 0) enter_x.lo.x() = nx_ - dx; else enter_x.hi.x() = -dx;
  if (dy > 0) enter_y.lo.y() = ny_ - dy; else enter_y.hi.y() = -dy;
  if (dx == 0) enter_x.hi.x() = enter_x.lo.x();
  if (dy == 0) enter_y.hi.y() = enter_y.lo.y();
  Box3i enter_y_only = enter_y;  // without the corner enter_x holds
  enter_y_only.lo.x() = overlap.lo.x();
  enter_y_only.hi.x() = overlap.hi.x();
  Box3i feed_x = overlap, feed_y = overlap;  // overlap cells within the stencil of an entering one
  if (dx > 0) feed_x.lo.x() = std::max(overlap.lo.x(), overlap.hi.x() - R.x()); else feed_x.hi.x() = std::min(overlap.hi.x(), overlap.lo.x() + R.x());
  if (dy > 0) feed_y.lo.y() = std::max(overlap.lo.y(), overlap.hi.y() - R.y()); else feed_y.hi.y() = std::min(overlap.hi.y(), overlap.lo.y() + R.y());
  if (dx == 0) feed_x.hi.x() = feed_x.lo.x();
  if (dy == 0) feed_y.hi.y() = feed_y.lo.y();
  if (dx != 0) {  // feed_y without the cells feed_x holds
    if (dx > 0) feed_y.hi.x() = std::min(feed_y.hi.x(), feed_x.lo.x()); else feed_y.lo.x() = std::max(feed_y.lo.x(), feed_x.hi.x());
  }
  // The inflation counts can follow the move in two exact ways: (a) subtract the
  // stencils of the occupied cells that leave from the overlap and add those of the
  // occupied overlap cells near the entering faces to the entering cells, O(those
  // cells x stencil rows): cheap for a sensed map, whose faces lie mostly in unknown
  // space; (b) rebuild the entering slabs and the trailing bands from the occupancy,
  // O(cells of the slabs and bands grown by the stencil): cheaper when the faces are
  // crowded (a loaded world). (a) is tried first and gives up on (b) once it has
  // met more occupied cells than the measured break-even allows, before it has
  // changed anything. Both give the same counts.
  const double slab_cells =
      static_cast<double>(std::abs(dx)) * ny_ * nz_ + static_cast<double>(std::abs(dy)) * nx_ * nz_;
  const double band_cells = static_cast<double>(dx != 0) * 3.0 * R.x() * ny_ * nz_ +
                            static_cast<double>(dy != 0) * 3.0 * R.y() * nx_ * nz_;
  const std::size_t limit = static_cast<std::size_t>(
      kRecenterBreakEven * (slab_cells + band_cells) / static_cast<double>(std::max<std::size_t>(stencil_.rows.size(), 1)));
  constexpr std::uint32_t kOcc = static_cast<std::uint32_t>(CellState::kOccupied);
  const Vec3i d(dx, dy, 0);
  moved_.clear();
  // Appends the occupied cells of old-local box b in new local coordinates; false
  // once there are more than `limit`.
  const auto collect = [&](const Box3i& b) {
    bool within = true;
    forEachRowSegment(b, [&](std::size_t first, int count, int lx, int ly, int lz) {
      if (!within) return;
      const std::uint32_t* row = info_.data() + first;
      for (int q = 0; q < count; ++q)
        if ((row[q] & 3u) == kOcc) {
          moved_.push_back(lx + q - dx);
          moved_.push_back(ly - dy);
          moved_.push_back(lz);
        }
      within = moved_.size() <= 3 * limit;
    });
    return within;
  };
  bool incremental = collect(near_x) && collect(near_y);
  const std::size_t leaving = moved_.size();
  // Overlap cells near the entering faces, read through the old origin (before the
  // reset): old local = new local + d.
  incremental = incremental && collect(Box3i{feed_x.lo + d, feed_x.hi + d}) && collect(Box3i{feed_y.lo + d, feed_y.hi + d});
  if (dx != 0) resetLocalBox(leave_x);
  if (dy != 0) resetLocalBox(leave_y);
  setOrigin(next);
  if (incremental) {
    // 2a. (new local coordinates)
    const std::int32_t* m = moved_.data();
    for (std::size_t k = 0; k < leaving; k += 3) addStencilClipped(m[k], m[k + 1], m[k + 2], ~std::uint32_t{0} << 2, overlap);
    for (std::size_t k = leaving; k < moved_.size(); k += 3) {
      addStencilClipped(m[k], m[k + 1], m[k + 2], std::uint32_t{1} << 2, enter_x);
      addStencilClipped(m[k], m[k + 1], m[k + 2], std::uint32_t{1} << 2, enter_y_only);
    }
  } else {
    // 2b. Entering cells start from the occupied cells of the overlap near the
    //     entering face; cells within the stencil extent of the trailing face lose
    //     the contributions of cells that left.
    Box3i band_x{Vec3i::Zero(), n}, band_y{Vec3i::Zero(), n};
    if (dx > 0) band_x.hi.x() = std::min(R.x(), nx_); else band_x.lo.x() = std::max(0, nx_ - R.x());
    if (dy > 0) band_y.hi.y() = std::min(R.y(), ny_); else band_y.lo.y() = std::max(0, ny_ - R.y());
    if (dx != 0) {
      recomputeCounts(enter_x);
      recomputeCounts(band_x);
    }
    if (dy != 0) {
      recomputeCounts(enter_y);
      recomputeCounts(band_y);
    }
  }
  // 3. Distance field: the entering cells, and the cells within distance_max of the
  //    trailing faces (their nearest obstacle may have left).
  if (!dist_.empty()) {
    const int D = dist_cells_ + 1;
    if (dx != 0) {
      Box3i tx{Vec3i::Zero(), n};
      if (dx > 0) tx.hi.x() = std::min(D, nx_); else tx.lo.x() = std::max(0, nx_ - D);
      markDirtyLocal(enter_x);
      markDirtyLocal(tx);
    }
    if (dy != 0) {
      Box3i ty{Vec3i::Zero(), n};
      if (dy > 0) ty.hi.y() = std::min(D, ny_); else ty.lo.y() = std::max(0, ny_ - D);
      markDirtyLocal(enter_y);
      markDirtyLocal(ty);
    }
  }
}

template <class O>
void BasicVoxelMap<O>::clear() {
  if (pristine_) {  // every cell is as the fills below would leave it
    num_dirty_ = 0;
    return;
  }
  std::fill(value_.begin(), value_.end(), occ_.prior());
  std::fill(info_.begin(), info_.end(), 0u);
  std::fill(mark_.begin(), mark_.end(), std::uint8_t{0});
  if (!dist_.empty()) {
    std::fill(dist_.begin(), dist_.end(), static_cast<float>(params_.distance_max));
    num_dirty_ = 0;
  }
  pristine_ = true;
}

template <class O>
Check BasicVoxelMap<O>::copyOccupancyFrom(const BasicVoxelMap& other) {
  if (&other == this) return ok();
  const VoxelMapParams& a = params_;
  const VoxelMapParams& b = other.params_;
  if (res_ != other.res_ || windowCells() != other.windowCells() || origin_.z() != other.origin_.z())
    return Error(Status::kInvalidArgument,
                 "VoxelMap::copyOccupancyFrom: the maps differ in resolution, window cells or z_min");
  if (a.prob_hit != b.prob_hit || a.prob_miss != b.prob_miss || a.clamp_min != b.clamp_min ||
      a.clamp_max != b.clamp_max || a.occupancy_threshold != b.occupancy_threshold)
    return Error(Status::kInvalidArgument, "VoxelMap::copyOccupancyFrom: the maps differ in occupancy probabilities");
  // This map's counts are exact for its own states at all times. Following other's
  // window (moveOrigin) keeps them exact; then only the cells whose occupied bit
  // differs need their stencil added or removed, which for a map synced again after a
  // few scans is far cheaper than the bulk rebuild. Past the break-even (about one
  // flip per stencil row per cell of the window) the bulk rebuild runs instead. Both
  // give the same counts.
  moveOrigin(other.origin_);
  pristine_ = false;
  std::copy(other.value_.begin(), other.value_.end(), value_.begin());
  const std::uint32_t* src = other.info_.data();
  std::uint32_t* dst = info_.data();
  constexpr std::uint32_t kOcc = static_cast<std::uint32_t>(CellState::kOccupied);
  const std::size_t limit =
      static_cast<std::size_t>(kCopyBreakEven * static_cast<double>(num_cells_) /
                               static_cast<double>(std::max<std::size_t>(stencil_.rows.size(), 1)));
  flips_.clear();
  bool incremental = true;
  for (std::size_t i = 0; i < num_cells_; ++i) {
    const std::uint32_t s = src[i] & 3u, d = dst[i] & 3u;
    if (s == d) continue;
    if (incremental && ((s == kOcc) != (d == kOcc))) {
      if (flips_.size() < limit)
        flips_.push_back(static_cast<std::uint32_t>(i));
      else
        incremental = false;
    }
    dst[i] = (dst[i] & ~3u) | s;
  }
  if (incremental) {
    for (const std::uint32_t i : flips_) addStencil(i, (dst[i] & 3u) == kOcc ? 1 : -1);
  } else {
    recomputeCounts(fullLocal());
  }
  if (!dist_.empty()) {
    num_dirty_ = 0;
    markDirtyLocal(fullLocal());
  }
  return ok();
}

template <class O>
Check BasicVoxelMap<O>::setState(const Vec3i& idx, CellState s) {
  if (s == CellState::kOutOfWindow) return Error(Status::kInvalidArgument, "VoxelMap::setState: kOutOfWindow is not a cell state");
  std::size_t i = 0;
  if (!locate(idx, &i)) return Error(Status::kOutOfBounds, "VoxelMap::setState: voxel outside the window");
  pristine_ = false;
  value_[i] = s == CellState::kOccupied ? occ_.certainlyOccupied()
                                        : (s == CellState::kFree ? occ_.certainlyFree() : occ_.prior());
  const std::uint32_t info = info_[i];
  const std::uint32_t old_state = info & 3u;
  const std::uint32_t new_state = static_cast<std::uint32_t>(s);
  if (old_state == new_state) return ok();
  info_[i] = (info & ~3u) | new_state;
  constexpr std::uint32_t kOcc = static_cast<std::uint32_t>(CellState::kOccupied);
  if (old_state == kOcc || new_state == kOcc) {
    flip_lo_ = Vec3i::Constant(std::numeric_limits<int>::max());
    flip_hi_ = Vec3i::Constant(std::numeric_limits<int>::min());
    addStencil(i, new_state == kOcc ? 1 : -1);
    if (!dist_.empty())
      markDirtyLocal(Box3i{flip_lo_ - Vec3i::Constant(dist_cells_), flip_hi_ + Vec3i::Constant(dist_cells_ + 1)});
  }
  return ok();
}

template <class O>
std::size_t BasicVoxelMap<O>::loadWorld(const ObstacleWorld& world) {
  pristine_ = false;
  std::fill(value_.begin(), value_.end(), occ_.certainlyFree());
  std::fill(info_.begin(), info_.end(), static_cast<std::uint32_t>(CellState::kFree));
  std::fill(mark_.begin(), mark_.end(), std::uint8_t{0});
  const double eps = 1e-6 * res_;
  const Value occ_value = occ_.certainlyOccupied();
  constexpr std::uint32_t kOcc = static_cast<std::uint32_t>(CellState::kOccupied);
  std::size_t occupied = 0;
  // Local index range of the voxels whose grown closed box [g res - eps, (g + 1) res
  // + eps] meets [lo, hi] on axis i.
  const auto range = [&](int i, double lo, double hi, int* a, int* b) {
    const double ga = std::ceil((lo - eps) * inv_res_) - 1.0 - origin_d_[i];
    const double gb = std::floor((hi + eps) * inv_res_) - origin_d_[i] + 1.0;
    *a = static_cast<int>(std::clamp(ga, 0.0, dims_d_[i]));
    *b = static_cast<int>(std::clamp(gb, 0.0, dims_d_[i]));
  };
  const auto mark_column = [&](int lx, int ly, int z0, int z1) {
    for (int z = z0; z < z1; ++z) {
      const std::size_t i = slot(lx, ly, z);
      if ((info_[i] & 3u) == kOcc) continue;
      info_[i] = kOcc;
      value_[i] = occ_value;
      ++occupied;
    }
  };
  for (const Cylinder& c : world.cylinders()) {
    int x0, x1, y0, y1, z0, z1;
    range(0, c.center_xy.x() - c.radius, c.center_xy.x() + c.radius, &x0, &x1);
    range(1, c.center_xy.y() - c.radius, c.center_xy.y() + c.radius, &y0, &y1);
    range(2, c.z_min, c.z_max, &z0, &z1);
    if (z0 >= z1) continue;
    const double r2 = c.radius * c.radius;
    for (int ly = y0; ly < y1; ++ly) {
      const double ya = (origin_d_[1] + ly) * res_ - eps, yb = ya + res_ + 2.0 * eps;
      const double ey = std::max({ya - c.center_xy.y(), 0.0, c.center_xy.y() - yb});
      for (int lx = x0; lx < x1; ++lx) {
        const double xa = (origin_d_[0] + lx) * res_ - eps, xb = xa + res_ + 2.0 * eps;
        const double ex = std::max({xa - c.center_xy.x(), 0.0, c.center_xy.x() - xb});
        if (ex * ex + ey * ey <= r2) mark_column(lx, ly, z0, z1);
      }
    }
  }
  for (const Box& b : world.boxes()) {
    int x0, x1, y0, y1, z0, z1;
    range(0, b.min.x(), b.max.x(), &x0, &x1);
    range(1, b.min.y(), b.max.y(), &y0, &y1);
    range(2, b.min.z(), b.max.z(), &z0, &z1);
    for (int ly = y0; ly < y1; ++ly)
      for (int lx = x0; lx < x1; ++lx) mark_column(lx, ly, z0, z1);
  }
  recomputeCounts(fullLocal());
  if (!dist_.empty()) {
    num_dirty_ = 0;
    markDirtyLocal(fullLocal());
  }
  return occupied;
}

// ------------------------------------------------------------------ distance field

template <class O>
void BasicVoxelMap<O>::markDirtyGlobal(const Box3i& g) {
  if (g.empty() || dist_.empty()) return;
  // Merge into a box that already contains it, or keep it, or (all kMaxDirty slots
  // taken) merge it into the box whose bounding union grows least.
  for (int k = 0; k < num_dirty_; ++k) {
    if ((dirty_[k].lo.array() <= g.lo.array()).all() && (dirty_[k].hi.array() >= g.hi.array()).all()) return;
  }
  if (num_dirty_ < kMaxDirty) {
    dirty_[num_dirty_++] = g;
    return;
  }
  int best = 0;
  long long best_growth = std::numeric_limits<long long>::max();
  for (int k = 0; k < num_dirty_; ++k) {
    const Box3i u{dirty_[k].lo.cwiseMin(g.lo), dirty_[k].hi.cwiseMax(g.hi)};
    const long long growth = u.volume() - dirty_[k].volume();
    if (growth < best_growth) {
      best_growth = growth;
      best = k;
    }
  }
  dirty_[best].lo = dirty_[best].lo.cwiseMin(g.lo);
  dirty_[best].hi = dirty_[best].hi.cwiseMax(g.hi);
}

template <class O>
Check BasicVoxelMap<O>::updateDistanceField() {
  if (dist_.empty())
    return Error(Status::kInvalidArgument, "VoxelMap::updateDistanceField: distance_field is disabled in the params");
  const Vec3i n = windowCells();
  const float cap = static_cast<float>(params_.distance_max);
  constexpr std::uint32_t kOcc = static_cast<std::uint32_t>(CellState::kOccupied);
  for (int k = 0; k < num_dirty_; ++k) {
    // Output box (local, clipped to the window) and the input box around it.
    const Box3i out{(dirty_[k].lo - origin_).cwiseMax(Vec3i::Zero()), (dirty_[k].hi - origin_).cwiseMin(n)};
    if (out.empty()) continue;
    const Box3i in{(out.lo - Vec3i::Constant(dist_cells_)).cwiseMax(Vec3i::Zero()),
                   (out.hi + Vec3i::Constant(dist_cells_)).cwiseMin(n)};
    const Vec3i m = in.hi - in.lo;
    std::int32_t* grid = edt_grid_.data();
    forEachRowSegment(in, [&](std::size_t first, int count, int lx, int ly, int lz) {
      std::int32_t* g = grid + (static_cast<std::size_t>(lz - in.lo.z()) * m.y() + (ly - in.lo.y())) * m.x() +
                        (lx - in.lo.x());
      for (int q = 0; q < count; ++q)
        g[q] = (info_[first + static_cast<std::size_t>(q)] & 3u) == kOcc ? 0 : kEdtInfinity;
    });
    squaredDistanceTransform3d(grid, m.x(), m.y(), m.z(), &edt_ws_);
    forEachRowSegment(out, [&](std::size_t first, int count, int lx, int ly, int lz) {
      const std::int32_t* g = grid + (static_cast<std::size_t>(lz - in.lo.z()) * m.y() + (ly - in.lo.y())) * m.x() +
                              (lx - in.lo.x());
      for (int q = 0; q < count; ++q) {
        const float d = g[q] >= kEdtInfinity ? cap : static_cast<float>(std::sqrt(static_cast<double>(g[q])) * res_);
        dist_[first + static_cast<std::size_t>(q)] = std::min(d, cap);
      }
    });
  }
  num_dirty_ = 0;
  return ok();
}

}  // namespace kinojgm
