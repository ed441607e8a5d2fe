#pragma once
/// @file
/// The 12-dimensional error state (tangent space) of the quadrotor state manifold
/// R^3 x R^3 x S^3 x R^3 that the MPC linearises in, and the quaternion attitude error
/// its cost uses.
///
/// Why a tangent space: the 13-dimensional state carries a unit quaternion, whose
/// linearisation has a direction (along q) that the dynamics annihilate after
/// renormalisation. Solving the QP in 12 dimensions gives full-rank, smaller Riccati
/// blocks (12 + 4 instead of 13 + 4), updates that stay on the manifold exactly
/// (x (+) dx uses the exponential map, so no drift of |q|), and a multiple-shooting
/// gap that is a true attitude difference. The convention is the right perturbation
/// of manif and Sophus (J. Sola, J. Deray, D. Atchuthan, "A micro Lie theory for state
/// estimation in robotics", 2018): q (+) dtheta = q (x) Exp(dtheta), dtheta in the
/// body frame.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "kinojgm/core/types.hpp"
#include "kinojgm/model/quadrotor_model.hpp"

/// Helpers of the MPC module live in kinojgm::mpc (they are small, generic names).
namespace kinojgm::mpc {

/// Index layout of the error state dx = [dp, dv, dtheta, dw] (12).
struct ErrorStateIndex {
  static constexpr int kP = 0;      ///< Position error [m].
  static constexpr int kV = 3;      ///< Velocity error [m/s].
  static constexpr int kTheta = 6;  ///< Attitude error, body-frame rotation vector [rad].
  static constexpr int kW = 9;      ///< Body-rate error [rad/s].
  static constexpr int kSize = 12;
};

/// Full state (13) and error state (12) vectors.
using FullState = Eigen::Matrix<double, StateIndex::kSize, 1>;
using ErrorState = Eigen::Matrix<double, ErrorStateIndex::kSize, 1>;
/// Quaternion coefficients in the model's (w, x, y, z) order.
using QuatCoeffs = Eigen::Matrix<double, 4, 1>;

/// Exp: rotation vector [rad] to unit quaternion (w, x, y, z); series near 0.
inline QuatCoeffs so3Exp(const Vec3& phi) {
  const double th2 = phi.squaredNorm();
  QuatCoeffs q;
  if (th2 < 1e-16) {
    q << 1.0 - th2 / 8.0, 0.5 * phi;  // second-order series, exact to rounding below 1e-8 rad
  } else {
    const double th = std::sqrt(th2);
    q(0) = std::cos(0.5 * th);
    q.tail<3>() = (std::sin(0.5 * th) / th) * phi;
  }
  return q;
}

/// Log: unit quaternion (w, x, y, z) to rotation vector [rad] with angle in [0, pi]
/// (the shorter of q and -q).
inline Vec3 so3Log(const QuatCoeffs& q) {
  const double sgn = q(0) < 0.0 ? -1.0 : 1.0;
  const double w = sgn * q(0);
  const Vec3 v = sgn * q.tail<3>();
  const double n = v.norm();
  if (n < 1e-12) return (2.0 / w) * v;  // theta / sin(theta/2) -> 2 / w
  return (2.0 * std::atan2(n, w) / n) * v;
}

/// Hamilton product a (x) b of (w, x, y, z) quaternions.
inline QuatCoeffs quatMul(const QuatCoeffs& a, const QuatCoeffs& b) {
  QuatCoeffs r;
  r(0) = a(0) * b(0) - a(1) * b(1) - a(2) * b(2) - a(3) * b(3);
  r(1) = a(0) * b(1) + a(1) * b(0) + a(2) * b(3) - a(3) * b(2);
  r(2) = a(0) * b(2) - a(1) * b(3) + a(2) * b(0) + a(3) * b(1);
  r(3) = a(0) * b(3) + a(1) * b(2) - a(2) * b(1) + a(3) * b(0);
  return r;
}

/// Conjugate (the inverse of a unit quaternion).
inline QuatCoeffs quatConj(const QuatCoeffs& q) { return QuatCoeffs(q(0), -q(1), -q(2), -q(3)); }

/// b = R(q) e_z, the body z axis in the world, of a unit (w, x, y, z) quaternion.
inline Vec3 bodyZAxis(const QuatCoeffs& q) {
  return Vec3(2.0 * (q(1) * q(3) + q(0) * q(2)), 2.0 * (q(2) * q(3) - q(0) * q(1)),
              1.0 - 2.0 * (q(1) * q(1) + q(2) * q(2)));
}

/// Xi(q), 4 x 3: q (x) [0; w] = Xi(q) w (the model's attitude kinematics matrix).
inline Eigen::Matrix<double, 4, 3> quatXi(const QuatCoeffs& q) {
  Eigen::Matrix<double, 4, 3> xi;
  xi << -q(1), -q(2), -q(3),  //
      q(0), -q(3), q(2),      //
      q(3), q(0), -q(1),      //
      -q(2), q(1), q(0);
  return xi;
}

/// Skew-symmetric matrix [a]x with [a]x b = a x b.
inline Mat3 skew(const Vec3& a) {
  Mat3 m;
  m << 0.0, -a(2), a(1), a(2), 0.0, -a(0), -a(1), a(0), 0.0;
  return m;
}

/// Inverse of the right Jacobian of SO(3) at phi: Log(Exp(phi) Exp(e)) ~ phi +
/// Jr^-1(phi) e. Exact for angles below pi (series near 0).
inline Mat3 so3RightJacobianInverse(const Vec3& phi) {
  const double th2 = phi.squaredNorm();
  const Mat3 P = skew(phi);
  if (th2 < 1e-10) return Mat3::Identity() + 0.5 * P + (1.0 / 12.0) * P * P;
  const double th = std::sqrt(th2);
  const double c = 1.0 / th2 - (1.0 + std::cos(th)) / (2.0 * th * std::sin(th));
  return Mat3::Identity() + 0.5 * P + c * P * P;
}

/// x (+) dx: positions, velocities and rates add, q <- q (x) Exp(dtheta).
inline FullState boxPlus(const FullState& x, const ErrorState& dx) {
  FullState y;
  y.segment<6>(StateIndex::kP) = x.segment<6>(StateIndex::kP) + dx.segment<6>(ErrorStateIndex::kP);
  y.segment<4>(StateIndex::kQ) =
      quatMul(x.segment<4>(StateIndex::kQ), so3Exp(dx.segment<3>(ErrorStateIndex::kTheta))).normalized();
  y.segment<3>(StateIndex::kW) = x.segment<3>(StateIndex::kW) + dx.segment<3>(ErrorStateIndex::kW);
  return y;
}

/// y (-) x: the dx with x (+) dx = y; the attitude part is Log(q_x^-1 (x) q_y).
inline ErrorState boxMinus(const FullState& y, const FullState& x) {
  ErrorState d;
  d.segment<6>(ErrorStateIndex::kP) = y.segment<6>(StateIndex::kP) - x.segment<6>(StateIndex::kP);
  d.segment<3>(ErrorStateIndex::kTheta) =
      so3Log(quatMul(quatConj(x.segment<4>(StateIndex::kQ)), y.segment<4>(StateIndex::kQ)));
  d.segment<3>(ErrorStateIndex::kW) = y.segment<3>(StateIndex::kW) - x.segment<3>(StateIndex::kW);
  return d;
}

/// Attitude error of q against q_ref, 2 sgn(w_e) vec(q_e) with q_e = q_ref^-1 (x) q
/// (rad for small errors; magnitude 2 sin(theta / 2), smooth and bounded for every
/// angle, unlike the rotation vector at pi). Optionally its Jacobian with respect to
/// a right perturbation q (x) Exp(dtheta): sgn(w_e) (w_e I + [vec(q_e)]x).
inline Vec3 attitudeError(const QuatCoeffs& q, const QuatCoeffs& q_ref, Mat3* J_e_theta = nullptr) {
  const QuatCoeffs qe = quatMul(quatConj(q_ref), q);
  const double sgn = qe(0) < 0.0 ? -1.0 : 1.0;
  if (J_e_theta) *J_e_theta = sgn * (qe(0) * Mat3::Identity() + skew(qe.tail<3>()));
  return (2.0 * sgn) * qe.tail<3>();
}

}  // namespace kinojgm::mpc
