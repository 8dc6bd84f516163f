// EpsonPose against worked cases (hand-computed matrices), the gimbal lock, angle wrap, and round trips.

#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "core/epson_pose.hpp"

namespace handeye {
namespace {

Eigen::Matrix3d R_of(double u, double v, double w) {
  return EpsonPose{0, 0, 0, u, v, w}.to_isometry().linear();
}

void expect_matrix_near(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b, double tol = 1e-12) {
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), tol) << "\n" << a << "\nvs\n" << b;
}

TEST(EpsonPose, NinetyDegreesAboutEachAxis) {
  Eigen::Matrix3d Rz90, Ry90, Rx90;
  Rz90 << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // x -> y
  Ry90 << 0, 0, 1, 0, 1, 0, -1, 0, 0;  // z -> x
  Rx90 << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // y -> z
  expect_matrix_near(R_of(90, 0, 0), Rz90);
  expect_matrix_near(R_of(0, 90, 0), Ry90);
  expect_matrix_near(R_of(0, 0, 90), Rx90);
}

TEST(EpsonPose, OrderIsZThenYThenXOnMovingAxes) {
  // U = 90 then W = 90: Rz(90) * Rx(90) maps y to z (Rx), then z stays z (Rz): the image of y is +z;
  // the opposite order Rx(90) * Rz(90) would map y to -x then -x to -x.
  const Eigen::Matrix3d R = R_of(90, 0, 90);
  expect_matrix_near(R, Eigen::Matrix3d((Eigen::Matrix3d() << 0, 0, 1, 1, 0, 0, 0, 1, 0).finished()));
}

TEST(EpsonPose, TranslationIsThePosition) {
  const Eigen::Isometry3d T = EpsonPose{1.5, -2.0, 300.0, 10, 20, 30}.to_isometry();
  EXPECT_EQ(T.translation(), Eigen::Vector3d(1.5, -2.0, 300.0));
  // A point on the flange's z axis lands along the rotated z axis, offset by the position.
  const Eigen::Vector3d p = T * Eigen::Vector3d(0, 0, 10);
  EXPECT_NEAR((p - T.translation()).norm(), 10.0, 1e-12);
}

TEST(EpsonPose, WorkedCaseFromTable2Row1) {
  // Row 1 of the paper's Table 2: U = 89.621, V = 2.382, W = 171.804 deg. Computed by hand from
  // R = Rz(U) Ry(V) Rx(W) written out element by element (r12 = cU sV sW - sU cW, ...), with
  // cU = 0.0066147, sU = 0.9999781, cV = 0.9991359, sV = 0.0415618, cW = -0.9897862, sW = 0.1425598.
  const Eigen::Matrix3d R = R_of(89.621, 2.382, 171.804);
  Eigen::Matrix3d expected;
  expected << 0.006609, 0.989804, 0.142285,  //
      0.999114, -0.000622, -0.042079,        //
      -0.041562, 0.142437, -0.988931;
  expect_matrix_near(R, expected, 1e-6);
}

TEST(EpsonPose, WrapsAnglesToHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrap_deg(180.0), 180.0);
  EXPECT_DOUBLE_EQ(wrap_deg(-180.0), 180.0);
  EXPECT_DOUBLE_EQ(wrap_deg(190.0), -170.0);
  EXPECT_DOUBLE_EQ(wrap_deg(-190.0), 170.0);
  EXPECT_DOUBLE_EQ(wrap_deg(720.0 + 45.0), 45.0);
  EXPECT_DOUBLE_EQ(wrap_deg(0.0), 0.0);
}

TEST(EpsonPose, FromIsometryGivesCanonicalAngles) {
  // U = 200 is U = -160; a pose with V beyond 90 comes back with V in [-90, 90] and the same matrix.
  const EpsonPose p = EpsonPose::from_isometry(EpsonPose{0, 0, 0, 200, 30, -10}.to_isometry());
  EXPECT_NEAR(p.u_deg, -160.0, 1e-9);
  EXPECT_NEAR(p.v_deg, 30.0, 1e-9);
  EXPECT_NEAR(p.w_deg, -10.0, 1e-9);
  const EpsonPose q = EpsonPose::from_isometry(EpsonPose{0, 0, 0, 10, 120, 20}.to_isometry());
  EXPECT_LE(std::abs(q.v_deg), 90.0);
  expect_matrix_near(R_of(q.u_deg, q.v_deg, q.w_deg), R_of(10, 120, 20));
}

TEST(EpsonPose, GimbalLockKeepsTheRotation) {
  for (double v : {90.0, -90.0}) {
    for (double u : {-170.0, 0.0, 35.0}) {
      for (double w : {-60.0, 10.0, 179.0}) {
        const Eigen::Matrix3d R = R_of(u, v, w);
        const EpsonPose p = EpsonPose::from_isometry(EpsonPose{0, 0, 0, u, v, w}.to_isometry());
        EXPECT_DOUBLE_EQ(p.u_deg, 0.0);
        EXPECT_NEAR(p.v_deg, v, 1e-9);
        expect_matrix_near(R_of(p.u_deg, p.v_deg, p.w_deg), R, 1e-12);
      }
    }
  }
}

TEST(EpsonPose, RoundTripNearAndAwayFromTheLock) {
  const unsigned seed = 20261212;
  SCOPED_TRACE(testing::Message() << "seed " << seed);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> angle(-180.0, 180.0), pitch(-90.0, 90.0), pos(-1000.0, 1000.0);
  for (int i = 0; i < 2000; ++i) {
    // A quarter of the cases within 1e-6 .. 1e-1 deg of the lock.
    double v = pitch(rng);
    if (i % 4 == 0) v = (v > 0 ? 90.0 : -90.0) - std::copysign(std::pow(10.0, -1.0 - 5.0 * (i % 7) / 6.0), v);
    const EpsonPose in{pos(rng), pos(rng), pos(rng), angle(rng), v, angle(rng)};
    const Eigen::Isometry3d T = in.to_isometry();
    const EpsonPose out = EpsonPose::from_isometry(T);
    expect_matrix_near(out.to_isometry().linear(), T.linear(), 1e-12);
    EXPECT_NEAR(out.x_mm, in.x_mm, 0.0);
    for (double a : {out.u_deg, out.v_deg, out.w_deg}) {
      EXPECT_GT(a, -180.0);
      EXPECT_LE(a, 180.0);
    }
    if (std::abs(v) < 89.0) {  // away from the lock the angles themselves come back
      EXPECT_NEAR(out.u_deg, in.u_deg, 1e-9);
      EXPECT_NEAR(out.v_deg, in.v_deg, 1e-9);
      EXPECT_NEAR(out.w_deg, in.w_deg, 1e-9);
    }
  }
}

}  // namespace
}  // namespace handeye
