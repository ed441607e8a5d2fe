#include <gtest/gtest.h>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include "kinojgm/core/random.hpp"
#include "kinojgm/model.hpp"

namespace kinojgm {

// Every member of the double model compiles (STYLE.md rule 6).
template class QuadrotorModel<double>;

namespace {

using Model = QuadrotorModel<double>;
using State = Model::State;
using Input = Model::Input;

State randomState(Rng& rng) {
  State x;
  for (int i = 0; i < 3; ++i) x(StateIndex::kP + i) = rng.uniform(-5, 5);
  for (int i = 0; i < 3; ++i) x(StateIndex::kV + i) = rng.uniform(-3, 3);
  Vec4 q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
  x.segment<4>(StateIndex::kQ) = q.normalized();
  for (int i = 0; i < 3; ++i) x(StateIndex::kW + i) = rng.uniform(-3, 3);
  return x;
}

/// Rotor thrusts in [0, 6] N each.
Input randomInput(Rng& rng) {
  Input u;
  for (int i = 0; i < 4; ++i) u(i) = rng.uniform(0.0, 6.0);
  return u;
}

TEST(QuadrotorParams, DefaultsAreTheRotorsHummingbirdAndValid) {
  const QuadrotorParams p;
  EXPECT_TRUE(p.validate());
  EXPECT_DOUBLE_EQ(p.mass, 0.68 + 4 * 0.009);
  EXPECT_NEAR(p.max_thrust, 8.54858e-6 * 838.0 * 838.0, 0.01);
  EXPECT_NEAR(p.hoverThrust(), 0.716 * 9.81 / 4, 1e-12);
}

TEST(QuadrotorParams, InvalidFieldsGiveInvalidArgumentAndTheModelThrows) {
  auto expectBad = [](QuadrotorParams p) {
    const Check c = p.validate();
    EXPECT_EQ(c.status(), Status::kInvalidArgument);
    EXPECT_FALSE(c.message().empty());
    EXPECT_THROW(Model{p}, std::invalid_argument);
  };
  QuadrotorParams p;
  p.mass = 0;
  expectBad(p);
  p = {};
  p.mass = std::nan("");
  expectBad(p);
  p = {};
  p.inertia_diag.z() = -1;
  expectBad(p);
  p = {};
  p.max_thrust = 1.0;  // below hover
  expectBad(p);
  p = {};
  p.arm_length = 0;
  expectBad(p);
}

TEST(QuadrotorParams, XAllocationRollsLeftRotorsUpAndYawsBySpin) {
  const QuadrotorParams p;
  const Eigen::Matrix4d M = p.allocationMatrix();
  // Rotors 0 (front-left) and 1 (back-left) are at +y: more thrust there rolls +x.
  const Vec4 left(1, 1, 0, 0);
  EXPECT_GT((M * left)(1), 0.0);
  // Front rotors (0, 3) at +x: more thrust there pitches nose up, i.e. negative tau_y.
  const Vec4 front(1, 0, 0, 1);
  EXPECT_LT((M * front)(2), 0.0);
  // Rotors 0 and 2 give +z drag torque.
  EXPECT_NEAR((M * Vec4(1, 0, 1, 0))(3), 2 * p.moment_constant, 1e-15);
  EXPECT_NEAR(std::abs(M(1, 0)), 0.17 / std::sqrt(2.0), 1e-12);
  EXPECT_GT(std::abs(M.determinant()), 1e-6);
}

TEST(QuadrotorModel, HoverThrustKeepsTheVehicleStillForTenSeconds) {
  const Model model;
  State x = Model::hoverState(Vec3(1, 2, 3));
  for (int k = 0; k < 1000; ++k) x = model.rk4Step(x, model.hoverInput(), Vec3::Zero(), 0.01);
  EXPECT_LT((x.segment<3>(StateIndex::kP) - Vec3(1, 2, 3)).norm(), 1e-9);
  EXPECT_LT(x.segment<3>(StateIndex::kV).norm(), 1e-9);
  EXPECT_LT(x.segment<3>(StateIndex::kW).norm(), 1e-12);
  EXPECT_NEAR(x(StateIndex::kQ), 1.0, 1e-12);
}

TEST(QuadrotorModel, FreeFallMatchesHalfGTSquared) {
  const Model model;
  State x = Model::hoverState(Vec3(0, 0, 100));
  const double dt = 0.02;
  for (int k = 0; k < 100; ++k) x = model.rk4Step(x, Input::Zero(), Vec3::Zero(), dt);
  const double t = 2.0;
  // RK4 integrates the quadratic exactly, so only rounding remains.
  EXPECT_NEAR(x(StateIndex::kP + 2), 100 - 0.5 * kGravity * t * t, 1e-9);
  EXPECT_NEAR(x(StateIndex::kV + 2), -kGravity * t, 1e-9);
  EXPECT_NEAR(x(StateIndex::kP), 0.0, 1e-15);
}

TEST(QuadrotorModel, ExternalForceAcceleratesByForceOverMass) {
  const Model model;
  const State x = Model::hoverState();
  const State dx = model.derivative(x, model.hoverInput(), Vec3(0.716, -1.432, 0));
  EXPECT_NEAR(dx(StateIndex::kV), 1.0, 1e-12);
  EXPECT_NEAR(dx(StateIndex::kV + 1), -2.0, 1e-12);
  EXPECT_NEAR(dx(StateIndex::kV + 2), 0.0, 1e-12);
}

TEST(QuadrotorModel, PureYawTorqueRotatesAboutZOnly) {
  const Model model;
  const QuadrotorParams& p = model.params();
  const double tau_z = 0.01;
  const Vec4 wrench(p.mass * p.gravity, 0.0, 0.0, tau_z);
  const Input u = p.allocationMatrix().inverse() * wrench;
  State x = Model::hoverState();
  const double dt = 0.01;
  for (int k = 0; k < 100; ++k) x = model.rk4Step(x, u, Vec3::Zero(), dt);
  const double t = 1.0;
  EXPECT_NEAR(x(StateIndex::kW), 0.0, 1e-12);
  EXPECT_NEAR(x(StateIndex::kW + 1), 0.0, 1e-12);
  EXPECT_NEAR(x(StateIndex::kW + 2), tau_z / p.inertia_diag.z() * t, 1e-9);
  EXPECT_NEAR(x(StateIndex::kQ + 1), 0.0, 1e-12);
  EXPECT_NEAR(x(StateIndex::kQ + 2), 0.0, 1e-12);
  const Quat q(x(6), x(7), x(8), x(9));
  const double yaw = 2.0 * std::atan2(q.z(), q.w());
  EXPECT_NEAR(yaw, 0.5 * tau_z / p.inertia_diag.z() * t * t, 1e-6);
  EXPECT_LT(x.segment<3>(StateIndex::kP).norm(), 1e-9);
}

TEST(QuadrotorModel, BodyZThrustPointsWorldUpAtIdentityAndFollowsEigensRotation) {
  const Model model;
  const State x = Model::hoverState();
  const State dx = model.derivative(x, 2.0 * model.hoverInput(), Vec3::Zero());
  EXPECT_NEAR(dx(StateIndex::kV + 2), kGravity, 1e-12);
  Rng rng(3);
  for (int i = 0; i < 100; ++i) {
    const Vec4 c = Vec4(rng.normal(), rng.normal(), rng.normal(), rng.normal()).normalized();
    const Quat q(c(0), c(1), c(2), c(3));
    EXPECT_LT((Model::thrustAxis(c) - q.toRotationMatrix().col(2)).norm(), 1e-12);
  }
  // A +90 deg roll about body x tilts the thrust to world -y.
  const Vec4 roll(std::cos(kPi / 4), std::sin(kPi / 4), 0, 0);
  EXPECT_LT((Model::thrustAxis(roll) - Vec3(0, -1, 0)).norm(), 1e-12);
}

TEST(QuadrotorModel, QuaternionRateIsHalfQTimesOmega) {
  const Model model;
  Rng rng(11);
  for (int i = 0; i < 50; ++i) {
    const State x = randomState(rng);
    const State dx = model.derivative(x, model.hoverInput(), Vec3::Zero());
    const Quat q(x(6), x(7), x(8), x(9));
    const Quat w(0, x(10), x(11), x(12));
    const Quat ref = q * w;
    EXPECT_NEAR(dx(6), 0.5 * ref.w(), 1e-12);
    EXPECT_NEAR(dx(7), 0.5 * ref.x(), 1e-12);
    EXPECT_NEAR(dx(8), 0.5 * ref.y(), 1e-12);
    EXPECT_NEAR(dx(9), 0.5 * ref.z(), 1e-12);
  }
}

/// Central differences of g at z along every coordinate.
template <class F, int N, int M>
Eigen::Matrix<double, M, N> centralDifferences(const F& g, const Eigen::Matrix<double, N, 1>& z, double h) {
  Eigen::Matrix<double, M, N> J;
  for (int j = 0; j < N; ++j) {
    Eigen::Matrix<double, N, 1> zp = z, zm = z;
    zp(j) += h;
    zm(j) -= h;
    J.col(j) = (g(zp) - g(zm)) / (2 * h);
  }
  return J;
}

/// |A - B| <= tol * max(1, |A|) entry by entry.
template <class A, class B>
::testing::AssertionResult closeRelative(const A& a, const B& b, double tol) {
  for (int i = 0; i < a.rows(); ++i)
    for (int j = 0; j < a.cols(); ++j)
      if (std::abs(a(i, j) - b(i, j)) > tol * std::max(1.0, std::abs(a(i, j))))
        return ::testing::AssertionFailure() << "entry (" << i << ", " << j << "): " << a(i, j) << " vs " << b(i, j);
  return ::testing::AssertionSuccess();
}

TEST(QuadrotorModel, Rk4JacobiansAgreeWithCentralDifferencesAtRandomStates) {
  const Model model;
  Rng rng(2024);
  const double dt = 0.05;
  for (int trial = 0; trial < 100; ++trial) {
    const State x = randomState(rng);
    const Input u = randomInput(rng);
    const Vec3 e = rng.normalVec3(1.0);
    Model::JacX Jx;
    Model::JacU Ju;
    Model::JacE Je;
    const State xn = model.rk4Step(x, u, e, dt, &Jx, &Ju, &Je);
    EXPECT_LT((xn - model.rk4Step(x, u, e, dt)).norm(), 1e-14);
    const auto fx = [&](const State& xx) { return model.rk4Step(xx, u, e, dt); };
    const auto fu = [&](const Input& uu) { return model.rk4Step(x, uu, e, dt); };
    const auto fe = [&](const Vec3& ee) { return model.rk4Step(x, u, ee, dt); };
    const double h = 1e-6;
    EXPECT_TRUE(closeRelative(Jx, (centralDifferences<decltype(fx), 13, 13>(fx, x, h)), 1e-6)) << "trial " << trial;
    EXPECT_TRUE(closeRelative(Ju, (centralDifferences<decltype(fu), 4, 13>(fu, u, h)), 1e-6)) << "trial " << trial;
    EXPECT_TRUE(closeRelative(Je, (centralDifferences<decltype(fe), 3, 13>(fe, e, h)), 1e-6)) << "trial " << trial;
  }
}

TEST(QuadrotorModel, Rk4JacobiansWithoutTheForceColumnsAreBitForBitThoseWithThem) {
  const Model model;
  Rng rng(31);
  for (int trial = 0; trial < 100; ++trial) {
    const State x = randomState(rng);
    const Input u = randomInput(rng);
    const Vec3 e = rng.normalVec3(1.0);
    Model::JacX Jx, Jx2;
    Model::JacU Ju, Ju2;
    Model::JacE Je;
    const State xn = model.rk4Step(x, u, e, 0.05, &Jx, &Ju, &Je);
    const State xn2 = model.rk4Step(x, u, e, 0.05, &Jx2, &Ju2, nullptr);
    EXPECT_TRUE((xn.array() == xn2.array()).all()) << "trial " << trial;
    EXPECT_TRUE((Jx.array() == Jx2.array()).all()) << "trial " << trial;
    EXPECT_TRUE((Ju.array() == Ju2.array()).all()) << "trial " << trial;
    // Only one of them requested: the same values again.
    Model::JacU Ju3;
    model.rk4Step(x, u, e, 0.05, nullptr, &Ju3, nullptr);
    EXPECT_TRUE((Ju.array() == Ju3.array()).all()) << "trial " << trial;
  }
}

TEST(QuadrotorModel, Rk4JacobiansEqualTheDenseVariationalRk4AndKeepThePositionColumnsExact) {
  // The reference: RK4 of the variational equation dS/dt = [A B E] [S; 0 I] with the
  // continuous Jacobians as dense 13 x 20 products (no column skipped, no product left
  // out), then the quaternion renormalisation's Jacobian.
  const Model model;
  Rng rng(5);
  const double dt = 0.05, h2 = 0.5 * dt;
  using Sens = Eigen::Matrix<double, 13, 20>;
  for (int trial = 0; trial < 100; ++trial) {
    const State x = randomState(rng);
    const Input u = randomInput(rng);
    const Vec3 e = rng.normalVec3(1.0);
    auto dS = [&](const State& xs, const Sens& S) {
      Model::JacX A;
      Model::JacU B;
      Model::JacE E;
      model.derivativeJacobians(xs, u, &A, &B, &E);
      Sens d = A * S;
      d.middleCols<4>(13) += B;
      d.rightCols<3>() += E;
      return d;
    };
    Sens S1 = Sens::Zero();
    S1.leftCols<13>().setIdentity();
    const State k1 = model.derivative(x, u, e);
    const Sens d1 = dS(x, S1);
    const State x2 = x + h2 * k1;
    const Sens d2 = dS(x2, S1 + h2 * d1);
    const State k2 = model.derivative(x2, u, e);
    const State x3 = x + h2 * k2;
    const Sens d3 = dS(x3, S1 + h2 * d2);
    const State k3 = model.derivative(x3, u, e);
    const State x4 = x + dt * k3;
    const Sens d4 = dS(x4, S1 + dt * d3);
    const State k4 = model.derivative(x4, u, e);
    const State xr = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    Sens Sr = S1 + dt / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4);
    const Eigen::Vector4d q = xr.segment<4>(6);
    const Eigen::Vector4d qn = q.normalized();
    Sr.middleRows<4>(6) = ((Eigen::Matrix4d::Identity() - qn * qn.transpose()) / q.norm() * Sr.middleRows<4>(6)).eval();

    Model::JacX Jx;
    Model::JacU Ju;
    Model::JacE Je;
    model.rk4Step(x, u, e, dt, &Jx, &Ju, &Je);
    EXPECT_TRUE(closeRelative(Jx, Sr.leftCols<13>(), 1e-13)) << "trial " << trial;
    EXPECT_TRUE(closeRelative(Ju, Sr.middleCols<4>(13), 1e-13)) << "trial " << trial;
    EXPECT_TRUE(closeRelative(Je, Sr.rightCols<3>(), 1e-13)) << "trial " << trial;
    // f does not depend on the position: d x+ / d p0 is exactly [I; 0].
    Eigen::Matrix<double, 13, 3> P = Eigen::Matrix<double, 13, 3>::Zero();
    P.topRows<3>().setIdentity();
    EXPECT_TRUE((Jx.leftCols<3>().array() == P.array()).all()) << "trial " << trial;
  }
}

TEST(QuadrotorModel, Rk4JacobiansEqualForwardModeAutomaticDifferentiation) {
  // An independent derivation: the same step run on dual numbers.
  using Deriv = Eigen::Matrix<double, 20, 1>;
  using AD = Eigen::AutoDiffScalar<Deriv>;
  const QuadrotorModel<AD> ad_model;
  const Model model;
  Rng rng(77);
  for (int trial = 0; trial < 20; ++trial) {
    const State x = randomState(rng);
    const Input u = randomInput(rng);
    const Vec3 e = rng.normalVec3(1.0);
    QuadrotorModel<AD>::State xa;
    QuadrotorModel<AD>::Input ua;
    QuadrotorModel<AD>::Force ea;
    for (int i = 0; i < 13; ++i) xa(i) = AD(x(i), 20, i);
    for (int i = 0; i < 4; ++i) ua(i) = AD(u(i), 20, 13 + i);
    for (int i = 0; i < 3; ++i) ea(i) = AD(e(i), 20, 17 + i);
    const auto xn = ad_model.rk4Step(xa, ua, ea, AD(0.05));
    Eigen::Matrix<double, 13, 20> J_ad;
    for (int i = 0; i < 13; ++i) J_ad.row(i) = xn(i).derivatives().transpose();
    Model::JacX Jx;
    Model::JacU Ju;
    Model::JacE Je;
    model.rk4Step(x, u, e, 0.05, &Jx, &Ju, &Je);
    EXPECT_TRUE(closeRelative(Jx, J_ad.leftCols<13>(), 1e-11));
    EXPECT_TRUE(closeRelative(Ju, J_ad.middleCols<4>(13), 1e-11));
    EXPECT_TRUE(closeRelative(Je, J_ad.rightCols<3>(), 1e-11));
  }
}

TEST(QuadrotorModel, ContinuousJacobiansAgreeWithCentralDifferences) {
  const Model model;
  Rng rng(5);
  for (int trial = 0; trial < 50; ++trial) {
    const State x = randomState(rng);
    const Input u = randomInput(rng);
    const Vec3 e = rng.normalVec3(1.0);
    Model::JacX A;
    Model::JacU B;
    Model::JacE E;
    model.derivativeJacobians(x, u, &A, &B, &E);
    const auto fx = [&](const State& xx) { return model.derivative(xx, u, e); };
    const auto fu = [&](const Input& uu) { return model.derivative(x, uu, e); };
    const auto fe = [&](const Vec3& ee) { return model.derivative(x, u, ee); };
    EXPECT_TRUE(closeRelative(A, (centralDifferences<decltype(fx), 13, 13>(fx, x, 1e-6)), 1e-6));
    EXPECT_TRUE(closeRelative(B, (centralDifferences<decltype(fu), 4, 13>(fu, u, 1e-6)), 1e-6));
    EXPECT_TRUE(closeRelative(E, (centralDifferences<decltype(fe), 3, 13>(fe, e, 1e-6)), 1e-6));
  }
}

TEST(QuadrotorModel, StepKeepsTheQuaternionUnit) {
  const Model model;
  Rng rng(9);
  State x = randomState(rng);
  for (int k = 0; k < 200; ++k) {
    const Input u = randomInput(rng);
    x = model.rk4Step(x, u, Vec3::Zero(), 0.05);
    ASSERT_NEAR(x.segment<4>(StateIndex::kQ).norm(), 1.0, 1e-14);
  }
}

}  // namespace
}  // namespace kinojgm
