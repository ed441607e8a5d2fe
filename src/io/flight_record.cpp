#include "kinojgm/io/flight_record.hpp"

#include <cmath>
#include <string>

namespace kinojgm {

void FlightRecord::setWorld(const ObstacleWorld& world) {
  bounds = world.bounds();
  floor_z = bounds.min.z();
  cylinders = world.cylinders();
  boxes = world.boxes();
}

namespace {

bool finite(const Vec3& v) { return v.allFinite(); }

Check bad(const std::string& what) { return Error(Status::kInvalidArgument, what); }

Check checkRoute(const PointCloud& route, const std::string& where) {
  for (std::size_t i = 0; i < route.size(); ++i)
    if (!finite(route[i])) return bad(where + "[" + std::to_string(i) + "] is not finite");
  return ok();
}

}  // namespace

Check FlightRecord::validate() const {
  if (!bounds.valid()) return bad("bounds: not finite or max < min");
  if (!std::isfinite(floor_z)) return bad("floor_z is not finite");
  if (!finite(start)) return bad("start is not finite");
  if (!finite(goal)) return bad("goal is not finite");
  if (!(std::isfinite(map_resolution) && map_resolution > 0.0)) return bad("map_resolution must be finite and > 0");
  for (std::size_t i = 0; i < cylinders.size(); ++i) {
    const Cylinder& c = cylinders[i];
    const std::string w = "cylinders[" + std::to_string(i) + "]";
    if (!c.center_xy.allFinite() || !std::isfinite(c.radius) || !std::isfinite(c.z_min) || !std::isfinite(c.z_max))
      return bad(w + " is not finite");
    if (!(c.radius > 0.0)) return bad(w + ": radius must be > 0");
    if (!(c.z_max > c.z_min)) return bad(w + ": z_max must be > z_min");
  }
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const Aabb a{boxes[i].min, boxes[i].max};
    if (!a.valid()) return bad("boxes[" + std::to_string(i) + "]: not finite or max < min");
  }
  double last = -INFINITY;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const FlightSample& s = samples[i];
    const std::string w = "samples[" + std::to_string(i) + "]";
    if (!std::isfinite(s.t)) return bad(w + ".t is not finite");
    if (s.t < last) return bad(w + ".t decreases");
    last = s.t;
    if (!finite(s.p) || !finite(s.v) || !s.q.coeffs().allFinite() || !finite(s.p_ref) ||
        !std::isfinite(s.tracking_error) || !finite(s.e_f_true) || !finite(s.e_f_est))
      return bad(w + " has a non-finite value");
    for (const StageTime& st : s.compute)
      if (!std::isfinite(st.seconds)) return bad(w + ".compute '" + st.name + "' is not finite");
  }
  last = -INFINITY;
  for (std::size_t i = 0; i < replans.size(); ++i) {
    const FlightReplan& r = replans[i];
    const std::string w = "replans[" + std::to_string(i) + "]";
    if (!std::isfinite(r.t)) return bad(w + ".t is not finite");
    if (r.t < last) return bad(w + ".t decreases");
    last = r.t;
    if (Check c = checkRoute(r.global_route, w + ".global_route"); !c) return c;
    if (Check c = checkRoute(r.whole_route, w + ".whole_route"); !c) return c;
    if (Check c = checkRoute(r.committed_route, w + ".committed_route"); !c) return c;
    if (Check c = checkRoute(r.safe_route, w + ".safe_route"); !c) return c;
    for (std::size_t k = 0; k < r.corridor.size(); ++k) {
      const Polytope& poly = r.corridor[k];
      const std::string wk = w + ".corridor[" + std::to_string(k) + "]";
      if (poly.A.rows() != poly.b.size()) return bad(wk + ": A has " + std::to_string(poly.A.rows()) +
                                                     " rows but b has " + std::to_string(poly.b.size()));
      if (!poly.A.allFinite() || !poly.b.allFinite()) return bad(wk + " is not finite");
    }
  }
  last = -INFINITY;
  for (std::size_t i = 0; i < maps.size(); ++i) {
    const std::string w = "maps[" + std::to_string(i) + "]";
    if (!std::isfinite(maps[i].t)) return bad(w + ".t is not finite");
    if (maps[i].t < last) return bad(w + ".t decreases");
    last = maps[i].t;
    if (Check c = checkRoute(maps[i].occupied, w + ".occupied"); !c) return c;
  }
  return ok();
}

}  // namespace kinojgm
