#include "kinojgm/world/obstacle_world.hpp"

#include <algorithm>
#include <cmath>
#include <fcl/broadphase/broadphase_dynamic_AABB_tree.h>
#include <fcl/broadphase/default_broadphase_callbacks.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/collision_object.h>
#include <stdexcept>
#include <string>

namespace kinojgm {

namespace detail {
/// FCL objects mirroring the primitives, owned here so FCL stays out of the header.
struct FclScene {
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> objects;
  fcl::DynamicAABBTreeCollisionManagerd manager;
};
}  // namespace detail

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::unique_ptr<fcl::CollisionObjectd> makeFclCylinder(const Cylinder& c) {
  auto geom = std::make_shared<fcl::Cylinderd>(c.radius, c.z_max - c.z_min);
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.translation() = Vec3(c.center_xy.x(), c.center_xy.y(), 0.5 * (c.z_min + c.z_max));
  auto obj = std::make_unique<fcl::CollisionObjectd>(geom, tf);
  obj->computeAABB();
  return obj;
}

std::unique_ptr<fcl::CollisionObjectd> makeFclBox(const Box& b) {
  const Vec3 size = b.max - b.min;
  auto geom = std::make_shared<fcl::Boxd>(size.x(), size.y(), size.z());
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.translation() = 0.5 * (b.min + b.max);
  auto obj = std::make_unique<fcl::CollisionObjectd>(geom, tf);
  obj->computeAABB();
  return obj;
}

double cylinderSignedDistance(const Cylinder& c, const Vec3& p) {
  const double dr = (p.head<2>() - c.center_xy).norm() - c.radius;
  const double dz = std::max(c.z_min - p.z(), p.z() - c.z_max);
  const double outside = std::hypot(std::max(dr, 0.0), std::max(dz, 0.0));
  const double inside = std::min(std::max(dr, dz), 0.0);
  return outside + inside;
}

double boxSignedDistance(const Box& b, const Vec3& p) {
  const Vec3 q = (b.min - p).cwiseMax(p - b.max);
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

/// First t in [0, max_t] where o + t d (d unit) meets the cylinder; kInf if none.
double rayCylinder(const Cylinder& c, const Vec3& o, const Vec3& d, double max_t) {
  if (cylinderSignedDistance(c, o) <= 0.0) return 0.0;
  double best = kInf;
  const double ox = o.x() - c.center_xy.x();
  const double oy = o.y() - c.center_xy.y();
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a > 1e-18) {
    const double b = 2.0 * (ox * d.x() + oy * d.y());
    const double cc = ox * ox + oy * oy - c.radius * c.radius;
    const double disc = b * b - 4.0 * a * cc;
    if (disc >= 0.0) {
      const double t = (-b - std::sqrt(disc)) / (2.0 * a);
      if (t >= 0.0) {
        const double z = o.z() + t * d.z();
        if (z >= c.z_min && z <= c.z_max) best = t;
      }
    }
  }
  if (std::abs(d.z()) > 1e-18) {
    for (const double zc : {c.z_min, c.z_max}) {
      const double t = (zc - o.z()) / d.z();
      if (t < 0.0 || t >= best) continue;
      const double x = ox + t * d.x();
      const double y = oy + t * d.y();
      if (x * x + y * y <= c.radius * c.radius) best = t;
    }
  }
  return best <= max_t ? best : kInf;
}

/// Slab test; kInf if the ray misses within [0, max_t].
double rayBox(const Box& b, const Vec3& o, const Vec3& d, double max_t) {
  double t_enter = 0.0;
  double t_exit = max_t;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d(a)) < 1e-18) {
      if (o(a) < b.min(a) || o(a) > b.max(a)) return kInf;
      continue;
    }
    double t0 = (b.min(a) - o(a)) / d(a);
    double t1 = (b.max(a) - o(a)) / d(a);
    if (t0 > t1) std::swap(t0, t1);
    t_enter = std::max(t_enter, t0);
    t_exit = std::min(t_exit, t1);
    if (t_enter > t_exit) return kInf;
  }
  return t_enter;
}

Check checkCylinder(const Cylinder& c) {
  if (!c.center_xy.allFinite() || !std::isfinite(c.radius) || !std::isfinite(c.z_min) ||
      !std::isfinite(c.z_max))
    return Error(Status::kInvalidArgument, "cylinder has a non-finite field");
  if (c.radius <= 0.0) return Error(Status::kInvalidArgument, "cylinder radius must be > 0");
  if (c.z_max <= c.z_min) return Error(Status::kInvalidArgument, "cylinder needs z_max > z_min");
  return ok();
}

}  // namespace

ObstacleWorld::ObstacleWorld(const Aabb& bounds, double bin_size)
    : bounds_(bounds), fcl_(std::make_unique<detail::FclScene>()) {
  if (!bounds.valid() || (bounds.size().array() <= 0.0).any())
    throw std::invalid_argument("ObstacleWorld: bounds must be finite with positive extent");
  if (!(bin_size > 0.0) || !std::isfinite(bin_size))
    throw std::invalid_argument("ObstacleWorld: bin_size must be finite and > 0");
  // Counted in floating point first: the cast of an out-of-range double is undefined.
  const double nx = std::max(1.0, std::ceil(bounds.size().x() / bin_size));
  const double ny = std::max(1.0, std::ceil(bounds.size().y() / bin_size));
  if (!(nx * ny <= static_cast<double>(kMaxBins)))
    throw std::invalid_argument("ObstacleWorld: bounds of " + std::to_string(bounds.size().x()) + " x " +
                                std::to_string(bounds.size().y()) + " m with bin_size " + std::to_string(bin_size) +
                                " m need more than ObstacleWorld::kMaxBins = " + std::to_string(kMaxBins) +
                                " bins; use a larger bin_size");
  bins_.size = bin_size;
  bins_.origin = bounds.min.head<2>();
  bins_.nx = static_cast<int>(nx);
  bins_.ny = static_cast<int>(ny);
  bins_.cells.assign(static_cast<std::size_t>(bins_.nx) * bins_.ny, {});
}

ObstacleWorld::ObstacleWorld(const ObstacleWorld& other)
    : bounds_(other.bounds_),
      cylinders_(other.cylinders_),
      boxes_(other.boxes_),
      primitives_(other.primitives_),
      bins_(other.bins_),
      fcl_(std::make_unique<detail::FclScene>()) {
  rebuildFcl();
}

ObstacleWorld& ObstacleWorld::operator=(const ObstacleWorld& other) {
  if (this != &other) {
    ObstacleWorld copy(other);
    *this = std::move(copy);
  }
  return *this;
}

ObstacleWorld::ObstacleWorld(ObstacleWorld&& other) noexcept = default;
ObstacleWorld& ObstacleWorld::operator=(ObstacleWorld&& other) noexcept = default;
ObstacleWorld::~ObstacleWorld() = default;

void ObstacleWorld::rebuildFcl() {
  fcl_->manager.clear();
  fcl_->objects.clear();
  for (const Primitive& prim : primitives_) {
    fcl_->objects.push_back(prim.is_box ? makeFclBox(boxes_[prim.index]) : makeFclCylinder(cylinders_[prim.index]));
  }
  std::vector<fcl::CollisionObjectd*> raw;
  raw.reserve(fcl_->objects.size());
  for (auto& o : fcl_->objects) raw.push_back(o.get());
  fcl_->manager.registerObjects(raw);
  fcl_->manager.setup();
}

void ObstacleWorld::binRange(double xmin, double ymin, double xmax, double ymax, int* i0, int* j0, int* i1,
                             int* j1) const {
  auto clampIndex = [](double v, int n) {
    if (!(v > 0.0)) return 0;  // also maps NaN to 0
    if (v >= n - 1) return n - 1;
    return static_cast<int>(v);
  };
  *i0 = clampIndex(std::floor((xmin - bins_.origin.x()) / bins_.size), bins_.nx);
  *i1 = clampIndex(std::floor((xmax - bins_.origin.x()) / bins_.size), bins_.nx);
  *j0 = clampIndex(std::floor((ymin - bins_.origin.y()) / bins_.size), bins_.ny);
  *j1 = clampIndex(std::floor((ymax - bins_.origin.y()) / bins_.size), bins_.ny);
}

Check ObstacleWorld::ensureBinsCover(double xmin, double ymin, double xmax, double ymax) {
  const double gx1 = bins_.origin.x() + bins_.nx * bins_.size;
  const double gy1 = bins_.origin.y() + bins_.ny * bins_.size;
  if (xmin >= bins_.origin.x() && ymin >= bins_.origin.y() && xmax <= gx1 && ymax <= gy1) return ok();
  // Grow the grid (whole bins, one spare on each side) so that every obstacle lies
  // inside it: a ray or a query outside the grid then provably misses everything.
  const double s = bins_.size;
  const double nx0 = std::floor((std::min(xmin, bins_.origin.x()) - bins_.origin.x()) / s) - 1.0;
  const double ny0 = std::floor((std::min(ymin, bins_.origin.y()) - bins_.origin.y()) / s) - 1.0;
  const double nx1 = std::ceil((std::max(xmax, gx1) - bins_.origin.x()) / s) + 1.0;
  const double ny1 = std::ceil((std::max(ymax, gy1) - bins_.origin.y()) / s) + 1.0;
  if (!((nx1 - nx0) * (ny1 - ny0) <= static_cast<double>(kMaxBins)))
    return Error(Status::kOutOfBounds, "the obstacle's footprint reaches so far beyond the bounds that the bin grid "
                                       "would need more than ObstacleWorld::kMaxBins = " +
                                           std::to_string(kMaxBins) + " bins");
  bins_.origin += Vec2(nx0 * s, ny0 * s);
  bins_.nx = static_cast<int>(nx1 - nx0);
  bins_.ny = static_cast<int>(ny1 - ny0);
  bins_.cells.assign(static_cast<std::size_t>(bins_.nx) * bins_.ny, {});
  for (std::uint32_t id = 0; id < primitives_.size(); ++id) {
    const Primitive& prim = primitives_[id];
    if (prim.is_box) {
      const Box& b = boxes_[prim.index];
      insertIntoBins(id, b.min.x(), b.min.y(), b.max.x(), b.max.y());
    } else {
      const Cylinder& c = cylinders_[prim.index];
      insertIntoBins(id, c.center_xy.x() - c.radius, c.center_xy.y() - c.radius, c.center_xy.x() + c.radius,
                     c.center_xy.y() + c.radius);
    }
  }
  return ok();
}

void ObstacleWorld::insertIntoBins(std::uint32_t id, double xmin, double ymin, double xmax, double ymax) {
  int i0, j0, i1, j1;
  binRange(xmin, ymin, xmax, ymax, &i0, &j0, &i1, &j1);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) bins_.cells[static_cast<std::size_t>(j) * bins_.nx + i].push_back(id);
}

Check ObstacleWorld::addCylinder(const Cylinder& c) {
  if (Check chk = checkCylinder(c); !chk) return chk;
  const double xmin = c.center_xy.x() - c.radius, xmax = c.center_xy.x() + c.radius;
  const double ymin = c.center_xy.y() - c.radius, ymax = c.center_xy.y() + c.radius;
  if (xmax < bounds_.min.x() || xmin > bounds_.max.x() || ymax < bounds_.min.y() || ymin > bounds_.max.y())
    return Error(Status::kOutOfBounds, "cylinder footprint does not overlap the world bounds");
  if (Check chk = ensureBinsCover(xmin, ymin, xmax, ymax); !chk) return Error(chk.status(), "cylinder: " + chk.message());
  const auto id = static_cast<std::uint32_t>(primitives_.size());
  cylinders_.push_back(c);
  primitives_.push_back({false, static_cast<std::uint32_t>(cylinders_.size() - 1)});
  insertIntoBins(id, xmin, ymin, xmax, ymax);
  fcl_->objects.push_back(makeFclCylinder(c));
  fcl_->manager.registerObject(fcl_->objects.back().get());
  return ok();
}

Check ObstacleWorld::addBox(const Box& b) {
  if (!b.min.allFinite() || !b.max.allFinite())
    return Error(Status::kInvalidArgument, "box has a non-finite corner");
  if ((b.max.array() <= b.min.array()).any())
    return Error(Status::kInvalidArgument, "box needs max > min on every axis");
  if (b.max.x() < bounds_.min.x() || b.min.x() > bounds_.max.x() || b.max.y() < bounds_.min.y() ||
      b.min.y() > bounds_.max.y())
    return Error(Status::kOutOfBounds, "box footprint does not overlap the world bounds");
  if (Check chk = ensureBinsCover(b.min.x(), b.min.y(), b.max.x(), b.max.y()); !chk)
    return Error(chk.status(), "box: " + chk.message());
  const auto id = static_cast<std::uint32_t>(primitives_.size());
  boxes_.push_back(b);
  primitives_.push_back({true, static_cast<std::uint32_t>(boxes_.size() - 1)});
  insertIntoBins(id, b.min.x(), b.min.y(), b.max.x(), b.max.y());
  fcl_->objects.push_back(makeFclBox(b));
  fcl_->manager.registerObject(fcl_->objects.back().get());
  return ok();
}

double ObstacleWorld::signedDistanceTo(std::uint32_t id, const Vec3& p) const {
  const Primitive& prim = primitives_[id];
  return prim.is_box ? boxSignedDistance(boxes_[prim.index], p) : cylinderSignedDistance(cylinders_[prim.index], p);
}

double ObstacleWorld::rayHit(std::uint32_t id, const Vec3& o, const Vec3& d, double max_t) const {
  const Primitive& prim = primitives_[id];
  return prim.is_box ? rayBox(boxes_[prim.index], o, d, max_t) : rayCylinder(cylinders_[prim.index], o, d, max_t);
}

bool ObstacleWorld::collides(const Vec3& p, double radius) const {
  if (!p.allFinite() || !std::isfinite(radius)) return true;
  if (primitives_.empty()) return false;
  auto geom = std::make_shared<fcl::Sphered>(std::max(radius, 1e-12));
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.translation() = p;
  fcl::CollisionObjectd query(geom, tf);
  query.computeAABB();
  fcl::DefaultCollisionData<double> data;
  fcl_->manager.collide(&query, &data, fcl::DefaultCollisionFunction<double>);
  return data.result.isCollision();
}

bool ObstacleWorld::collidesAnalytic(const Vec3& p, double radius) const {
  if (!p.allFinite() || !std::isfinite(radius)) return true;
  return distance(p, std::max(radius, 0.0) + 1e-9) <= radius;
}

double ObstacleWorld::distance(const Vec3& p) const {
  if (!p.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  double best = kInf;
  for (std::uint32_t id = 0; id < primitives_.size(); ++id) best = std::min(best, signedDistanceTo(id, p));
  return best;
}

double ObstacleWorld::distance(const Vec3& p, double max_distance) const {
  if (!p.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  if (!(max_distance < kInf)) return distance(p);
  const double r = std::max(max_distance, 0.0);
  double best = max_distance;
  int i0, j0, i1, j1;
  binRange(p.x() - r, p.y() - r, p.x() + r, p.y() + r, &i0, &j0, &i1, &j1);
  const double gx1 = bins_.origin.x() + bins_.nx * bins_.size;
  const double gy1 = bins_.origin.y() + bins_.ny * bins_.size;
  // The query square misses the grid entirely: every obstacle is farther than r.
  if (p.x() + r < bins_.origin.x() || p.x() - r > gx1 || p.y() + r < bins_.origin.y() || p.y() - r > gy1)
    return best;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i)
      for (const std::uint32_t id : bins_.cells[static_cast<std::size_t>(j) * bins_.nx + i])
        best = std::min(best, signedDistanceTo(id, p));
  return best;
}

double ObstacleWorld::distanceFcl(const Vec3& p) const {
  if (!p.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  if (primitives_.empty()) return kInf;
  constexpr double kProbe = 1e-9;
  auto geom = std::make_shared<fcl::Sphered>(kProbe);
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.translation() = p;
  fcl::CollisionObjectd query(geom, tf);
  query.computeAABB();
  fcl::DefaultDistanceData<double> data;
  fcl_->manager.distance(&query, &data, fcl::DefaultDistanceFunction<double>);
  return std::max(0.0, data.result.min_distance + kProbe);
}

bool ObstacleWorld::segmentCollides(const Vec3& p0, const Vec3& p1, double radius) const {
  if (!p0.allFinite() || !p1.allFinite() || !std::isfinite(radius)) return true;
  const double r = std::max(radius, 0.0);
  const Vec3 delta = p1 - p0;
  const double length = delta.norm();
  const double min_step = std::max(kSegmentMinStepFraction * r, 1e-3);
  // Look ahead only as far as the next step can reach; beyond that the distance is
  // not needed, and capping it keeps the query local in the bin grid.
  const double cap = r + std::max(length, min_step);
  double s = 0.0;
  // Every iteration advances by at least min_step, so this terminates within
  // length / min_step + 2 iterations.
  while (true) {
    const Vec3 p = length > 0.0 ? Vec3(p0 + (s / length) * delta) : p0;
    const double d = distance(p, cap);
    if (d <= r) return true;
    if (s >= length) return false;
    s = std::min(length, s + std::max(d - r, min_step));
  }
}

double ObstacleWorld::raycastBruteForce(const Vec3& origin, const Vec3& dir, double max_range) const {
  const double n = dir.norm();
  if (!origin.allFinite() || !dir.allFinite() || !(n > 0.0) || !(max_range >= 0.0)) return kInf;
  const Vec3 d = dir / n;
  double best = kInf;
  for (std::uint32_t id = 0; id < primitives_.size(); ++id) best = std::min(best, rayHit(id, origin, d, max_range));
  return best;
}

double ObstacleWorld::raycast(const Vec3& origin, const Vec3& dir, double max_range) const {
  const double n = dir.norm();
  if (!origin.allFinite() || !dir.allFinite() || !(n > 0.0) || !(max_range >= 0.0)) return kInf;
  if (primitives_.empty()) return kInf;
  const Vec3 d = dir / n;
  const double max_t = std::isfinite(max_range) ? max_range : 1e12;

  // Clip the ray to the grid rectangle; every obstacle lies inside the grid.
  const double s = bins_.size;
  const Vec2 lo = bins_.origin;
  const Vec2 hi = lo + Vec2(bins_.nx * s, bins_.ny * s);
  double t0 = 0.0, t1 = max_t;
  for (int a = 0; a < 2; ++a) {
    if (std::abs(d(a)) < 1e-15) {
      if (origin(a) < lo(a) || origin(a) > hi(a)) return kInf;
      continue;
    }
    double ta = (lo(a) - origin(a)) / d(a);
    double tb = (hi(a) - origin(a)) / d(a);
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1) return kInf;

  // 2-D DDA (Amanatides & Woo) over the bins from t0.
  const Vec2 start = origin.head<2>() + t0 * d.head<2>();
  int idx[2];
  int step[2];
  double t_max[2];
  double t_delta[2];
  const int n_cells[2] = {bins_.nx, bins_.ny};
  for (int a = 0; a < 2; ++a) {
    idx[a] = static_cast<int>(std::clamp(std::floor((start(a) - lo(a)) / s), 0.0, n_cells[a] - 1.0));
    if (d(a) > 1e-15) {
      step[a] = 1;
      t_max[a] = (lo(a) + (idx[a] + 1) * s - origin(a)) / d(a);
      t_delta[a] = s / d(a);
    } else if (d(a) < -1e-15) {
      step[a] = -1;
      t_max[a] = (lo(a) + idx[a] * s - origin(a)) / d(a);
      t_delta[a] = -s / d(a);
    } else {
      step[a] = 0;
      t_max[a] = kInf;
      t_delta[a] = kInf;
    }
  }
  double best = kInf;
  const int max_iter = bins_.nx + bins_.ny + 4;
  for (int iter = 0; iter < max_iter; ++iter) {
    for (const std::uint32_t id : bins_.cells[static_cast<std::size_t>(idx[1]) * bins_.nx + idx[0]])
      best = std::min(best, rayHit(id, origin, d, max_t));
    const int a = t_max[0] < t_max[1] ? 0 : 1;
    const double t_exit = t_max[a];
    if (best <= t_exit || t_exit > t1) break;
    idx[a] += step[a];
    if (idx[a] < 0 || idx[a] >= n_cells[a]) break;
    t_max[a] += t_delta[a];
  }
  return best <= max_t ? best : kInf;
}

}  // namespace kinojgm
