#include "kinojgm/world/forest.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "kinojgm/core/random.hpp"

namespace kinojgm {

namespace {
Check bad(const std::string& msg) { return Error(Status::kInvalidArgument, "ForestParams: " + msg); }
}  // namespace

Check ForestParams::validate() const {
  if (!size.allFinite() || (size.array() <= 0.0).any()) return bad("size must be finite and > 0");
  if (num_obstacles < 0) return bad("num_obstacles must be >= 0");
  if (!std::isfinite(radius_min) || !std::isfinite(radius_max) || radius_min <= 0.0 || radius_max < radius_min)
    return bad("radii need 0 < radius_min <= radius_max");
  if (!full_height && (!std::isfinite(height_min) || !std::isfinite(height_max) || height_min <= 0.0 ||
                       height_max < height_min || height_max > size.z()))
    return bad("heights need 0 < height_min <= height_max <= size.z");
  if (!std::isfinite(min_gap) || min_gap < 0.0) return bad("min_gap must be finite and >= 0");
  if (!std::isfinite(clear_radius) || clear_radius < 0.0) return bad("clear_radius must be finite and >= 0");
  for (const Vec3& z : clear_zones)
    if (!z.allFinite()) return bad("clear zones must be finite");
  if (max_attempts_per_obstacle < 1) return bad("max_attempts_per_obstacle must be >= 1");
  return ok();
}

Aabb ForestParams::bounds() const {
  return Aabb{Vec3(-0.5 * size.x(), -0.5 * size.y(), 0.0), Vec3(0.5 * size.x(), 0.5 * size.y(), size.z())};
}

Result<ObstacleWorld> makeRandomForest(const ForestParams& params) {
  if (Check c = params.validate(); !c) return Error(c.status(), c.message());
  const Aabb bounds = params.bounds();
  ObstacleWorld world(bounds);
  if (params.floor) {
    const Box ground{Vec3(bounds.min.x(), bounds.min.y(), bounds.min.z() - 1.0),
                     Vec3(bounds.max.x(), bounds.max.y(), bounds.min.z())};
    if (Check c = world.addBox(ground); !c) return Error(c.status(), c.message());
  }
  Rng rng(params.seed);
  std::vector<Cylinder> placed;
  placed.reserve(static_cast<std::size_t>(params.num_obstacles));
  for (int k = 0; k < params.num_obstacles; ++k) {
    bool done = false;
    for (int attempt = 0; attempt < params.max_attempts_per_obstacle && !done; ++attempt) {
      Cylinder c;
      // Fixed draw order: x, y, radius, (height).
      c.center_xy.x() = rng.uniform(bounds.min.x(), bounds.max.x());
      c.center_xy.y() = rng.uniform(bounds.min.y(), bounds.max.y());
      c.radius = rng.uniform(params.radius_min, params.radius_max);
      c.z_min = bounds.min.z();
      c.z_max = params.full_height ? bounds.max.z() : rng.uniform(params.height_min, params.height_max);
      bool okay = true;
      for (const Vec3& zone : params.clear_zones) {
        if ((zone.head<2>() - c.center_xy).norm() - c.radius < params.clear_radius) {
          okay = false;
          break;
        }
      }
      if (okay && params.min_gap > 0.0) {
        for (const Cylinder& o : placed) {
          if ((o.center_xy - c.center_xy).norm() - o.radius - c.radius < params.min_gap) {
            okay = false;
            break;
          }
        }
      }
      if (!okay) continue;
      if (Check chk = world.addCylinder(c); !chk) return Error(chk.status(), chk.message());
      placed.push_back(c);
      done = true;
    }
    if (!done)
      return Error(Status::kInfeasible, "makeRandomForest: could not place cylinder " + std::to_string(k + 1) +
                                            " of " + std::to_string(params.num_obstacles) +
                                            " within max_attempts_per_obstacle; the forest is too crowded");
  }
  return world;
}

WorldStats computeStats(const ObstacleWorld& world) {
  WorldStats s;
  s.cylinders = world.cylinders().size();
  s.boxes = world.boxes().size();
  if (!world.cylinders().empty()) {
    s.radius_min = world.cylinders().front().radius;
    s.radius_max = s.radius_min;
    for (const Cylinder& c : world.cylinders()) {
      s.radius_min = std::min(s.radius_min, c.radius);
      s.radius_max = std::max(s.radius_max, c.radius);
    }
  }
  const Aabb& b = world.bounds();
  // 5 cm samples, at most kMaxSamples per axis (a coarser step on huge maps); the
  // count is clamped as a double because casting an out-of-range one is undefined.
  constexpr double kStep = 0.05;
  constexpr double kMaxSamples = 4096.0;
  const double cx = std::clamp(std::floor(b.size().x() / kStep), 1.0, kMaxSamples);
  const double cy = std::clamp(std::floor(b.size().y() / kStep), 1.0, kMaxSamples);
  const int nx = static_cast<int>(cx);
  const int ny = static_cast<int>(cy);
  const double step_x = cx < kMaxSamples ? kStep : b.size().x() / cx;
  const double step_y = cy < kMaxSamples ? kStep : b.size().y() / cy;
  const double z_mid = b.center().z();
  std::size_t covered = 0;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const Vec3 q(b.min.x() + (i + 0.5) * step_x, b.min.y() + (j + 0.5) * step_y, z_mid);
      if (world.distance(q, 1e-9) <= 0.0) ++covered;
    }
  }
  s.footprint_fraction = static_cast<double>(covered) / (static_cast<double>(nx) * ny);
  return s;
}

}  // namespace kinojgm
