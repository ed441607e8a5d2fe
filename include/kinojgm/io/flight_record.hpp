#pragma once
/// @file
/// FlightRecord: everything a flight viewer shows of one closed-loop flight (the
/// ground-truth world, the flown states, the replans with their routes and corridors,
/// and snapshots of the known map). Plain data, filled by the flight loop; written and
/// read as FLIGHT.json by kinojgm/io/flight_json.hpp, turned into a self-contained
/// HTML replay by kinojgm/io/flight_html.hpp.

#include <string>
#include <utility>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/corridor/polytope.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {

/// Compute time of one stage of the flight loop in one control period, e.g.
/// {"search", 0.012} or {"mpc", 0.003}.
struct StageTime {
  std::string name;    ///< Stage name; the viewer plots one curve per distinct name.
  double seconds{0.0};  ///< Wall-clock time spent in the stage [s].
};

/// One sample of the flown trajectory (typically one per control period, Ts = 50 ms).
struct FlightSample {
  double t{0.0};                     ///< Flight time [s], increasing from sample to sample.
  Vec3 p{Vec3::Zero()};              ///< True position, world frame [m].
  Vec3 v{Vec3::Zero()};              ///< True velocity, world frame [m/s].
  Quat q{Quat::Identity()};          ///< True attitude q_W_B (Hamilton, body x forward, z up).
  Vec3 p_ref{Vec3::Zero()};          ///< The tracker's reference position now, world frame [m].
  double tracking_error{0.0};        ///< Position tracking error |p - p_ref| as the loop reports it [m].
  Vec3 e_f_true{Vec3::Zero()};       ///< True external force (Plant::modelErrorForceW) [N].
  Vec3 e_f_est{Vec3::Zero()};        ///< The estimator's external force [N].
  std::vector<StageTime> compute;    ///< Per-stage compute times of this period (may be empty).
  std::string status;                ///< Loop status now, e.g. "Ok", "replan failed", "escape".
};

/// One replan: the routes the planners produced and the corridor the tracker got.
/// Each route is a polyline of points sampled along it (e.g. every 0.1 s of the route);
/// any of them may be empty (a failed replan keeps only what it has).
struct FlightReplan {
  double t{0.0};                     ///< Flight time of the replan [s].
  std::string status;                ///< Outcome, e.g. "Ok", "NoPath", "Timeout".
  PointCloud global_route;           ///< The global route (Kino-JSS to the goal), world frame [m].
  PointCloud whole_route;            ///< FASTER's whole route A -> G' [m].
  PointCloud committed_route;        ///< The committed route A -> H -> rest [m].
  PointCloud safe_route;             ///< The safe route H -> rest, known free space only [m].
  std::vector<Polytope> corridor;    ///< Corridor polytopes {p : A p <= b} along the committed route.
};

/// The known map at one time: centres of the occupied voxels of the sliding window
/// (what VoxelMap::occupiedCentres gives over its window). Centres are stored on the
/// map's grid: FLIGHT.json keeps voxel indices floor(c / resolution), so a centre
/// that is not on the grid of FlightRecord::map_resolution is moved to one that is.
struct FlightMapSnapshot {
  double t{0.0};                     ///< Flight time [s].
  PointCloud occupied;               ///< Occupied voxel centres, world frame [m].
};

/// Everything kinojgm's flight viewer shows of one flight.
///
/// Fill it from the flight loop: the world once (fromObstacleWorld()), one FlightSample
/// per control period, one FlightReplan per replan, and a FlightMapSnapshot now and
/// then (each snapshot holds every occupied voxel of the window, tens of thousands, so
/// one per second or per replan is plenty: the HTML writer thins them further to
/// stay within its size budget). Units SI, world frame ENU (z up).
struct FlightRecord {
  std::string name;                  ///< Title of the flight, e.g. "kinojgm seed 3 wind -1,2,0".
  Aabb bounds{Vec3(-20.0, -20.0, 0.0), Vec3(20.0, 20.0, 5.0)};  ///< World bounds [m].
  double floor_z{0.0};               ///< Height of the ground plane the viewer draws [m].
  std::vector<Cylinder> cylinders;   ///< Ground-truth vertical cylinders.
  std::vector<Box> boxes;            ///< Ground-truth boxes (a forest's floor box included).
  Vec3 start{Vec3::Zero()};          ///< Start position [m].
  Vec3 goal{Vec3::Zero()};           ///< Goal position [m].
  std::string disturbance;           ///< Free text, e.g. "wind n_f = [-1, 2, 0] m/s^2 + noise <= 0.5".
  double map_resolution{0.1};        ///< Voxel edge of the map snapshots [m], > 0.
  std::vector<FlightSample> samples;        ///< Flown trajectory, increasing t.
  std::vector<FlightReplan> replans;        ///< Replans, increasing t.
  std::vector<FlightMapSnapshot> maps;      ///< Known-map snapshots, increasing t.

  /// Copies the world's bounds, cylinders and boxes, and sets floor_z to the bounds'
  /// bottom.
  void setWorld(const ObstacleWorld& world);

  /// kInvalidArgument naming the first offending field: a non-finite number, an
  /// invalid bounds box, a cylinder with radius <= 0 or z_max <= z_min, a box with
  /// max < min, map_resolution <= 0, a corridor whose A and b sizes differ, or times
  /// (of samples, replans or maps) that decrease.
  Check validate() const;
};

}  // namespace kinojgm
