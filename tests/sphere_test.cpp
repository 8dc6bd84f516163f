// The sphere baseline (DESIGN.md 10) on rendered images of the default simulated world, against the
// renderer's truth: the arc fit, the centre off the laser plane on the side the image shows, the renderer's
// shadows and occlusion, and X solved from sphere captures.

#include <gtest/gtest.h>

#include <algorithm>
#include <numbers>
#include <random>

#include "calib/pose_plan.hpp"
#include "calib/solve.hpp"
#include "calib/sphere.hpp"
#include "sim/scene_render.hpp"
#include "sim/sim_world.hpp"
#include "tests/support/rendered_world.hpp"

namespace handeye {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

class SphereTest : public RenderedWorldTest {
 protected:
  static Eigen::Isometry3d T_sensor_sphere(const EpsonPose& flange) {
    return (flange.to_isometry() * world_->T_flange_sensor).inverse() * world_->T_base_sphere;
  }
  static std::pair<cv::Mat, cv::Mat> render(const EpsonPose& flange, std::uint64_t seed) {
    const Eigen::Isometry3d T_camera_sphere = world_->sensor.T_camera_laser * T_sensor_sphere(flange);
    return {renderer_->render(T_camera_sphere, world_->sphere, world_->light, true, seed),
            renderer_->render(T_camera_sphere, world_->sphere, world_->light, false, seed + 1)};
  }
  static std::vector<PlannedPose> plan(int n, int first = 0) {
    PosePlanOptions o;
    o.poses = n;
    o.first = first;
    return plan_sphere_poses(world_->T_base_sphere, world_->T_flange_sensor, world_->sphere, o,
                             world_->sensor);
  }
};

TEST(PlaneCircleTest, FitsAnArcThroughNoiseAndStrayPoints) {
  // A 100-degree arc of a circle of radius 11 about (3, 80), 0.02 mm noise, and 10 % stray points.
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::uniform_real_distribution<double> stray(-30.0, 30.0);
  std::vector<Eigen::Vector2d> points;
  for (int i = 0; i < 300; ++i) {
    const double a = (200.0 + 100.0 * i / 299.0) / kDeg;
    points.emplace_back(3.0 + 11.0 * std::cos(a) + noise(rng), 80.0 + 11.0 * std::sin(a) + noise(rng));
    if (i % 10 == 0) points.emplace_back(3.0 + stray(rng), 80.0 + stray(rng));
  }
  const auto fit = fit_plane_circle(points, 15.0, 0.15);
  ASSERT_TRUE(fit);
  EXPECT_NEAR(fit->centre.x(), 3.0, 0.02);
  EXPECT_NEAR(fit->centre.y(), 80.0, 0.02);
  EXPECT_NEAR(fit->radius, 11.0, 0.02);
  EXPECT_NEAR(fit->rms, 0.02, 0.005);
  EXPECT_NEAR(fit->arc_deg, 100.0, 1.0);
  EXPECT_GE(fit->inliers, 295);
  EXPECT_LE(fit->inliers, 305);  // the stray points are not in it
  EXPECT_FALSE(fit_plane_circle({{0, 0}, {1, 1}}, 15.0, 0.15));
  // A straight stripe (the laser on a flat post): no circle runs off to an unbounded radius.
  std::vector<Eigen::Vector2d> line;
  for (int i = 0; i < 200; ++i) line.emplace_back(-15.0 + 0.15 * i, 80.0 + noise(rng));
  const auto flat = fit_plane_circle(line, 15.0, 0.15);
  if (flat) {
    EXPECT_TRUE(std::isfinite(flat->radius) && flat->radius <= 1.05 * 15.0) << flat->radius;
    EXPECT_GE(flat->inliers, 3);
  }
}

TEST_F(SphereTest, StripeLiesWhereTheLaserLightsAndTheCameraSees) {
  // Every stripe point on the circle the laser plane cuts is on the part of the sphere facing the emitter
  // (the rest is in its own shadow) and facing the camera (the rest is hidden). (The extractor also
  // reports a noise ridge in some columns the stripe does not cross: those are far off the circle.)
  const LaserProfiler profiler(world_->sensor, StripeOptions{});
  const Eigen::Vector3d camera = world_->sensor.T_camera_laser.inverse().translation();
  const Eigen::Vector3d emitter = world_->light.laser_origin_mm;
  for (const PlannedPose& p : plan(6)) {
    const auto [on, off] = render(p.flange, 11);
    const Eigen::Vector3d c = T_sensor_sphere(p.flange).translation();
    const double r = std::sqrt(std::pow(world_->sphere.radius_mm(), 2) - c.y() * c.y());
    const auto points = profiler.points(profiler.pixels(on));
    ASSERT_GT(points.size(), 100u);
    int on_circle = 0;
    for (const Eigen::Vector3d& q : points) {
      if (std::abs((Eigen::Vector2d(q.x(), q.z()) - Eigen::Vector2d(c.x(), c.z())).norm() - r) > 0.1)
        continue;
      ++on_circle;
      const Eigen::Vector3d normal = (q - c).normalized();
      EXPECT_GT(normal.dot(emitter - q), -1e-6) << "lit from behind at x_L " << q.x() << " z_L " << q.z();
      EXPECT_GT(normal.dot(camera - q), -1e-6) << "seen through the sphere at x_L " << q.x();
    }
    EXPECT_GT(on_circle, 150);
  }
}

TEST_F(SphereTest, CentreFromTheArcOnTheSideTheImageShows) {
  // Issue 12's target: centre median error <= 0.12 mm on rendered data; the side is never wrong.
  const SpherePipeline pipeline(world_->sensor, world_->sphere, {});
  std::vector<double> errors;
  const auto poses = plan(16);
  for (size_t i = 0; i < poses.size(); ++i) {
    const auto [on, off] = render(poses[i].flange, 100 + 2 * i);
    const CaptureMeasurement m = pipeline.measure(on, off);
    const Eigen::Vector3d truth = T_sensor_sphere(poses[i].flange).translation();
    ASSERT_TRUE(m.accepted()) << "pose " << i << ": " << m.reason;
    EXPECT_NEAR(m.p_sensor.y(), truth.y(), 0.3) << "pose " << i;
    const double ratio = m.arc_radius_mm / world_->sphere.radius_mm();
    EXPECT_GT(ratio, 0.58);
    EXPECT_LT(ratio, 0.94);
    errors.push_back((m.p_sensor - truth).norm());
  }
  std::sort(errors.begin(), errors.end());
  EXPECT_LE(errors[errors.size() / 2], 0.12);
  EXPECT_LE(errors.back(), 0.5);
}

TEST_F(SphereTest, CapturesWithoutAnArcAreLeftOutWithTheReason) {
  const SpherePipeline pipeline(world_->sensor, world_->sphere, {});
  // The laser plane 16 mm from the centre: it misses the sphere (R = 15 mm), which the camera still sees.
  const Eigen::Isometry3d T =
      pose_for(world_->T_base_sphere, world_->T_flange_sensor, {0.0, 16.0, 80.0}, 0.0, 0.0, 0.0);
  const auto [on, off] = render(EpsonPose::from_isometry(T), 5);
  const CaptureMeasurement m = pipeline.measure(on, off);
  EXPECT_EQ(m.rejection, Rejection::few_stripe_points) << m.reason;
  EXPECT_FALSE(m.reason.empty());
  // A short arc: demand more than the arc spans.
  CaptureOptions strict;
  strict.min_arc_deg = 300.0;
  const auto [on2, off2] = render(plan(1).front().flange, 9);
  EXPECT_EQ(SpherePipeline(world_->sensor, world_->sphere, strict).measure(on2, off2).rejection,
            Rejection::short_arc);
  EXPECT_EQ(pipeline.measure(cv::Mat(), off2).rejection, Rejection::bad_image);
  // The centre on the camera's side: what arc shows is seen past the sphere's edge.
  const double camera_side = world_->sensor.T_camera_laser.inverse().translation().y() > 0 ? 1.0 : -1.0;
  for (double r_over_R : {0.75, 0.9}) {
    const double h = world_->sphere.radius_mm() * std::sqrt(1.0 - r_over_R * r_over_R);
    const Eigen::Isometry3d near = pose_for(world_->T_base_sphere, world_->T_flange_sensor,
                                            {0.0, camera_side * h, 80.0}, 0.3, 0.05, 0.0);
    const auto [on3, off3] = render(EpsonPose::from_isometry(near), 13);
    const CaptureMeasurement hidden = pipeline.measure(on3, off3);
    EXPECT_FALSE(hidden.accepted()) << "r/R " << r_over_R;
    EXPECT_FALSE(hidden.reason.empty());
  }
}

TEST_F(SphereTest, SolvesXFromSphereCaptures) {
  // Issue 12's target: X within 0.35 mm / 0.3 deg from rendered sphere captures (exact flange poses here;
  // the robot's noise is the daemon tests').
  const SpherePipeline pipeline(world_->sensor, world_->sphere, {});
  std::vector<Observation> observations;
  const auto poses = plan(18);
  for (size_t i = 0; i < poses.size(); ++i) {
    const auto [on, off] = render(poses[i].flange, 300 + 2 * i);
    const CaptureMeasurement m = pipeline.measure(on, off);
    ASSERT_TRUE(m.accepted()) << m.reason;
    observations.push_back({std::to_string(i), poses[i].flange, m.p_sensor, 0});
  }
  const auto report = solve(observations);
  ASSERT_TRUE(report) << report.error().message;
  const Eigen::Isometry3d& X = report->T_flange_sensor_rigid;
  EXPECT_LT((X.translation() - world_->T_flange_sensor.translation()).norm(), 0.35);
  EXPECT_LT(Eigen::AngleAxisd(X.linear() * world_->T_flange_sensor.linear().transpose()).angle() * kDeg, 0.3);
  EXPECT_LT((report->fixed_points_base.front() - world_->T_base_sphere.translation()).norm(), 0.35);
}

}  // namespace
}  // namespace handeye
