// Writes the FLIGHT.json of a short kinematic flight through a random forest, for the
// viewer's browser test and for measuring page sizes:
//
//   make_flight OUT.json [--long]
//
// The world, the route and the map are the library's: makeRandomForest, GridAstar on
// the ground-truth voxel map, and a log-odds VoxelMap filled by the DepthSensor from
// the flown poses. The flight itself is kinematic (no controller in the loop): the
// vehicle follows a smoothed A* route at a cruise speed with a synthetic, wind-like
// tracking error, attitude from the acceleration (thrust along a + g), replans every
// 0.25 s with the remaining route, a whole / committed / safe split and box corridors
// with one oblique face. Default: a 24 x 24 m forest with 40 trunks, about 15 s.
// --long: the Table II scene (40 x 40 m, 249 trunks) at a speed that takes about 60 s,
// a map snapshot per replan (240), for the 10 MB budget of a 60 s flight.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "kinojgm/io/flight_json.hpp"
#include "kinojgm/map/voxel_map.hpp"
#include "kinojgm/model/quadrotor_params.hpp"
#include "kinojgm/search/grid_astar.hpp"
#include "kinojgm/world/depth_sensor.hpp"
#include "kinojgm/world/forest.hpp"

using namespace kinojgm;

namespace {

// Arc-length resampling of a polyline at spacing ds.
std::vector<Vec3> resample(const std::vector<Vec3>& pts, double ds) {
  std::vector<Vec3> out{pts.front()};
  double carry = 0.0;
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const Vec3 a = pts[i - 1], b = pts[i];
    const double len = (b - a).norm();
    double s = ds - carry;
    while (s <= len) {
      out.push_back(a + (b - a) * (s / len));
      s += ds;
    }
    carry = len - (s - ds);
  }
  if ((out.back() - pts.back()).norm() > 1e-9) out.push_back(pts.back());
  return out;
}

// Moving average over +-k points, endpoints fixed.
std::vector<Vec3> smooth(const std::vector<Vec3>& pts, int k) {
  std::vector<Vec3> out = pts;
  const int n = static_cast<int>(pts.size());
  for (int i = 1; i + 1 < n; ++i) {
    Vec3 sum = Vec3::Zero();
    int c = 0;
    for (int j = std::max(0, i - k); j <= std::min(n - 1, i + k); ++j, ++c) sum += pts[static_cast<std::size_t>(j)];
    out[static_cast<std::size_t>(i)] = sum / c;
  }
  return out;
}

// Point at arc length s along a polyline sampled every ds.
Vec3 at(const std::vector<Vec3>& path, double ds, double s) {
  const double u = std::clamp(s / ds, 0.0, static_cast<double>(path.size() - 1));
  const std::size_t i = std::min(static_cast<std::size_t>(u), path.size() - 2);
  const double f = u - static_cast<double>(i);
  return path[i] + f * (path[i + 1] - path[i]);
}

PointCloud segment(const std::vector<Vec3>& path, double ds, double s0, double s1, double step) {
  PointCloud out;
  for (double s = s0; s < s1; s += step) out.push_back(at(path, ds, s));
  out.push_back(at(path, ds, s1));
  return out;
}

// An axis-aligned box around a <-> b grown by `margin`, cut by one oblique face.
Polytope boxCorridor(const Vec3& a, const Vec3& b, double margin) {
  const Vec3 lo = a.cwiseMin(b) - Vec3::Constant(margin);
  const Vec3 hi = a.cwiseMax(b) + Vec3::Constant(margin);
  Polytope p;
  p.A.resize(7, 3);
  p.b.resize(7);
  for (int k = 0; k < 3; ++k) {
    p.A.row(2 * k) = Vec3::Unit(k).transpose();
    p.b[2 * k] = hi[k];
    p.A.row(2 * k + 1) = -Vec3::Unit(k).transpose();
    p.b[2 * k + 1] = -lo[k];
  }
  const Vec3 n = Vec3(1.0, -1.0, 0.6).normalized();
  p.A.row(6) = n.transpose();
  p.b[6] = std::max(n.dot(a), n.dot(b)) + 0.5 * margin;
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: make_flight OUT.json [--long]\n";
    return 2;
  }
  const bool long_flight = argc > 2 && std::strcmp(argv[2], "--long") == 0;
  const double half = long_flight ? 20.0 : 12.0;
  const Vec3 start(-half + 2.5, -half + 3.0, 1.5);
  const Vec3 goal(half - 2.5, half - 3.0, 2.5);

  ForestParams fp;
  fp.size = Vec3(2 * half, 2 * half, 5.0);
  fp.num_obstacles = long_flight ? 249 : 40;
  fp.seed = 3;
  fp.clear_zones = {start, goal};
  Result<ObstacleWorld> world = makeRandomForest(fp);
  if (!world) {
    std::cerr << "make_flight: " << world << "\n";
    return 1;
  }

  // Route: A* on the ground truth at 0.2 m, smoothed.
  VoxelMapParams truth_params;
  truth_params.resolution = 0.2;
  truth_params.window_size = Vec3(2 * half, 2 * half, 5.0);
  truth_params.inflation = 0.5;
  VoxelMap truth(truth_params);
  (void)truth.recenter(Vec3::Zero());
  truth.loadWorld(*world);
  GridAstarParams gp;
  gp.heuristic_weight = 1.5;
  GridAstar<VoxelMap> astar(truth, gp);
  const GridPath grid = astar.search(start, goal);
  if (!grid.ok()) {
    std::cerr << "make_flight: A*: " << toString(grid.status) << " " << grid.message << "\n";
    return 1;
  }
  std::vector<Vec3> raw = grid.points;
  raw.front() = start;
  raw.back() = goal;
  const double ds = 0.05;
  const std::vector<Vec3> path = smooth(resample(raw, ds), 10);
  const double length = ds * static_cast<double>(path.size() - 1);

  // Timing: cruise speed with 1 m/s^2 ramps.
  const double cruise = long_flight ? std::max(0.3, length / 58.0) : 1.6;
  const double ramp = cruise / 1.0;
  const double duration = length / cruise + ramp;
  auto arc = [&](double t) {  // arc length at time t: trapezoidal speed profile
    if (t <= 0.0) return 0.0;
    if (t >= duration) return length;
    if (t < ramp) return 0.5 * cruise * t * t / ramp;
    if (t > duration - ramp) {
      const double r = duration - t;
      return length - 0.5 * cruise * r * r / ramp;
    }
    return 0.5 * cruise * ramp + cruise * (t - ramp);
  };

  FlightRecord rec;
  rec.name = long_flight ? "viewer test flight (long, 249 trunks)" : "viewer test flight";
  rec.setWorld(*world);
  rec.start = start;
  rec.goal = goal;
  rec.disturbance = "synthetic wind n_f = [0, 2, 0] m/s^2, kinematic flight";

  VoxelMapParams map_params;
  map_params.resolution = 0.1;
  map_params.window_size = Vec3(20.0, 20.0, 5.0);
  VoxelMap map(map_params);
  rec.map_resolution = map.resolution();
  DepthSensorParams sp;  // the default camera: 160 x 120, 90 x 60 deg, 5 m
  DepthSensor sensor(sp);
  DepthScan scan;

  const QuadrotorParams quad;
  const double dt = 0.05;
  const int steps = static_cast<int>(std::ceil(duration / dt));
  const Vec3 wind_acc(0.0, 2.0, 0.0);
  Vec3 ef_est = Vec3::Zero();
  for (int k = 0; k <= steps; ++k) {
    const double t = std::min(k * dt, duration);
    const double s = arc(t);
    const Vec3 p_ref = at(path, ds, s);
    const Vec3 ahead = at(path, ds, arc(t + dt));
    const Vec3 behind = at(path, ds, arc(t - dt));
    const Vec3 v = (ahead - behind) / (2 * dt);
    const Vec3 a = (ahead - 2 * p_ref + behind) / (dt * dt);
    // A wind-like tracking error: a slow sway plus a push along the wind.
    const Vec3 err(0.06 * std::sin(0.9 * t), 0.05 + 0.04 * std::sin(1.7 * t + 0.3), 0.03 * std::sin(2.3 * t));
    FlightSample fs;
    fs.t = t;
    fs.p_ref = p_ref;
    fs.p = p_ref + err * std::min(1.0, t);
    fs.v = v;
    // Attitude: body z along a + g (what the thrust must produce), yaw along v.
    const Vec3 zb = (a + Vec3(0, 0, kGravity) - wind_acc * 0.3).normalized();
    const double yaw = v.head<2>().norm() > 0.1 ? std::atan2(v.y(), v.x()) : 0.0;
    const Vec3 xc(std::cos(yaw), std::sin(yaw), 0.0);
    const Vec3 yb = zb.cross(xc).normalized();
    Mat3 R;
    R.col(0) = yb.cross(zb);
    R.col(1) = yb;
    R.col(2) = zb;
    fs.q = Quat(R).normalized();
    fs.tracking_error = (fs.p - fs.p_ref).norm();
    fs.e_f_true = quad.mass * (wind_acc + Vec3(0.3 * std::sin(3.1 * t), 0.4 * std::cos(2.2 * t), 0.1 * std::sin(5.0 * t)));
    ef_est += 0.15 * (fs.e_f_true - ef_est);
    fs.e_f_est = ef_est;
    fs.status = "Ok";

    const bool replan = k % 5 == 0;
    double map_s = 0.0;
    if (replan) {
      // Sense: one depth scan from the flown pose into the sliding window.
      (void)map.recenter(fs.p);
      (void)sensor.scan(*world, fs.p, fs.q, &scan);
      (void)map.insertPointCloud(scan.origin_W, scan.points_W);
      map_s = 0.002 + 0.0005 * std::sin(t);
      FlightMapSnapshot snap;
      snap.t = t;
      map.occupiedCentres(map.window(), &snap.occupied);
      if (long_flight || k % 10 == 0) rec.maps.push_back(std::move(snap));

      FlightReplan rp;
      rp.t = t;
      rp.status = "Ok";
      rp.global_route = segment(path, ds, s, length, 0.5);
      rp.whole_route = segment(path, ds, s, std::min(length, s + 6.0), 0.2);
      const double h = std::min(length, s + 3.0);
      rp.committed_route = segment(path, ds, s, std::min(length, h + 1.0), 0.2);
      rp.safe_route = segment(path, ds, h, std::min(length, h + 1.0), 0.1);
      for (double c = s; c < std::min(length, h + 1.0) - 1e-6; c += 1.5)
        rp.corridor.push_back(boxCorridor(at(path, ds, c), at(path, ds, std::min(c + 1.5, h + 1.0)), 0.6));
      rec.replans.push_back(std::move(rp));
    }
    fs.compute = {{"map", map_s},
                  {"search", replan ? 0.006 + 0.004 * std::fabs(std::sin(0.7 * t)) : 0.0},
                  {"corridor", replan ? 0.0015 : 0.0},
                  {"mpc", 0.0025 + 0.0008 * std::sin(1.3 * t)}};
    rec.samples.push_back(std::move(fs));
  }

  if (Check c = writeFlightJson(rec, argv[1]); !c) {
    std::cerr << "make_flight: " << c << "\n";
    return 1;
  }
  std::size_t voxels = 0;
  for (const FlightMapSnapshot& m : rec.maps) voxels += m.occupied.size();
  // One machine-readable line for the browser test: the counts it must find.
  std::printf("make_flight: cylinders=%zu boxes=%zu samples=%zu replans=%zu maps=%zu voxels=%zu duration=%.2f\n",
              rec.cylinders.size(), rec.boxes.size(), rec.samples.size(), rec.replans.size(), rec.maps.size(), voxels,
              duration);
  return 0;
}
