#include "kinojgm/search/route.hpp"

#include <algorithm>
#include <cmath>

#include "kinojgm/search/obvp.hpp"

namespace kinojgm {

void Route::reset(const Vec3& start_p, const Vec3& start_v) {
  segments_.clear();
  start_times_.clear();
  start_p_ = start_p;
  start_v_ = start_v;
  duration_ = 0.0;
}

void Route::reserve(std::size_t n) {
  segments_.reserve(n);
  start_times_.reserve(n);
}

void Route::append(const RouteSegment& segment) {
  if (!(segment.duration > 0.0) || !std::isfinite(segment.duration)) return;
  RouteSegment s = segment;
  s.p0 = endPosition();
  s.v0 = endVelocity();
  start_times_.push_back(duration_);
  segments_.push_back(s);
  duration_ += s.duration;
}

Vec3 Route::endPosition() const {
  if (segments_.empty()) return start_p_;
  const RouteSegment& s = segments_.back();
  return s.position(s.duration);
}

Vec3 Route::endVelocity() const {
  if (segments_.empty()) return start_v_;
  const RouteSegment& s = segments_.back();
  return s.velocity(s.duration);
}

void Route::append(const Route& other) {
  for (const RouteSegment& s : other.segments()) append(s);
}

Route Route::slice(double t_begin, double t_end) const {
  Route out;
  t_begin = std::clamp(t_begin, 0.0, duration_);
  t_end = std::clamp(t_end, 0.0, duration_);
  const RouteSample first = sample(t_begin);
  out.reset(first.p, first.v);
  if (!(t_end > t_begin)) return out;
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    const RouteSegment& s = segments_[i];
    const double u0 = std::max(0.0, t_begin - start_times_[i]);
    const double u1 = std::min(s.duration, t_end - start_times_[i]);
    if (!(u1 - u0 > 1e-12)) continue;
    RouteSegment cut = s;
    cut.a0 = s.acceleration(u0);
    cut.a_cmd0 = s.commanded(u0);
    cut.duration = u1 - u0;
    out.append(cut);  // p0 and v0 become the route's end state (= s at u0)
  }
  return out;
}

RouteSample Route::sample(double t) const {
  RouteSample out;
  if (segments_.empty()) {
    out.p = start_p_;
    out.v = start_v_;
    return out;
  }
  if (!(t > 0.0)) t = 0.0;  // also maps NaN to the start
  // Last segment whose start time is <= t.
  const auto it = std::upper_bound(start_times_.begin(), start_times_.end(), t);
  const std::size_t i = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, (it - start_times_.begin()) - 1));
  const RouteSegment& s = segments_[i];
  const double local = std::min(t - start_times_[i], s.duration);
  out.p = s.position(local);
  out.v = s.velocity(local);
  out.a = s.acceleration(local);
  out.a_cmd = s.commanded(local);
  return out;
}

namespace {

double speedAt(const RouteSegment& s, double t) { return s.velocity(t).norm(); }

double simpson(double a, double b, double fa, double fm, double fb) {
  return (b - a) / 6.0 * (fa + 4.0 * fm + fb);
}

double adaptiveSimpson(const RouteSegment& s, double a, double b, double fa, double fm, double fb, double whole,
                       double tol, int depth) {
  const double m = 0.5 * (a + b);
  const double lm = 0.5 * (a + m), rm = 0.5 * (m + b);
  const double flm = speedAt(s, lm), frm = speedAt(s, rm);
  const double left = simpson(a, m, fa, flm, fm);
  const double right = simpson(m, b, fm, frm, fb);
  const double diff = left + right - whole;
  if (depth <= 0 || std::abs(diff) <= 15.0 * tol) return left + right + diff / 15.0;
  return adaptiveSimpson(s, a, m, fa, flm, fm, left, 0.5 * tol, depth - 1) +
         adaptiveSimpson(s, m, b, fm, frm, fb, right, 0.5 * tol, depth - 1);
}

double arcLength(const RouteSegment& s, double a, double b, double tol) {
  if (!(b > a)) return 0.0;
  const double fa = speedAt(s, a), fb = speedAt(s, b), fm = speedAt(s, 0.5 * (a + b));
  return adaptiveSimpson(s, a, b, fa, fm, fb, simpson(a, b, fa, fm, fb), tol, 30);
}

}  // namespace

double Route::length() const {
  double total = 0.0;
  for (const RouteSegment& s : segments_) {
    const double T = s.duration;
    const double scale = std::max(1e-12, (s.v0.norm() + s.a0.norm() * T + s.jerk.norm() * T * T) * T);
    const double tol = 1e-11 * scale;
    // |v| has a kink where v passes through (or near) zero: split there. For a
    // constant acceleration the slowest instant is t* = -v0.a0 / |a0|^2.
    double split = -1.0;
    if (s.jerk.squaredNorm() == 0.0 && s.a0.squaredNorm() > 0.0) split = -s.v0.dot(s.a0) / s.a0.squaredNorm();
    if (split > 0.0 && split < T)
      total += arcLength(s, 0.0, split, tol) + arcLength(s, split, T, tol);
    else
      total += arcLength(s, 0.0, T, tol);
  }
  return total;
}

namespace {
double squaredIntegral(const Vec3& a0, const Vec3& j, double T) {
  return a0.squaredNorm() * T + a0.dot(j) * T * T + j.squaredNorm() * T * T * T / 3.0;
}
}  // namespace

double Route::controlCost() const {
  double total = 0.0;
  for (const RouteSegment& s : segments_) total += squaredIntegral(s.a0, s.jerk, s.duration);
  return total;
}

double Route::commandedControlCost() const {
  double total = 0.0;
  for (const RouteSegment& s : segments_) total += squaredIntegral(s.a_cmd0, s.jerk, s.duration);
  return total;
}

double maxSpeed(const RouteSegment& s) {
  const double T = s.duration;
  double best = std::max(s.v0.norm(), s.velocity(T).norm());
  // d/dt |v|^2 / 2 = v . a with v = v0 + a0 t + j t^2 / 2 and a = a0 + j t:
  //   (v0.a0) + (|a0|^2 + v0.j) t + (3/2 a0.j) t^2 + (|j|^2 / 2) t^3.
  const double c[4] = {s.v0.dot(s.a0), s.a0.squaredNorm() + s.v0.dot(s.jerk), 1.5 * s.a0.dot(s.jerk),
                       0.5 * s.jerk.squaredNorm()};
  double r[3];
  const int n = realPolynomialRoots(c, 3, r);
  for (int i = 0; i < n; ++i)
    if (r[i] > 0.0 && r[i] < T) best = std::max(best, s.velocity(r[i]).norm());
  return best;
}

double Route::maxSpeed() const {
  double best = start_v_.norm();
  for (const RouteSegment& s : segments_) best = std::max(best, kinojgm::maxSpeed(s));
  return best;
}

double Route::maxCommandedAcceleration() const {
  double best = 0.0;
  for (const RouteSegment& s : segments_)
    best = std::max({best, s.a_cmd0.norm(), s.commanded(s.duration).norm()});
  return best;
}

}  // namespace kinojgm
