#include "kinojgm/map/voxel_map_params.hpp"

#include "kinojgm/map/ray_walk.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace kinojgm {

namespace {
Check bad(const std::string& msg) { return Error(Status::kInvalidArgument, "VoxelMapParams: " + msg); }

bool openUnit(double p) { return std::isfinite(p) && p > 0.0 && p < 1.0; }

// Squared distance, in voxels^2, between two closed unit boxes offset by d.
long gap2(int dx, int dy, int dz) {
  const long gx = std::max(std::abs(dx) - 1, 0), gy = std::max(std::abs(dy) - 1, 0), gz = std::max(std::abs(dz) - 1, 0);
  return gx * gx + gy * gy + gz * gz;
}

constexpr double kMaxInflationVoxels = 20.0;
constexpr double kMaxCells = 134217728.0;        // 2^27
constexpr double kMaxIndex = 536870912.0;        // 2^29
}  // namespace

Vec3i VoxelMapParams::windowCells() const {
  Vec3i n;
  for (int i = 0; i < 3; ++i) {
    const double c = std::round(window_size[i] / resolution);
    n[i] = c >= 1.0 && c < kMaxCells ? static_cast<int>(c) : 1;
  }
  return n;
}

Check VoxelMapParams::validate() const {
  if (!std::isfinite(resolution) || resolution <= 0.0) return bad("resolution must be finite and > 0");
  if (!window_size.allFinite() || (window_size.array() <= 0.0).any()) return bad("window_size must be finite and > 0");
  const Vec3 cells = (window_size / resolution).array().round().max(1.0);
  if (cells.prod() > kMaxCells) return bad("the window holds more than 2^27 voxels; raise resolution or shrink window_size");
  if (!std::isfinite(z_min) || std::abs(z_min / resolution) + cells.z() > kMaxIndex)
    return bad("z_min must be finite and within 2^29 voxels of 0");
  if (cells.x() > kMaxIndex || cells.y() > kMaxIndex) return bad("window_size is too large for the voxel index range");
  if (!std::isfinite(inflation) || inflation < 0.0) return bad("inflation must be finite and >= 0");
  if (inflation > kMaxInflationVoxels * resolution) return bad("inflation must be at most 20 voxels");
  if (stencil != InflationStencil::kVoxelGap && stencil != InflationStencil::kCentreDistance)
    return bad("stencil must be kVoxelGap or kCentreDistance");
  if (!openUnit(prob_hit) || prob_hit <= 0.5) return bad("prob_hit must be in (0.5, 1)");
  if (!openUnit(prob_miss) || prob_miss >= 0.5) return bad("prob_miss must be in (0, 0.5)");
  if (!openUnit(occupancy_threshold)) return bad("occupancy_threshold must be in (0, 1)");
  if (!openUnit(clamp_min) || clamp_min >= occupancy_threshold)
    return bad("clamp_min must be in (0, occupancy_threshold)");
  if (!openUnit(clamp_max) || clamp_max <= occupancy_threshold)
    return bad("clamp_max must be in (occupancy_threshold, 1)");
  if (std::isnan(max_range) || max_range <= 0.0) return bad("max_range must be > 0 (+infinity for no limit)");
  if (!std::isfinite(distance_max) || distance_max <= 0.0) return bad("distance_max must be finite and > 0");
  if (ray_kernel != RayKernel::kAuto && ray_kernel != RayKernel::kScalar && ray_kernel != RayKernel::kAvx2 &&
      ray_kernel != RayKernel::kAvx512)
    return bad("ray_kernel must be kAuto, kScalar, kAvx2 or kAvx512");
  if (ray_kernel == RayKernel::kAvx2 && !detail::cpuHasAvx2())
    return bad("ray_kernel kAvx2 needs a CPU with AVX2 (and an x86-64 GCC/Clang build)");
  if (ray_kernel == RayKernel::kAvx512 && !detail::cpuHasAvx512())
    return bad("ray_kernel kAvx512 needs a CPU with AVX-512F (and an x86-64 GCC/Clang build)");
  if (insert_threads < 1 || insert_threads > 64) return bad("insert_threads must be in 1..64");
  return ok();
}

namespace detail {

bool inStencil(InflationStencil rule, double r, int dx, int dy, int dz) {
  if (dx == 0 && dy == 0 && dz == 0) return true;
  const double r2 = r * r;
  if (rule == InflationStencil::kVoxelGap) {
    // Strict, with a tolerance that drops exact ties: gap == r is outside, which is
    // what the guarantee clearance >= inflation needs.
    return static_cast<double>(gap2(dx, dy, dz)) < r2 - 1e-9 * std::max(1.0, r2);
  }
  const long d2 = static_cast<long>(dx) * dx + static_cast<long>(dy) * dy + static_cast<long>(dz) * dz;
  return static_cast<double>(d2) <= r2 + 1e-9 * std::max(1.0, r2);
}

InflationStencilTable makeInflationStencil(const VoxelMapParams& params) {
  InflationStencilTable t;
  const double r = params.inflation / params.resolution;
  // Both rules keep every offset within ceil(r) + 1 voxels of 0 on each axis.
  const int bound = static_cast<int>(std::ceil(r)) + 1;
  for (int dz = -bound; dz <= bound; ++dz) {
    for (int dy = -bound; dy <= bound; ++dy) {
      int w = -1;
      for (int dx = 0; dx <= bound; ++dx) {
        if (inStencil(params.stencil, r, dx, dy, dz)) w = dx;
      }
      if (w < 0) continue;
      t.rows.push_back({dy, dz, w});
      t.size += static_cast<std::size_t>(2 * w + 1);
      t.extent.x() = std::max(t.extent.x(), w);
      t.extent.y() = std::max(t.extent.y(), std::abs(dy));
      t.extent.z() = std::max(t.extent.z(), std::abs(dz));
    }
  }
  // The smallest box-to-box gap over the offsets outside S. The gap grows with every
  // |d_i|, so the minimum sits within one voxel of the stencil's bounding box.
  long best = std::numeric_limits<long>::max();
  const Vec3i e = t.extent + Vec3i::Ones();
  for (int dz = -e.z(); dz <= e.z(); ++dz)
    for (int dy = -e.y(); dy <= e.y(); ++dy)
      for (int dx = -e.x(); dx <= e.x(); ++dx)
        if (!inStencil(params.stencil, r, dx, dy, dz)) best = std::min(best, gap2(dx, dy, dz));
  t.clearance = params.resolution * std::sqrt(static_cast<double>(best));
  return t;
}

}  // namespace detail
}  // namespace kinojgm
