#pragma once
// Implementation of CorridorDecomposer (see corridor_decomposer.hpp).

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "kinojgm/core/timing.hpp"
#include "kinojgm/corridor/detail/mvie.hpp"
#include "kinojgm/corridor/detail/small_lp.hpp"
#include "kinojgm/map/occupancy.hpp"
#include "kinojgm/map/voxel_map_params.hpp"

namespace kinojgm {
namespace detail {

/// Closest point of the segment [p0, p1] to the box [lo, hi]: the parameter t in [0, 1]
/// of the segment point (golden-section search on the convex squared distance).
inline double closestSegmentParamToBox(const Vec3& p0, const Vec3& p1, const Vec3& lo, const Vec3& hi) {
  auto f = [&](double t) {
    const Vec3 p = p0 + t * (p1 - p0);
    return (p - p.cwiseMax(lo).cwiseMin(hi)).squaredNorm();
  };
  constexpr double kG = 0.6180339887498949;
  double a = 0.0, b = 1.0;
  double x1 = b - kG * (b - a), x2 = a + kG * (b - a);
  double f1 = f(x1), f2 = f(x2);
  for (int it = 0; it < 60; ++it) {
    if (f1 <= f2) {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = b - kG * (b - a);
      f1 = f(x1);
    } else {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = a + kG * (b - a);
      f2 = f(x2);
    }
  }
  double t = 0.5 * (a + b);
  // The ends, in case the minimum sits there (a flat valley).
  if (f(0.0) <= f(t)) t = 0.0;
  if (f(1.0) < f(t)) t = 1.0;
  return t;
}

/// Distance from p to the segment [a, b].
inline double pointSegmentDistance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double l2 = ab.squaredNorm();
  const double t = l2 > 0.0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

}  // namespace detail

template <class Map>
CorridorDecomposer<Map>::CorridorDecomposer(const CorridorOptions& options) : options_(options) {
  const Check c = options_.validate();
  if (!c) throw std::invalid_argument(c.message());
  samples_.reserve(4096);
  times_.reserve(4096);
  occ_.reserve(1u << 14);
  runs_.reserve(1u << 14);
  surf_bits_.reserve(1u << 14);
  obs_c_.reserve(8192);
  obs_e_.reserve(8192);
  obs_q_.reserve(8192);
  obs_d_.reserve(8192);
  active_.reserve(8192);
  message_.reserve(256);
}

template <class Map>
Status CorridorDecomposer<Map>::fail(Status s, std::string msg) {
  message_ = std::move(msg);
  return s;
}

template <class Map>
Status CorridorDecomposer<Map>::finish(Status s, Corridor* out) {
  // Failures other than the budgets leave no polytope behind; kOk, kTimeout and
  // kMaxIterations keep the ones made (decomposeSamples() trimmed the rest).
  if (s != Status::kOk && s != Status::kTimeout && s != Status::kMaxIterations) {
    out->polytopes.clear();
    out->t_begin.clear();
    out->t_end.clear();
  }
  return s;
}

// ------------------------------------------------------------------ entry points

template <class Map>
Status CorridorDecomposer<Map>::decompose(const Route& route, const Map& map, Corridor* out) {
  const Stopwatch watch;
  stats_ = CorridorStats{};
  message_.clear();
  if (out == nullptr) return fail(Status::kInvalidArgument, "CorridorDecomposer: null output");
  // The polytopes are overwritten in place (their storage reused), see decomposeSamples().
  out->t_begin.clear();
  out->t_end.clear();
  if (route.empty() || !(route.duration() > 0.0))
    return finish(fail(Status::kInvalidArgument, "CorridorDecomposer: empty route"), out);
  samples_.clear();
  times_.clear();
  if (!route.startPosition().allFinite())
    return finish(fail(Status::kInvalidArgument, "CorridorDecomposer: non-finite route start"), out);
  samples_.push_back(route.startPosition());
  times_.push_back(0.0);
  constexpr std::size_t kMaxSamples = 10000000;
  for (std::size_t k = 0; k < route.size(); ++k) {
    const RouteSegment& seg = route.segments()[k];
    const double vmax = maxSpeed(seg);
    const double len = vmax * seg.duration;
    if (!std::isfinite(len) || !seg.p0.allFinite())
      return finish(fail(Status::kInvalidArgument, "CorridorDecomposer: non-finite route segment " + std::to_string(k)), out);
    const double steps = std::ceil(len / options_.sample_spacing);
    if (samples_.size() + steps > kMaxSamples)
      return finish(fail(Status::kInvalidArgument, "CorridorDecomposer: route too long for sample_spacing"), out);
    const int n = std::max(1, static_cast<int>(steps));
    const double t0 = route.segmentStartTime(k);
    for (int i = 1; i <= n; ++i) {
      const double t = seg.duration * i / n;
      const Vec3 p = seg.position(t);
      if ((p - samples_.back()).squaredNorm() <= 1e-18) continue;  // at rest: nothing new
      samples_.push_back(p);
      times_.push_back(t0 + t);
    }
  }
  const Status s = decomposeSamples(map, out);
  if (s == Status::kOk && !out->t_end.empty()) out->t_end.back() = route.duration();
  stats_.time_s = watch.seconds();
  return finish(s, out);
}

template <class Map>
Status CorridorDecomposer<Map>::decompose(const std::vector<Vec3>& polyline, const Map& map, Corridor* out) {
  const Stopwatch watch;
  stats_ = CorridorStats{};
  message_.clear();
  if (out == nullptr) return fail(Status::kInvalidArgument, "CorridorDecomposer: null output");
  out->t_begin.clear();
  out->t_end.clear();
  samples_.clear();
  times_.clear();
  if (polyline.empty()) return finish(fail(Status::kInvalidArgument, "CorridorDecomposer: empty polyline"), out);
  double arc = 0.0;
  for (std::size_t k = 0; k < polyline.size(); ++k) {
    const Vec3& p = polyline[k];
    if (!p.allFinite())
      return finish(fail(Status::kInvalidArgument, "CorridorDecomposer: non-finite polyline point " + std::to_string(k)), out);
    if (samples_.empty()) {
      samples_.push_back(p);
      times_.push_back(0.0);
      continue;
    }
    const Vec3 a = samples_.back();
    const double len = (p - a).norm();
    if (len <= 1e-9) continue;  // duplicate point
    const int n = std::max(1, static_cast<int>(std::ceil(len / options_.sample_spacing)));
    for (int i = 1; i <= n; ++i) {
      samples_.push_back(i == n ? p : Vec3(a + (p - a) * (static_cast<double>(i) / n)));
      times_.push_back(arc + len * i / n);
    }
    arc += len;
  }
  const Status s = decomposeSamples(map, out);
  stats_.time_s = watch.seconds();
  return finish(s, out);
}

template <class Map>
Status CorridorDecomposer<Map>::decomposeSegment(const Vec3& p0, const Vec3& p1, const Map& map, Polytope* out) {
  const Stopwatch watch;
  stats_ = CorridorStats{};
  message_.clear();
  if (out == nullptr) return fail(Status::kInvalidArgument, "CorridorDecomposer: null output");
  if (!p0.allFinite() || !p1.allFinite())
    return fail(Status::kInvalidArgument, "CorridorDecomposer: non-finite segment end");
  samples_.clear();
  times_.clear();
  samples_.push_back(p0);
  samples_.push_back(p1);
  Status s = checkSamples(map);
  cache_valid_ = false;
  ahead_from_ = samples_.size();  // nothing ahead
  if (s == Status::kOk) s = build(map, p0, p1, 0, out);
  if (s == Status::kOk) {
    stats_.polytopes = 1;
    stats_.faces = static_cast<std::size_t>(out->numFaces());
  }
  stats_.time_s = watch.seconds();
  return s;
}

// ------------------------------------------------------------------ the path

template <class Map>
Status CorridorDecomposer<Map>::checkSamples(const Map& map) {
  for (std::size_t k = 0; k < samples_.size(); ++k) {
    const CellState st = map.state(samples_[k]);
    if (st == CellState::kOutOfWindow)
      return fail(Status::kOutOfBounds,
                  "CorridorDecomposer: path point " + std::to_string(k) + " lies outside the map window");
    const bool blocked = st == CellState::kOccupied || (options_.unknown_is_obstacle && st == CellState::kUnknown);
    if (blocked && k == 0)
      return fail(Status::kStartInCollision, "CorridorDecomposer: the first path point is in an obstacle voxel");
    if (blocked)
      return fail(Status::kInfeasible,
                  "CorridorDecomposer: path point " + std::to_string(k) + " is in an obstacle voxel");
  }
  return Status::kOk;
}

template <class Map>
std::size_t CorridorDecomposer<Map>::greedyEnd(std::size_t s) const {
  const std::size_t n = samples_.size();
  std::size_t e = s + 1;
  while (e + 1 < n) {
    const std::size_t c = e + 1;
    if ((samples_[c] - samples_[s]).norm() > options_.max_segment_length) break;
    bool follows = true;
    for (std::size_t k = s + 1; k < c && follows; ++k)
      follows = detail::pointSegmentDistance(samples_[k], samples_[s], samples_[c]) <= options_.max_chord_deviation;
    if (!follows) break;
    e = c;
  }
  return e;
}

template <class Map>
Status CorridorDecomposer<Map>::decomposeSamples(const Map& map, Corridor* out) {
  const Deadline deadline(options_.time_budget);
  stats_.samples = samples_.size();
  cache_valid_ = false;  // the map may have changed since the last call
  if (samples_.size() < 2) return fail(Status::kInvalidArgument, "CorridorDecomposer: zero-length path");
  Status s = checkSamples(map);
  if (s != Status::kOk) return s;
  std::vector<Polytope>& polys = out->polytopes;
  // Polytopes are written over the previous call's (Eigen keeps a matrix's storage
  // when its size does not change), then the vector is trimmed.
  std::size_t count = 0;
  std::size_t first = 0;
  const std::size_t n = samples_.size();
  while (first + 1 < n) {
    if (deadline.expired()) {
      s = fail(Status::kTimeout,
               "CorridorDecomposer: time budget exhausted after " + std::to_string(count) + " polytopes");
      break;
    }
    if (count >= options_.max_polytopes) {
      s = fail(Status::kMaxIterations, "CorridorDecomposer: max_polytopes reached");
      break;
    }
    if (polys.size() <= count) polys.emplace_back();
    Polytope& poly = polys[count];
    std::size_t last = greedyEnd(first);
    ahead_from_ = last;
    for (;;) {
      s = build(map, samples_[first], samples_[last], count, &poly);
      if (s != Status::kOk) break;
      bool inside = true;
      for (std::size_t k = first + 1; k < last && inside; ++k) inside = poly.contains(samples_[k]);
      if (inside) break;
      if (last - first <= 1) {
        s = fail(Status::kInfeasible,
                 "CorridorDecomposer: segment " + std::to_string(count) + " does not contain its samples");
        break;
      }
      last = first + (last - first) / 2;
      ++stats_.splits;
    }
    if (s != Status::kOk) {
      message_ += " (route interval [" + std::to_string(times_[first]) + ", " + std::to_string(times_[last]) + "])";
      break;
    }
    out->t_begin.push_back(times_[first]);
    out->t_end.push_back(times_[last]);
    stats_.faces += static_cast<std::size_t>(poly.numFaces());
    ++count;
    first = last;
  }
  polys.resize(count);
  stats_.polytopes = count;
  return s;
}

// ------------------------------------------------------------------ one polytope

template <class Map>
Status CorridorDecomposer<Map>::build(const Map& map, const Vec3& p0, const Vec3& p1, std::size_t segment,
                                      Polytope* out) {
  res_ = map.resolution();
  const Aabb window = map.window();
  Vec3 half = options_.box_half_size;
  for (int attempt = 0; attempt <= options_.max_box_shrinks; ++attempt) {
    Aabb box{p0.cwiseMin(p1) - half, p0.cwiseMax(p1) + half};
    box.min = box.min.cwiseMax(window.min);
    box.max = box.max.cwiseMin(window.max);
    Status st = Status::kOk;
    if (buildInBox(map, p0, p1, box, &st, segment)) {
      if (st != Status::kOk) return st;
      int k = 0;
      for (int i = 0; i < num_faces_; ++i) k += keep_[static_cast<std::size_t>(i)];
      out->A.resize(k, 3);
      out->b.resize(k);
      int r = 0;
      for (int i = 0; i < num_faces_; ++i) {
        if (!keep_[static_cast<std::size_t>(i)]) continue;
        const Face& f = faces_[static_cast<std::size_t>(i)];
        out->A.row(r) = f.n.transpose();
        out->b[r] = f.b;
        ++r;
      }
      return Status::kOk;
    }
    half *= 0.6;
    ++stats_.box_shrinks;
  }
  return fail(Status::kInfeasible, "CorridorDecomposer: segment " + std::to_string(segment) + " needs more than " +
                                       std::to_string(options_.max_faces) + " faces even in the smallest box");
}

template <class Map>
bool CorridorDecomposer<Map>::gatherObstacles(const Map& map, const Aabb& box) {
  const double res = res_, h = 0.5 * res, m = options_.margin;
  // Voxels whose cubes reach within margin of the box (per axis), with one voxel
  // more on each side for rounding.
  auto rangeOf = [&](const Vec3& bmin, const Vec3& bmax, Vec3i* lo, Vec3i* hi) {
    for (int j = 0; j < 3; ++j) {
      (*lo)[j] = static_cast<int>(std::floor((bmin[j] - m) / res)) - 1;
      (*hi)[j] = static_cast<int>(std::floor((bmax[j] + m) / res)) + 2;
    }
  };
  auto volume = [](const Vec3i& lo, const Vec3i& hi) {
    return static_cast<double>(hi.x() - lo.x()) * (hi.y() - lo.y()) * (hi.z() - lo.z());
  };
  Vec3i need_lo, need_hi;
  rangeOf(box.min, box.max, &need_lo, &need_hi);
  const bool hit = cache_valid_ && (need_lo.array() >= cache_lo_.array()).all() &&
                   (need_hi.array() <= cache_hi_.array()).all();
  if (!hit) {
    // Read the map once for this segment and, as far as the grid stays within three
    // times this segment's volume, for the boxes of the path samples ahead:
    // consecutive boxes overlap, and reading the map (cache misses in a 9 MB window)
    // is the dominant cost otherwise.
    Vec3i lo = need_lo, hi = need_hi;
    const double budget = 4.0 * volume(need_lo, need_hi);
    const Aabb window = map.window();
    for (std::size_t k = ahead_from_; k < samples_.size(); ++k) {
      const Vec3& p = samples_[k];
      Vec3i plo, phi;
      rangeOf((p - options_.box_half_size).cwiseMax(window.min), (p + options_.box_half_size).cwiseMin(window.max),
              &plo, &phi);
      const Vec3i ulo = lo.cwiseMin(plo), uhi = hi.cwiseMax(phi);
      if (volume(ulo, uhi) > budget) break;
      lo = ulo;
      hi = uhi;
    }
    // The grid: one bit per voxel, a column of ceil(nz / 64) words per (x, y), so that
    // the surface test and the runs along z are word operations.
    const Vec3i dims = hi - lo;
    const std::size_t nx = static_cast<std::size_t>(dims.x()), ny = static_cast<std::size_t>(dims.y()),
                      nz = static_cast<std::size_t>(dims.z());
    const std::size_t W = (nz + 63) / 64;
    col_words_ = W;
    const bool uio = options_.unknown_is_obstacle;
    // Out of the window: unknown (obstacle iff unknown_is_obstacle).
    const std::uint64_t all = ~std::uint64_t{0};
    occ_.assign(nx * ny * W, uio ? all : 0);
    if (uio && nz % 64 != 0)
      for (std::size_t c = 0; c < nx * ny; ++c) occ_[c * W + W - 1] = all >> (64 - nz % 64);
    map.forEachVoxelRow(lo, hi, [&](const Vec3i& first, int count, const auto& row) {
      const std::size_t z = static_cast<std::size_t>(first.z() - lo.z());
      const std::size_t word = z / 64;
      const std::uint64_t bit = std::uint64_t{1} << (z % 64);
      std::uint64_t* dst = occ_.data() +
                           ((static_cast<std::size_t>(first.y() - lo.y())) * nx +
                            static_cast<std::size_t>(first.x() - lo.x())) * W + word;
      if (uio) {
        for (int k = 0; k < count; ++k) {
          const CellState st = row[k];
          if (st == CellState::kFree) dst[static_cast<std::size_t>(k) * W] &= ~bit;
        }
      } else if (W == 1) {
        // Branch-free and unit-stride: the compiler vectorises it (this loop reads the
        // map, the largest cost of a polytope).
        const unsigned shift = static_cast<unsigned>(z % 64);
        for (int k = 0; k < count; ++k)
          dst[k] |= static_cast<std::uint64_t>(row[k] == CellState::kOccupied) << shift;
      } else {
        for (int k = 0; k < count; ++k)
          if (row[k] == CellState::kOccupied) dst[static_cast<std::size_t>(k) * W] |= bit;
      }
    });
    stats_.voxels_read += nx * ny * nz;
    // Surface voxels: an obstacle with a face neighbour that is not one (the grid's
    // rim counts as surface: those voxels may border anything).
    surf_bits_.assign(nx * ny * W, 0);
    for (std::size_t y = 0; y < ny; ++y)
      for (std::size_t x = 0; x < nx; ++x) {
        const std::size_t c = (y * nx + x) * W;
        const bool rim = x == 0 || y == 0 || x + 1 == nx || y + 1 == ny;
        for (std::size_t w = 0; w < W; ++w) {
          const std::uint64_t o = occ_[c + w];
          if (!o) continue;
          if (rim) {
            surf_bits_[c + w] = o;
            continue;
          }
          // Neighbours above and below (bit z + 1 and z - 1), across words; nothing
          // beyond the grid's z range.
          const std::uint64_t up = (o >> 1) | (w + 1 < W ? occ_[c + w + 1] << 63 : 0);
          const std::uint64_t down = (o << 1) | (w > 0 ? occ_[c + w - 1] >> 63 : 0);
          const std::uint64_t inner =
              up & down & occ_[c + w - W] & occ_[c + w + W] & occ_[c + w - nx * W] & occ_[c + w + nx * W];
          surf_bits_[c + w] = o & ~inner;
        }
      }
    // The runs of surface voxels along z (split at word seams), once per grid: the
    // boxes of the next polytopes are cut from this list.
    runs_.clear();
    for (std::size_t y = 0; y < ny; ++y)
      for (std::size_t x = 0; x < nx; ++x) {
        const std::size_t c = (y * nx + x) * W;
        for (std::size_t w = 0; w < W; ++w) {
          std::uint64_t bits = surf_bits_[c + w];
          while (bits) {
            const int start = __builtin_ctzll(bits);
            const std::uint64_t shifted = bits >> start;
            const int len = ~shifted == 0 ? 64 - start : __builtin_ctzll(~shifted);
            const int z0 = lo.z() + static_cast<int>(64 * w) + start;
            runs_.push_back(Run{lo.x() + static_cast<int>(x), lo.y() + static_cast<int>(y), z0, z0 + len});
            if (start + len >= 64) break;
            bits &= ~std::uint64_t{0} << (start + len);
          }
        }
      }
    cache_lo_ = lo;
    cache_hi_ = hi;
    cache_valid_ = true;
  }
  // The surface voxels whose grown cubes reach into the box (centre strictly within
  // h + margin of it; the others are kept margin away by the box faces), merged into
  // boxes along z: each run of consecutive surface voxels of a column is one box, the
  // union of their cubes.
  obs_c_.clear();
  obs_e_.clear();
  const Vec3 bmin = box.min - Vec3::Constant(h + m), bmax = box.max + Vec3::Constant(h + m);
  Vec3i ilo, ihi;  // voxel index range (inclusive) of the centres strictly inside
  for (int j = 0; j < 3; ++j) {
    int i0 = static_cast<int>(std::floor(bmin[j] / res - 0.5));
    while ((i0 + 0.5) * res <= bmin[j]) ++i0;
    while ((i0 - 0.5) * res > bmin[j]) --i0;
    int i1 = static_cast<int>(std::ceil(bmax[j] / res - 0.5));
    while ((i1 + 0.5) * res >= bmax[j]) --i1;
    while ((i1 + 1.5) * res < bmax[j]) ++i1;
    ilo[j] = std::max(i0, cache_lo_[j]);
    ihi[j] = std::min(i1, cache_hi_[j] - 1);
  }
  std::size_t voxels = 0;
  if ((ilo.array() <= ihi.array()).all()) {
    for (const Run& r : runs_) {
      if (r.x < ilo.x() || r.x > ihi.x() || r.y < ilo.y() || r.y > ihi.y() || r.z1 <= ilo.z() || r.z0 > ihi.z())
        continue;
      // Clipped to the box's z range: the voxels cut off are beyond it by more than the
      // margin, which its faces keep.
      const int z0 = std::max(r.z0, ilo.z()), z1 = std::min(r.z1, ihi.z() + 1);
      const double half_len = 0.5 * (z1 - z0) * res;
      obs_c_.emplace_back((r.x + 0.5) * res, (r.y + 0.5) * res, z0 * res + half_len);
      obs_e_.emplace_back(h, h, half_len);
      voxels += static_cast<std::size_t>(z1 - z0);
    }
  }
  stats_.obstacle_voxels += voxels;
  stats_.obstacle_boxes += obs_c_.size();
  return true;
}

template <class Map>
void CorridorDecomposer<Map>::fitEllipsoid(const Vec3& p0, const Vec3& p1) {
  // Liu et al. 2017, Sec. III-B (FindEllipsoid): the major semi-axis a is half the
  // segment; start from the sphere of radius a, shrink the second axis b until the
  // nearest obstacle point inside is on the boundary (turning the second axis towards
  // it), then the third axis c over the points still inside (a, b, a).
  ell_d_ = 0.5 * (p0 + p1);
  const double len = (p1 - p0).norm();
  const double a = std::max(0.5 * len, 1e-3);
  Vec3 u = len > 1e-12 ? Vec3((p1 - p0) / len) : Vec3::UnitX();
  Vec3 v = std::abs(u.z()) < 0.9 ? u.cross(Vec3::UnitZ()).normalized() : u.cross(Vec3::UnitX()).normalized();
  Vec3 w = u.cross(v);
  double b = a;
  double best_y = 0.0, best_z = 0.0;
  bool found = false;
  for (const Vec3& q : obs_q_) {
    const Vec3 r = q - ell_d_;
    const double x = r.dot(u), y = r.dot(v), z = r.dot(w);
    const double rho2 = y * y + z * z;
    if (x * x + rho2 >= a * a) continue;  // outside the sphere
    const double bb = std::sqrt(rho2 / std::max(1e-12, 1.0 - x * x / (a * a)));
    if (bb < b) {
      b = bb;
      best_y = y;
      best_z = z;
      found = true;
    }
  }
  b = std::max(b, 1e-4);
  if (found && best_y * best_y + best_z * best_z > 1e-24) {
    const Vec3 v2 = (best_y * v + best_z * w).normalized();
    v = v2;
    w = u.cross(v);
  }
  double c = a;
  for (const Vec3& q : obs_q_) {
    const Vec3 r = q - ell_d_;
    const double x = r.dot(u), y = r.dot(v), z = r.dot(w);
    const double rest = 1.0 - x * x / (a * a) - y * y / (b * b);
    if (rest <= 0.0 || z * z >= rest * a * a) continue;  // outside (a, b, a)
    c = std::min(c, std::sqrt(z * z / rest));
  }
  c = std::max(c, 1e-4);
  ell_R_.col(0) = u;
  ell_R_.col(1) = v;
  ell_R_.col(2) = w;
  ell_axes_ = Vec3(a, b, c);
}

template <class Map>
void CorridorDecomposer<Map>::resetToBox(const Aabb& box) {
  num_faces_ = 0;
  for (int j = 0; j < 3; ++j) {
    Face hiF, loF;
    hiF.n = Vec3::Unit(j);
    hiF.b = box.max[j];
    hiF.witness = box.center();
    hiF.witness[j] = box.max[j];
    loF.n = -Vec3::Unit(j);
    loF.b = -box.min[j];
    loF.witness = box.center();
    loF.witness[j] = box.min[j];
    faces_[static_cast<std::size_t>(num_faces_++)] = hiF;
    faces_[static_cast<std::size_t>(num_faces_++)] = loF;
  }
}

template <class Map>
bool CorridorDecomposer<Map>::buildInBox(const Map& map, const Vec3& p0, const Vec3& p1, const Aabb& box,
                                         Status* status, std::size_t segment) {
  *status = Status::kOk;
  seg0_ = p0;
  seg1_ = p1;
  gatherObstacles(map, box);
  if (!representativePoints(segment, status)) return true;
  const bool fits = options_.method == CorridorMethod::kFiri ? firiFaces(box, segment, status)
                                                               : liuFaces(box, segment, status);
  if (!fits) return false;
  if (*status != Status::kOk) return true;
  return pruneRedundant() <= options_.max_faces;
}

template <class Map>
bool CorridorDecomposer<Map>::representativePoints(std::size_t segment, Status* status) {
  const double m = options_.margin, eps = options_.overlap_radius;
  const Vec3 p0 = seg0_, p1 = seg1_;
  // Representative obstacle points: the box's point nearest the segment (alternating
  // projections between the two), moved towards the segment by the margin (a point
  // of the grown box).
  obs_q_.clear();
  const Vec3 ab = p1 - p0;
  const double l2 = ab.squaredNorm();
  for (std::size_t k = 0; k < obs_c_.size(); ++k) {
    const Vec3 lo = obs_c_[k] - obs_e_[k], hi = obs_c_[k] + obs_e_[k];
    Vec3 q = obs_c_[k], s = p0;
    for (int it = 0; it < 3; ++it) {
      const double t = l2 > 0.0 ? std::clamp((q - p0).dot(ab) / l2, 0.0, 1.0) : 0.0;
      s = p0 + t * ab;
      q = s.cwiseMax(lo).cwiseMin(hi);
    }
    const Vec3 dq = s - q;
    const double dist = dq.norm();
    if (dist < m + eps || !(dist > 1e-12)) {
      *status = fail(Status::kInfeasible, "CorridorDecomposer: segment " + std::to_string(segment) +
                                              " passes within margin + overlap_radius of an obstacle voxel");
      return false;
    }
    obs_q_.push_back(q + dq * (m / dist));
  }
  return true;
}

template <class Map>
bool CorridorDecomposer<Map>::liuFaces(const Aabb& box, std::size_t segment, Status* status) {
  const Vec3 p0 = seg0_, p1 = seg1_;
  fitEllipsoid(p0, p1);
  const Mat3& R = ell_R_;
  const Vec3 inv2 = ell_axes_.cwiseAbs2().cwiseInverse();
  obs_d_.resize(obs_q_.size());
  for (std::size_t k = 0; k < obs_q_.size(); ++k) {
    const Vec3 l = R.transpose() * (obs_q_[k] - ell_d_);
    obs_d_[k] = l.cwiseAbs2().dot(inv2);
  }
  const Mat3 M = R * ell_axes_.cwiseAbs2().asDiagonal() * R.transpose();
  const Mat3 Minv = R * inv2.asDiagonal() * R.transpose();
  resetToBox(box);
  return greedyFaces(ell_d_, M, Minv, false, segment, status);
}

template <class Map>
bool CorridorDecomposer<Map>::greedyFaces(const Vec3& d, const Mat3& M, const Mat3& Minv, bool metric_nearest,
                                          std::size_t segment, Status* status) {
  const double m = options_.margin, eps = options_.overlap_radius;
  const Vec3 p0 = seg0_, p1 = seg1_;
  active_.clear();
  for (std::size_t k = 0; k < obs_c_.size(); ++k) active_.push_back(static_cast<int>(k));
  // Nearest active obstacle in the ellipsoid's metric, its plane, drop what the plane
  // excludes (Liu's FindPolyhedron; FIRI's half-space step).
  std::size_t best = 0;
  for (std::size_t k = 1; k < active_.size(); ++k)
    if (obs_d_[static_cast<std::size_t>(active_[k])] < obs_d_[static_cast<std::size_t>(active_[best])]) best = k;
  while (!active_.empty()) {
    if (num_faces_ >= kMaxBuildFaces) return false;
    const std::size_t j = static_cast<std::size_t>(active_[best]);
    const Vec3& c = obs_c_[j];
    const Vec3& e = obs_e_[j];
    const Vec3 lo = c - e, hi = c + e;
    Vec3 y;
    if (metric_nearest) {
      // The box's point nearest the centre in the metric (coordinate descent on the
      // convex quadratic, from the Euclidean nearest point; any point of the box gives
      // a valid plane below, this one the least conservative).
      y = d.cwiseMax(lo).cwiseMin(hi);
      for (int sweep = 0; sweep < 6; ++sweep)
        for (int a = 0; a < 3; ++a) {
          const Vec3 r = y - d;
          y[a] = std::clamp(y[a] - Minv.row(a).dot(r) / Minv(a, a), lo[a], hi[a]);
        }
    } else {
      y = obs_q_[j];
    }
    const Vec3 g = Minv * (y - d);
    const double gn = g.norm();
    Vec3 n = gn > 1e-300 ? Vec3(g / gn) : Vec3::UnitX();
    // The plane supporting the box grown by the margin: n'c - |n|'e - m.
    double bb = n.dot(c) - n.cwiseAbs().dot(e) - m;
    Face f;
    if (!(gn > 1e-300) || !n.allFinite() || std::max(n.dot(p0), n.dot(p1)) > bb - eps) {
      // The tangent plane would cut the segment (or come within overlap_radius): the
      // plane through the closest points of the segment and the box instead (FIRI's
      // restrictive inflation keeps the seed inside the same way).
      const double t = detail::closestSegmentParamToBox(p0, p1, lo, hi);
      const Vec3 s = p0 + t * (p1 - p0);
      const Vec3 yb = s.cwiseMax(lo).cwiseMin(hi);
      const double dist = (yb - s).norm();
      n = (yb - s) / dist;
      bb = n.dot(c) - n.cwiseAbs().dot(e) - m;
      if (!(dist >= m + eps) || !(dist > 1e-12) || std::max(n.dot(p0), n.dot(p1)) > bb - eps + 1e-9) {
        *status = fail(Status::kInfeasible, "CorridorDecomposer: segment " + std::to_string(segment) +
                                                " passes within margin + overlap_radius of an obstacle voxel");
        return true;
      }
      f.witness = s + n * (bb - n.dot(s));
    } else {
      const Vec3 Mn = M * n;
      f.witness = d + Mn * ((bb - n.dot(d)) / n.dot(Mn));
    }
    f.n = n;
    f.b = bb;
    faces_[static_cast<std::size_t>(num_faces_++)] = f;
    // Drop the obstacles whose grown box lies beyond the plane, and find the nearest
    // of the others in the same pass.
    const Vec3 an = n.cwiseAbs();
    const double thr = bb + m;
    std::size_t w = 0;
    double best_d = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < active_.size(); ++k) {
      const int idx = active_[k];
      const std::size_t u = static_cast<std::size_t>(idx);
      if (u == j || n.dot(obs_c_[u]) - an.dot(obs_e_[u]) >= thr) continue;
      if (obs_d_[u] < best_d) {
        best_d = obs_d_[u];
        best = w;
      }
      active_[w++] = idx;
    }
    active_.resize(w);
  }
  return true;
}

template <class Map>
bool CorridorDecomposer<Map>::firiFaces(const Aabb& box, std::size_t segment, Status* status) {
  // Wang et al. 2022, Sec. V (FIRI): the seed ellipsoid on the segment, then passes
  // of (a) half-spaces from the current ellipsoid, kept off the segment, (b) the
  // maximum-volume ellipsoid inscribed in their polytope, while its volume grows.
  const Vec3 p0 = seg0_, p1 = seg1_;
  const Vec3 mid = 0.5 * (p0 + p1);
  const double len = (p1 - p0).norm();
  const double a = std::max(0.5 * len, 1e-3);
  // The seed: the ball with the segment as its diameter (its metric is Euclidean, so
  // the first planes face the nearest obstacles; a needle along the segment gave 3-4 %
  // smaller polytopes in the benchmark and needed more Newton steps).
  Mat3 L = a * Mat3::Identity();
  Vec3 d = mid;
  double prev_volume = 0.0;
  detail::MvieOptions mo;
  mo.max_newton = options_.mvie_max_newton;
  // 1 % in volume: the ellipsoid only steers the next pass's planes. Long steps in t
  // (measured: the fewest Newton steps for this gap).
  mo.gap_tol = 1e-2;
  mo.mu = 30.0;
  mo.t0_factor = 4.0;
  for (int pass = 0; pass < options_.firi_iterations; ++pass) {
    ++stats_.ellipsoid_passes;
    const Mat3 M = L * L.transpose();
    const Mat3 Linv = L.template triangularView<Eigen::Lower>().solve(Mat3::Identity());
    const Mat3 Minv = Linv.transpose() * Linv;
    // Ordering keys: the metric distance of each box's Euclidean nearest point.
    obs_d_.resize(obs_c_.size());
    for (std::size_t k = 0; k < obs_c_.size(); ++k) {
      const Vec3 y = d.cwiseMax(obs_c_[k] - obs_e_[k]).cwiseMin(obs_c_[k] + obs_e_[k]);
      obs_d_[k] = (Linv * (y - d)).squaredNorm();
    }
    resetToBox(box);
    if (!greedyFaces(d, M, Minv, true, segment, status)) return false;
    if (*status != Status::kOk) return true;
    if (pass + 1 == options_.firi_iterations) break;
    // (b) The inscribed ellipsoid, started from the current one scaled into the new
    // polytope (or, if its centre fell outside, moved to the segment's middle, which
    // every face keeps overlap_radius inside).
    const int nf = num_faces_;
    for (int i = 0; i < nf; ++i) {
      mvie_a_[static_cast<std::size_t>(i)] = faces_[static_cast<std::size_t>(i)].n;
      mvie_b_[static_cast<std::size_t>(i)] = faces_[static_cast<std::size_t>(i)].b;
    }
    double sc = detail::inscribedScale(mvie_a_.data(), mvie_b_.data(), nf, d, L);
    Vec3 d0 = d;
    if (!(sc > 0.0)) {
      d0 = mid;
      sc = detail::inscribedScale(mvie_a_.data(), mvie_b_.data(), nf, d0, L);
    }
    if (!(sc > 0.0)) break;  // the segment lies on a face (overlap_radius 0): keep this polytope
    detail::MvieResult res;
    if (!detail::solveMvie(mvie_a_.data(), mvie_b_.data(), nf, d0, (0.95 * sc) * L, mo, &res)) break;
    stats_.mvie_newton_steps += static_cast<std::size_t>(res.newton);
    const double vol = detail::ellipsoidVolume(res.L);
    d = res.d;
    L = res.L;
    if (pass > 0 && vol <= prev_volume * (1.0 + options_.firi_volume_tolerance)) {
      // Converged: one more half-space pass would hardly change the polytope; this
      // polytope is the one around the previous ellipsoid, still valid.
      break;
    }
    prev_volume = vol;
  }
  return true;
}

template <class Map>
int CorridorDecomposer<Map>::pruneRedundant() {
  const int n = num_faces_;
  for (int i = 0; i < n; ++i) keep_[static_cast<std::size_t>(i)] = true;
  int kept = n;
  double A[detail::kSmallLpMaxRows * detail::kSmallLpStride];
  double b[detail::kSmallLpMaxRows];
  for (int i = 0; i < n; ++i) {
    const Face& fi = faces_[static_cast<std::size_t>(i)];
    // A point on face i strictly inside every other face proves it is a facet: its
    // own witness, else the projections of the segment's ends onto its plane.
    bool witnessed = false;
    for (int w = 0; w < 3 && !witnessed; ++w) {
      const Vec3 pt = w == 0 ? fi.witness : (w == 1 ? seg0_ : seg1_) + fi.n * (fi.b - fi.n.dot(w == 1 ? seg0_ : seg1_));
      witnessed = true;
      for (int j = 0; j < n && witnessed; ++j) {
        if (j == i || !keep_[static_cast<std::size_t>(j)]) continue;
        const Face& fj = faces_[static_cast<std::size_t>(j)];
        witnessed = fj.n.dot(pt) < fj.b - 1e-9;
      }
    }
    if (witnessed) continue;
    // max n_i'x over the other faces (and n_i'x <= b_i + 1, to bound it).
    int r = 0;
    for (int j = 0; j < n; ++j) {
      if (j == i || !keep_[static_cast<std::size_t>(j)]) continue;
      const Face& fj = faces_[static_cast<std::size_t>(j)];
      for (int q = 0; q < 3; ++q) A[r * 4 + q] = fj.n[q];
      b[r++] = fj.b;
    }
    for (int q = 0; q < 3; ++q) A[r * 4 + q] = fi.n[q];
    b[r++] = fi.b + 1.0;
    double x[4];
    const double c[3] = {fi.n.x(), fi.n.y(), fi.n.z()};
    ++stats_.lp_solves;
    const detail::SmallLpStatus st = detail::maximizeSmallLp(3, c, A, b, r, 1e4, x);
    // (An infeasible LP cannot happen - the segment is inside every face - so the face
    // is kept then.)
    if (st == detail::SmallLpStatus::kOptimal && fi.n.dot(Vec3(x[0], x[1], x[2])) <= fi.b + 1e-9) {
      keep_[static_cast<std::size_t>(i)] = false;
      --kept;
    }
  }
  return kept;
}

}  // namespace kinojgm
