#pragma once
/// @file
/// Route: the output of the route searchers, a time-parametrised chain of polynomial
/// segments (constant acceleration for search primitives, constant jerk for the
/// closing analytic shot).

#include <cstddef>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// One piece of a Route, in the world frame. Over local time t in [0, duration]:
///   p(t) = p0 + v0 t + a0 t^2 / 2 + jerk t^3 / 6,  v(t) = v0 + a0 t + jerk t^2 / 2,
///   a(t) = a0 + jerk t.
/// Search primitives (both planners' motion primitives) have jerk = 0: constant
/// acceleration. Only the analytic shot to the goal (the double-integrator OBVP
/// cubic, Zhou et al. 2019 Sec. III-B) has a non-zero constant jerk.
///
/// `a_cmd0` is the commanded acceleration at t = 0: the acceleration the vehicle must
/// produce, i.e. a0 minus the disturbance acceleration e_f the segment was planned
/// against (the commanded acceleration at t is a_cmd0 + jerk t, e_f being constant
/// over a segment). For a disturbance-blind planner it is still a0 - e_f with the e_f
/// given to the search, so a route is honest about what it asks of the vehicle.
struct RouteSegment {
  Vec3 p0{Vec3::Zero()};      ///< Position at the segment start [m].
  Vec3 v0{Vec3::Zero()};      ///< Velocity at the segment start [m/s].
  Vec3 a0{Vec3::Zero()};      ///< Kinematic acceleration at the segment start [m/s^2].
  Vec3 jerk{Vec3::Zero()};    ///< Constant jerk [m/s^3]; zero for search primitives.
  Vec3 a_cmd0{Vec3::Zero()};  ///< Commanded acceleration at the start, a0 - e_f [m/s^2].
  double duration{0.0};       ///< [s], > 0.

  /// Position at local time t [m].
  Vec3 position(double t) const { return p0 + t * (v0 + t * (0.5 * a0 + t * (jerk / 6.0))); }
  /// Velocity at local time t [m/s].
  Vec3 velocity(double t) const { return v0 + t * (a0 + 0.5 * t * jerk); }
  /// Kinematic acceleration at local time t [m/s^2].
  Vec3 acceleration(double t) const { return a0 + t * jerk; }
  /// Commanded acceleration at local time t [m/s^2].
  Vec3 commanded(double t) const { return a_cmd0 + t * jerk; }
  /// Disturbance acceleration the segment compensates, e_f = a0 - a_cmd0 [m/s^2].
  Vec3 disturbance() const { return a0 - a_cmd0; }
};

/// The state of a Route at one time.
struct RouteSample {
  Vec3 p{Vec3::Zero()};      ///< Position [m].
  Vec3 v{Vec3::Zero()};      ///< Velocity [m/s].
  Vec3 a{Vec3::Zero()};      ///< Kinematic acceleration [m/s^2].
  Vec3 a_cmd{Vec3::Zero()};  ///< Commanded acceleration a - e_f [m/s^2].
};

/// A route from a start state: consecutive segments, each starting where the previous
/// one ends (position and velocity continuous; acceleration may jump between
/// segments). An empty route (no segment) stays at its start, at rest.
///
/// Queries are O(1) (totals, cached) or O(log n) (sample(t), a binary search over the
/// segment start times).
class Route {
 public:
  /// An empty route at the origin.
  Route() = default;

  /// Forgets every segment and sets the start state (keeps the storage).
  void reset(const Vec3& start_p, const Vec3& start_v = Vec3::Zero());
  /// Appends a segment. Its p0 and v0 are overwritten with the current end state, so
  /// the route stays continuous whatever rounding the caller's copy carries; a
  /// non-positive or non-finite duration is ignored.
  void append(const RouteSegment& segment);
  /// Reserves storage for n segments.
  void reserve(std::size_t n);
  /// Appends every segment of `other` (its start is taken to be this route's end,
  /// see append()).
  void append(const Route& other);
  /// The part of this route over route times [t_begin, t_end] (clamped to
  /// [0, duration()]), as a route starting at t = 0 from sample(t_begin): the segments
  /// it overlaps, cut at both times. Empty (at sample(t_begin)) when t_end <= t_begin.
  Route slice(double t_begin, double t_end) const;

  const std::vector<RouteSegment>& segments() const { return segments_; }
  std::size_t size() const { return segments_.size(); }
  bool empty() const { return segments_.empty(); }

  /// Start position and velocity.
  const Vec3& startPosition() const { return start_p_; }
  const Vec3& startVelocity() const { return start_v_; }
  /// End position and velocity.
  Vec3 endPosition() const;
  Vec3 endVelocity() const;

  /// Total duration [s].
  double duration() const { return duration_; }
  /// Start time of segment i within the route [s].
  double segmentStartTime(std::size_t i) const { return start_times_[i]; }

  /// The state at route time t, clamped to [0, duration()]. At a segment boundary the
  /// later segment's acceleration is returned; past the end, the end state of the last
  /// segment (with its final acceleration).
  RouteSample sample(double t) const;

  /// Arc length integral of |v(t)| dt [m], by adaptive Simpson quadrature on each
  /// segment (split where a constant-acceleration segment's speed is smallest), to a
  /// relative tolerance of about 1e-10.
  double length() const;
  /// Control cost J = integral of |a(t)|^2 dt over the route [m^2/s^3], exact
  /// (|a0|^2 T + a0.jerk T^2 + |jerk|^2 T^3 / 3 per segment). The paper's Table I metric.
  double controlCost() const;
  /// Integral of |a_cmd(t)|^2 dt: the effort the vehicle spends against the planned
  /// disturbance [m^2/s^3]; equals controlCost() when e_f = 0.
  double commandedControlCost() const;
  /// Largest |v(t)| over the route [m/s], exact (the roots of d|v|^2/dt per segment).
  double maxSpeed() const;
  /// Largest |a_cmd(t)| over the route [m/s^2], exact (linear in t on every segment,
  /// so its norm peaks at a segment end).
  double maxCommandedAcceleration() const;

 private:
  std::vector<RouteSegment> segments_;
  std::vector<double> start_times_;
  Vec3 start_p_{Vec3::Zero()};
  Vec3 start_v_{Vec3::Zero()};
  double duration_{0.0};
};

/// Largest |v(t)| of a segment over [0, duration]: the endpoints and the interior
/// roots of d|v|^2/dt = 2 v.a (a cubic in t). Exact up to root-finding rounding.
double maxSpeed(const RouteSegment& s);

}  // namespace kinojgm
