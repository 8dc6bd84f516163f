// The solver against independent truth: synthetic scenes with known X, the paper's Table 2 with the
// figures DESIGN.md measured on it, degenerate data, and a Monte Carlo check of the reported covariance.

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <sstream>

#include "calib/points_csv.hpp"
#include "calib/solve.hpp"
#include "calib/solve_detail.hpp"
#include "calib/verify.hpp"
#include "tests/support/synthetic.hpp"
#include "tests/support/test_paths.hpp"

namespace handeye {
namespace {

using testing::make_scene;
using testing::rotation_difference;
using testing::SceneOptions;

constexpr double kDeg = 180.0 / std::numbers::pi;

std::vector<Observation> table2() {
  std::ifstream in(testing::kTestData + "/paper_table2.csv");
  std::stringstream text;
  text << in.rdbuf();
  auto r = parse_points_csv(text.str(), "paper_table2.csv");
  EXPECT_TRUE(r);
  return *r;
}

SolveReport solve_ok(const std::vector<Observation>& obs, const SolveOptions& options = {}) {
  auto r = solve(obs, options);
  EXPECT_TRUE(r) << r.error().message;
  return r ? *r : SolveReport{};
}

std::string solve_error(const std::vector<Observation>& obs, const SolveOptions& options = {}) {
  auto r = solve(obs, options);
  EXPECT_FALSE(r) << "expected an error, got " << (r ? r->brief() : "");
  return r ? std::string() : r.error().message;
}

Eigen::Matrix4d perturbed(const Eigen::Matrix4d& T, const Eigen::Vector<double, 6>& d) {
  Eigen::Isometry3d X(T);
  X.linear() =
      Eigen::AngleAxisd(d.head<3>().norm(), d.head<3>().normalized()).toRotationMatrix() * X.linear();
  X.translation() += d.tail<3>();
  return X.matrix();
}

SolveOptions with_method(SolveMethod m) {
  SolveOptions o;
  o.method = m;
  return o;
}

// --- exact data ------------------------------------------------------------------------------------------

TEST(Solve, ExactDataGivesXExactly) {
  SceneOptions so;
  so.geometry_seed = 7;
  const auto scene = make_scene(so);
  for (SolveMethod m : {SolveMethod::ml, SolveMethod::linear}) {
    SCOPED_TRACE(std::string(to_string(m)));
    const SolveReport r = solve_ok(scene.observations, with_method(m));
    EXPECT_LT((r.T_flange_sensor_rigid.translation() - scene.T_flange_sensor.translation()).norm(), 1e-6);
    EXPECT_LT(rotation_difference(r.T_flange_sensor_rigid.linear(), scene.T_flange_sensor.linear()).norm(),
              1e-9);
    EXPECT_LT((r.fixed_points_base[0] - scene.fixed_points_base[0]).norm(), 1e-6);
    EXPECT_LT(r.K_mm, 1e-6);
    for (const auto& c : r.captures) {
      EXPECT_LT(c.residual_mm.norm(), 1e-6);
      EXPECT_FALSE(c.outlier) << c.id;
    }
    EXPECT_LT(r.orthonormality_error, 1e-12);
  }
}

// Verification against the scene's own truth: exact data map every capture onto the fixed point; a
// point measured 0.3 mm off in one capture is that capture's deviation, and K is its share (eq. 16).
TEST(Verify, ExactDataMeetAtTheFixedPointAndOneBadCaptureShows) {
  testing::SceneOptions so;
  so.captures = 16;
  testing::Scene scene = testing::make_scene(so);
  auto r = verify(scene.observations, scene.T_flange_sensor);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT((r->mean_base - scene.fixed_points_base[0]).norm(), 1e-9);
  EXPECT_LT(r->K_mm, 1e-9);
  scene.observations[3].p_sensor.x() += 0.3;
  r = verify(scene.observations, scene.T_flange_sensor);
  ASSERT_TRUE(r);
  // One point 0.3 mm off moves the mean by 0.3/16 and lies 0.3 * 15/16 from it.
  EXPECT_NEAR(r->max_deviation_mm, 0.3 * 15.0 / 16.0, 1e-9);
  const double sum_sq = 0.3 * 0.3 * (15.0 / 16.0) * (15.0 / 16.0) + 15.0 * (0.3 / 16.0) * (0.3 / 16.0);
  EXPECT_NEAR(r->K_mm, std::sqrt(sum_sq / 15.0), 1e-9);
  EXPECT_EQ(verify_json(*r)["points_base"].size(), 16u);
  scene.observations[5].target = 1;
  EXPECT_FALSE(verify(scene.observations, scene.T_flange_sensor));
  EXPECT_FALSE(verify({scene.observations[0]}, scene.T_flange_sensor));
}

TEST(Solve, ToolIsTheEpsonFormOfX) {
  const auto scene = make_scene({});
  const SolveReport r = solve_ok(scene.observations);
  EXPECT_LT((r.tool.to_isometry().matrix() - r.T_flange_sensor).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(r.quaternion().norm(), 1.0, 1e-12);
  EXPECT_LT((r.quaternion().toRotationMatrix() - r.T_flange_sensor_rigid.linear()).norm(), 1e-12);
}

TEST(Solve, SeveralTargetsEachWithItsOwnFixedPoint) {
  SceneOptions so;
  so.targets = 3;
  so.captures = 15;
  const auto scene = make_scene(so);
  const SolveReport r = solve_ok(scene.observations);
  ASSERT_EQ(r.fixed_points_base.size(), 3u);
  for (int k = 0; k < 3; ++k) EXPECT_LT((r.fixed_points_base[k] - scene.fixed_points_base[k]).norm(), 1e-6);
  EXPECT_LT((r.T_flange_sensor_rigid.translation() - scene.T_flange_sensor.translation()).norm(), 1e-6);
}

TEST(Solve, MeasuredYIsUsed) {
  // Points off the laser plane (a small laser miss measured by the image pipeline) are exact too.
  SceneOptions so;
  const auto clean = make_scene(so);
  auto obs = clean.observations;
  for (size_t i = 0; i < obs.size(); ++i) {
    const Eigen::Vector3d shift(0.0, (i % 3 == 0 ? 0.8 : -0.5), 0.0);
    // Move the flange so that the same fixed point is seen at p + shift.
    Eigen::Isometry3d T = obs[i].pose.to_isometry();
    T.translation() -= T.linear() * clean.T_flange_sensor.linear() * shift;
    obs[i].pose = EpsonPose::from_isometry(T);
    obs[i].p_sensor += shift;
  }
  const SolveReport r = solve_ok(obs);
  EXPECT_LT((r.T_flange_sensor_rigid.translation() - clean.T_flange_sensor.translation()).norm(), 1e-6);
}

// --- the paper's Table 2 ------------------------------------------------------------------------------

TEST(SolveTable2, MlReachesTheRigidOptimum) {
  // DESIGN.md: no rigid X does better than K = 1.0486 mm on Table 2.
  const auto obs = table2();
  const SolveReport r = solve_ok(obs);
  EXPECT_NEAR(r.K_mm, 1.0486, 0.0005);
  EXPECT_NEAR(repeatability_K(obs, r.T_flange_sensor), r.K_mm, 1e-12);
  // And it is a minimum: every small move of X in the tangent space makes K larger (independent of Ceres).
  for (int axis = 0; axis < 6; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      Eigen::Vector<double, 6> d = Eigen::Vector<double, 6>::Zero();
      d(axis) = sign * (axis < 3 ? 1e-3 : 1e-2);  // 0.06 deg or 0.01 mm
      EXPECT_GT(repeatability_K(obs, perturbed(r.T_flange_sensor, d)), r.K_mm) << "axis " << axis;
    }
  }
  EXPECT_EQ(r.used_count(), 18);
}

TEST(SolveTable2, PaperMethodReproducesEq14) {
  // DESIGN.md: the 12-unknown system of eq. 14 on Table 2 gives t = (18.13, -30.70, 329.02) mm.
  const SolveReport r = solve_ok(table2(), with_method(SolveMethod::paper));
  const Eigen::Vector3d t = r.T_flange_sensor.block<3, 1>(0, 3);
  EXPECT_NEAR(t.x(), 18.13, 0.005);
  EXPECT_NEAR(t.y(), -30.70, 0.005);
  EXPECT_NEAR(t.z(), 329.02, 0.005);
  EXPECT_GT(r.orthonormality_error, 0.5);  // not a rotation
  bool rank_warning = false;
  for (const auto& w : r.warnings) rank_warning |= w.find("rank 9 of 12") != std::string::npos;
  EXPECT_TRUE(rank_warning);
}

TEST(SolveTable2, PublishedEq15ScattersTheFixedPoint) {
  // DESIGN.md: the published matrix (eq. 15, printed as H_LT but solved as [r1 r2 r3 t] of eq. 12, i.e. as
  // X) gives K = 19.5 mm on Table 2: its 2nd and 3rd columns are almost parallel.
  Eigen::Matrix4d eq15;
  eq15 << 0.9973, -0.0275, -0.0296, -8.2886,  //
      -0.0668, -0.1147, 0.0038, -34.6238,     //
      0.0283, 0.9930, 0.9996, 299.6681,       //
      0, 0, 0, 1;
  EXPECT_NEAR(repeatability_K(table2(), eq15), 19.5, 0.05);
}

TEST(SolveTable2, PaperMethodIsWorseThanTheRigidOptimum) {
  // DESIGN.md: the unconstrained linear solve (eq. 14) gives K = 1.063 mm with a non-orthonormal matrix.
  const SolveReport paper = solve_ok(table2(), with_method(SolveMethod::paper));
  EXPECT_NEAR(paper.K_mm, 1.063, 0.0005);
  const SolveReport linear = solve_ok(table2(), with_method(SolveMethod::linear));
  EXPECT_GT(linear.K_mm, 1.0486);  // rigid, so no better than the optimum
  EXPECT_LT(linear.orthonormality_error, 1e-12);
}

TEST(SolveTable2, ReportsWhatTheDataShow) {
  const SolveReport r = solve_ok(table2());
  // The fixed point spans under 6 mm along x_L, and the rotation about the sensor's view axis is weak.
  bool clustered = false, weak = false;
  for (const auto& w : r.warnings) {
    clustered |= w.find("along x_L") != std::string::npos;
    weak |= w.find("weakly determined") != std::string::npos;
  }
  EXPECT_TRUE(clustered);
  EXPECT_TRUE(weak);
  EXPECT_NEAR(r.observability.p_sensor_max.x() - r.observability.p_sensor_min.x(), 3.7068 + 1.9219, 1e-9);
  EXPECT_GT(r.std_rotation_deg.maxCoeff(), 1.0);
  const std::string text = r.full();
  EXPECT_NE(text.find("K (eq. 16): 1.048"), std::string::npos) << text;
}

// --- errors ---------------------------------------------------------------------------------------------

TEST(SolveErrors, TooFewCaptures) {
  SceneOptions so;
  so.captures = 3;
  EXPECT_EQ(solve_error(make_scene(so).observations), "3 captures used; the solve needs at least 4");
  so.captures = 5;
  SolveOptions o;
  o.exclude = {"0001", "0002"};
  EXPECT_EQ(solve_error(make_scene(so).observations, o), "3 captures used; the solve needs at least 4");
}

TEST(SolveErrors, RotationsAboutOneAxisLeaveXUndetermined) {
  SceneOptions so;
  so.tilt_deg = 0.0;  // every sensor orientation differs only by a turn about the target normal
  for (SolveMethod m : {SolveMethod::ml, SolveMethod::linear}) {
    const std::string e = solve_error(make_scene(so).observations, with_method(m));
    EXPECT_NE(e.find("do not determine X"), std::string::npos) << e;
  }
}

TEST(SolveErrors, AlmostOneAxisIsUndeterminedToo) {
  // Noise in the reported poses breaks exact singularity; the ratio test still catches it.
  SceneOptions so;
  so.tilt_deg = 0.0;
  so.robot_noise_deg = 0.005;
  so.robot_noise_mm = 0.02;
  EXPECT_NE(solve_error(make_scene(so).observations).find("do not determine X"), std::string::npos);
}

TEST(SolveErrors, BadIdsAndTargets) {
  auto obs = make_scene({}).observations;
  SolveOptions o;
  o.exclude = {"nope"};
  EXPECT_EQ(solve_error(obs, o), "excluded capture id 'nope' is not in the data");
  auto dup = obs;
  dup[3].id = dup[1].id;
  EXPECT_EQ(solve_error(dup), "capture id '0002' appears twice");
  auto gap = obs;
  gap[0].target = 2;  // targets 0 and 2, none with 1
  EXPECT_NE(solve_error(gap).find("target 1 has 0 used captures"), std::string::npos);
  auto nan = obs;
  nan[2].p_sensor.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(solve_error(nan), "capture '0003' has a value that is not a finite number");
}

TEST(SolveErrors, BadOptions) {
  SolveOptions o;
  o.loss_scale_mm = -1;
  EXPECT_FALSE(o.validate());
  EXPECT_NE(solve_error(make_scene({}).observations, o).find("loss_scale_mm"), std::string::npos);
}

// --- noise, outliers, covariance -----------------------------------------------------------------------

TEST(SolveNoise, ExcludedCaptureIsReportedButNotUsed) {
  SceneOptions so;
  so.sensor_noise_mm = 0.05;
  auto obs = make_scene(so).observations;
  SolveOptions o;
  o.exclude = {"0005"};
  const SolveReport with_exclusion = solve_ok(obs, o);
  auto fewer = obs;
  fewer.erase(fewer.begin() + 4);
  const SolveReport without = solve_ok(fewer);
  EXPECT_FALSE(with_exclusion.captures[4].used);
  EXPECT_EQ(with_exclusion.used_count(), 17);
  EXPECT_LT((with_exclusion.T_flange_sensor - without.T_flange_sensor).cwiseAbs().maxCoeff(), 1e-9);
  // Its residual is the one the result predicts for it.
  const Eigen::Vector3d expected =
      obs[4].pose.to_isometry() * (with_exclusion.T_flange_sensor_rigid * obs[4].p_sensor) -
      with_exclusion.fixed_points_base[0];
  EXPECT_LT((with_exclusion.captures[4].residual_mm - expected).norm(), 1e-9);
}

TEST(SolveNoise, GrossErrorIsFlaggedAndHuberResistsIt) {
  SceneOptions so;
  so.sensor_noise_mm = 0.03;
  so.robot_noise_mm = 0.02;
  so.robot_noise_deg = 0.005;
  so.captures = 24;
  auto scene = make_scene(so);
  scene.observations[6].p_sensor.x() += 3.0;  // a mis-detected circle centre
  const SolveReport huber = solve_ok(scene.observations);
  int flagged = 0;
  for (const auto& c : huber.captures) flagged += c.outlier;
  EXPECT_EQ(flagged, 1);
  EXPECT_TRUE(huber.captures[6].outlier);
  SolveOptions squared;
  squared.loss = LossKind::squared;
  const SolveReport plain = solve_ok(scene.observations, squared);
  const auto err = [&](const SolveReport& r) {
    return (r.T_flange_sensor_rigid.translation() - scene.T_flange_sensor.translation()).norm();
  };
  EXPECT_LT(err(huber), err(plain));
}

TEST(SolveNoise, RealisticNoiseMeetsTheDesignAccuracy) {
  // DESIGN.md section 3: robot noise 0.02 mm / 0.005 deg, 18 poses, point spread over the laser plane:
  // rotation error about 0.08 deg. Over 50 scenes the RMS error must be of that order, not worse.
  double sum_rot = 0.0, sum_trans = 0.0;
  const int trials = 50;
  for (int s = 0; s < trials; ++s) {
    SceneOptions so;
    so.robot_noise_mm = 0.02;
    so.robot_noise_deg = 0.005;
    so.sensor_noise_mm = 0.01;
    so.geometry_seed = 100 + s;
    so.noise_seed = 200 + s;
    const auto scene = make_scene(so);
    const SolveReport r = solve_ok(scene.observations);
    sum_rot +=
        rotation_difference(r.T_flange_sensor_rigid.linear(), scene.T_flange_sensor.linear()).squaredNorm();
    sum_trans += (r.T_flange_sensor_rigid.translation() - scene.T_flange_sensor.translation()).squaredNorm();
  }
  const double rms_rot_deg = std::sqrt(sum_rot / trials) * kDeg, rms_trans = std::sqrt(sum_trans / trials);
  RecordProperty("rms_rotation_error_deg", std::to_string(rms_rot_deg));
  RecordProperty("rms_translation_error_mm", std::to_string(rms_trans));
  EXPECT_LT(rms_rot_deg, 0.12);
  EXPECT_LT(rms_trans, 0.2);
}

TEST(SolveNoise, ClusteredPointsDetermineXWorseThanSpreadOnes) {
  // DESIGN.md section 3: with the point clustered as in the paper the rotation error is ~4x larger.
  SceneOptions spread, clustered;
  clustered.x_half_range_mm = 4.0;
  clustered.z_min_mm = 68.0;
  clustered.z_max_mm = 90.0;
  for (auto* so : {&spread, &clustered}) {
    so->robot_noise_mm = 0.02;
    so->robot_noise_deg = 0.005;
  }
  const SolveReport a = solve_ok(make_scene(spread).observations);
  const SolveReport b = solve_ok(make_scene(clustered).observations);
  EXPECT_GT(b.observability.condition_number, 2.0 * a.observability.condition_number);
  EXPECT_GT(b.std_rotation_deg.norm(), 2.0 * a.std_rotation_deg.norm());
}

TEST(SolveNoise, CovarianceMatchesTheErrorStatistics) {
  // Isotropic sensor noise is what the residual model assumes; then the reported standard deviations must
  // match the spread of the errors over repeated noise draws on the same poses.
  const std::uint64_t seed = 4242;
  SCOPED_TRACE(::testing::Message() << "noise seeds from " << seed);
  const int trials = 300;
  Eigen::Vector<double, 6> sum_sq_err = Eigen::Vector<double, 6>::Zero(), sum_var = sum_sq_err;
  for (int t = 0; t < trials; ++t) {
    SceneOptions so;
    so.sensor_noise_mm = 0.05;
    so.sensor_noise_3d = true;
    so.noise_seed = seed + t;
    const auto scene = make_scene(so);
    const SolveReport r = solve_ok(scene.observations);
    Eigen::Vector<double, 6> e;
    e << rotation_difference(r.T_flange_sensor_rigid.linear(), scene.T_flange_sensor.linear()),
        r.T_flange_sensor_rigid.translation() - scene.T_flange_sensor.translation();
    sum_sq_err += e.cwiseAbs2();
    sum_var += r.covariance.diagonal();
  }
  const Eigen::Vector<double, 6> ratio = (sum_sq_err.array() / sum_var.array()).sqrt();
  // 300 draws estimate a standard deviation to about 4 % (1 sigma); allow 15 %.
  for (int i = 0; i < 6; ++i)
    EXPECT_NEAR(ratio(i), 1.0, 0.15) << "component " << i << "\n" << ratio.transpose();
}

// --- the analytic Jacobian against finite differences ------------------------------------------------

TEST(SolveDetail, JacobianMatchesFiniteDifferences) {
  SceneOptions so;
  so.targets = 2;
  so.captures = 6;
  const auto scene = make_scene(so);
  std::vector<detail::Capture> caps;
  for (const auto& o : scene.observations) caps.push_back({o.pose.to_isometry(), o.p_sensor, o.target});
  const Eigen::Isometry3d X = testing::reference_T_flange_sensor();
  const std::vector<Eigen::Vector3d> q = scene.fixed_points_base;
  auto stacked = [&](const Eigen::VectorXd& d) {
    Eigen::Isometry3d Xd = X;
    const Eigen::Vector3d phi = d.head<3>();
    if (phi.norm() > 0) Xd.linear() = Eigen::AngleAxisd(phi.norm(), phi.normalized()) * X.linear();
    Xd.translation() += d.segment<3>(3);
    Eigen::VectorXd r(3 * caps.size());
    for (size_t i = 0; i < caps.size(); ++i)
      r.segment<3>(3 * i) = detail::point_base(caps[i], Xd.matrix()) -
                            (q[caps[i].target] + d.segment<3>(6 + 3 * caps[i].target));
    return r;
  };
  const Eigen::MatrixXd J = detail::jacobian(caps, 2, X, 1.0);
  const int params = 12;
  ASSERT_EQ(J.cols(), params);
  for (int j = 0; j < params; ++j) {
    const double h = 1e-6;
    Eigen::VectorXd dp = Eigen::VectorXd::Zero(params), dm = dp;
    dp(j) = h;
    dm(j) = -h;
    const Eigen::VectorXd col = (stacked(dp) - stacked(dm)) / (2 * h);
    EXPECT_LT((col - J.col(j)).cwiseAbs().maxCoeff(), 1e-5) << "column " << j;
  }
}

}  // namespace
}  // namespace handeye
