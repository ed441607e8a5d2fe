#include "kinojgm/corridor/polytope.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kinojgm/corridor/detail/small_lp.hpp"

namespace kinojgm {
namespace {

constexpr double kLpBound = 1e4;  // [m]

// max r s.t. a_i' x + r |a_i| <= b_i over the stacked faces of p (and q, if given).
Result<ChebyshevBall> chebyshevOf(const Polytope& p, const Polytope* q) {
  const int n = p.numFaces() + (q ? q->numFaces() : 0);
  if (n > detail::kSmallLpMaxRows - 1)
    return Error(Status::kInvalidArgument, "chebyshevBall: more than 95 faces");
  double A[detail::kSmallLpMaxRows * detail::kSmallLpStride];
  double b[detail::kSmallLpMaxRows];
  int m = 0;
  for (const Polytope* P : {&p, q}) {
    if (!P) continue;
    if (P->b.size() != P->A.rows() || !P->A.allFinite() || !P->b.allFinite())
      return Error(Status::kInvalidArgument, "chebyshevBall: mismatched or non-finite rows");
    for (int i = 0; i < P->numFaces(); ++i, ++m) {
      for (int j = 0; j < 3; ++j) A[m * 4 + j] = P->A(i, j);
      A[m * 4 + 3] = P->A.row(i).norm();
      b[m] = P->b[i];
    }
  }
  // r >= 0: a ball of radius 0 is a point, so an empty intersection is infeasible.
  A[m * 4 + 0] = A[m * 4 + 1] = A[m * 4 + 2] = 0.0;
  A[m * 4 + 3] = -1.0;
  b[m] = 0.0;
  ++m;
  const double c[4] = {0.0, 0.0, 0.0, 1.0};
  double x[4];
  if (detail::maximizeSmallLp(4, c, A, b, m, kLpBound, x) != detail::SmallLpStatus::kOptimal)
    return Error(Status::kInfeasible, "chebyshevBall: the polytope is empty");
  ChebyshevBall ball;
  ball.centre = Vec3(x[0], x[1], x[2]);
  ball.radius = std::max(0.0, x[3]);
  return ball;
}

}  // namespace

double Polytope::maxViolation(const Vec3& p) const {
  double worst = -std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < A.rows(); ++i) worst = std::max(worst, A.row(i).dot(p) - b[i]);
  return worst;
}

Polytope Polytope::shrunk(double margin) const {
  Polytope out = *this;
  for (Eigen::Index i = 0; i < A.rows(); ++i) out.b[i] -= margin * A.row(i).norm();
  return out;
}

Result<ChebyshevBall> Polytope::chebyshevBall() const { return chebyshevOf(*this, nullptr); }

Result<ChebyshevBall> intersectionChebyshevBall(const Polytope& p, const Polytope& q) { return chebyshevOf(p, &q); }

std::vector<Vec3> Polytope::vertices() const {
  std::vector<Vec3> out;
  const int n = numFaces();
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      for (int k = j + 1; k < n; ++k) {
        Mat3 M;
        M.row(0) = A.row(i);
        M.row(1) = A.row(j);
        M.row(2) = A.row(k);
        if (std::abs(M.determinant()) < 1e-12) continue;
        const Vec3 v = M.partialPivLu().solve(Vec3(b[i], b[j], b[k]));
        if (!v.allFinite() || maxViolation(v) > 1e-9) continue;
        bool dup = false;
        for (const Vec3& w : out) dup = dup || (w - v).norm() < 1e-9;
        if (!dup) out.push_back(v);
      }
  return out;
}

double Polytope::volume() const {
  const std::vector<Vec3> V = vertices();
  if (V.size() < 4) return 0.0;
  Vec3 mid = Vec3::Zero();
  for (const Vec3& v : V) mid += v;
  mid /= static_cast<double>(V.size());
  double vol = 0.0;
  std::vector<std::pair<double, Vec3>> face;
  for (int i = 0; i < numFaces(); ++i) {
    const Vec3 a = A.row(i).transpose();
    const double na = a.norm();
    if (na <= 0.0) continue;
    face.clear();
    Vec3 fc = Vec3::Zero();
    for (const Vec3& v : V)
      if (std::abs(a.dot(v) - b[i]) < 1e-7 * (1.0 + std::abs(b[i]))) {
        face.emplace_back(0.0, v);
        fc += v;
      }
    if (face.size() < 3) continue;
    fc /= static_cast<double>(face.size());
    const Vec3 u = (face[0].second - fc).normalized();
    const Vec3 w = (a / na).cross(u);
    for (auto& f : face) f.first = std::atan2((f.second - fc).dot(w), (f.second - fc).dot(u));
    std::sort(face.begin(), face.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
    double area = 0.0;
    for (std::size_t k = 0; k < face.size(); ++k) {
      const Vec3& p0 = face[k].second;
      const Vec3& p1 = face[(k + 1) % face.size()].second;
      area += 0.5 * (p0 - fc).cross(p1 - fc).dot(a / na);
    }
    vol += std::abs(area) * (b[i] / na - (a / na).dot(mid)) / 3.0;
  }
  return vol;
}

}  // namespace kinojgm
