#include "kinojgm/estimation/odometry_measurement.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <string>

namespace kinojgm {

namespace {
/// Symmetric (to a relative 1e-9) and positive definite (Cholesky succeeds).
bool symmetricPositiveDefinite(const Mat3& C) {
  if (!C.allFinite()) return false;
  const double scale = C.cwiseAbs().maxCoeff();
  if (!(scale > 0.0) || (C - C.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) return false;
  const Eigen::LLT<Mat3> llt(C);
  return llt.info() == Eigen::Success;
}
Check bad(const std::string& m) { return Error(Status::kInvalidArgument, "OdometryMeasurement: " + m); }
}  // namespace

Check OdometryMeasurement::validate() const {
  if (!std::isfinite(t)) return bad("t must be finite");
  if (!p_W.allFinite()) return bad("p_W must be finite");
  if (!symmetricPositiveDefinite(cov_p)) return bad("cov_p must be symmetric positive definite");
  if (has_attitude) {
    if (!q_W_B.coeffs().allFinite()) return bad("q_W_B must be finite");
    if (q_W_B.norm() < 1e-6) return bad("q_W_B has (near) zero norm");
    if (!symmetricPositiveDefinite(cov_theta)) return bad("cov_theta must be symmetric positive definite");
  }
  if (has_velocity) {
    if (!v_W.allFinite()) return bad("v_W must be finite");
    if (!symmetricPositiveDefinite(cov_v)) return bad("cov_v must be symmetric positive definite");
  }
  return ok();
}

}  // namespace kinojgm
