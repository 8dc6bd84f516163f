// The capture pipeline on rendered images of the default simulated world, against the renderer's truth.

#include <gtest/gtest.h>

#include <numbers>

#include <opencv2/imgproc.hpp>
#include "calib/capture.hpp"
#include "calib/conic.hpp"
#include "calib/pose_plan.hpp"
#include "sim/scene_render.hpp"
#include "sim/sim_world.hpp"
#include "tests/support/rendered_world.hpp"

namespace handeye {
namespace {

class CaptureTest : public RenderedWorldTest {
 protected:
  static SimCapture render(const Eigen::Isometry3d& T_base_flange, std::uint64_t seed) {
    return render_capture(*world_, *renderer_, T_base_flange, seed);
  }

  static std::vector<PlannedPose> plan(int n = 18) {
    PosePlanOptions o;
    o.poses = n;
    return plan_poses(world_->T_base_target, world_->T_flange_sensor, world_->target, o, &world_->sensor);
  }

  // A plan made with a nominal X off by `miss_mm` across the laser plane, as before calibration.
  static std::vector<PlannedPose> plan_missing_by(double miss_mm, int n) {
    Eigen::Isometry3d nominal = world_->T_flange_sensor;
    nominal.translation() += world_->T_flange_sensor.linear() * Eigen::Vector3d(0.0, miss_mm, 0.0);
    PosePlanOptions o;
    o.poses = n;
    return plan_poses(world_->T_base_target, nominal, world_->target, o, &world_->sensor);
  }
};

TEST_F(CaptureTest, TrueCentrePassesWhereTheEllipseCentreFails) {
  // DESIGN.md section 4: the ellipse centre is 20-30 px from the image of the true centre, ~1.5 mm on the
  // target; the pipeline must land within 0.03 mm (median) while the naive answer misses by over 1 mm.
  const CapturePipeline pipeline(world_->sensor, world_->target, {});
  const auto poses = plan(8);
  std::vector<double> errors;
  for (size_t i = 0; i < poses.size(); ++i) {
    const SimCapture r = render(poses[i].flange.to_isometry(), 100 + 2 * i);
    const CaptureMeasurement m = pipeline.measure(r.laser_on, r.laser_off);
    ASSERT_TRUE(m.accepted()) << i << ": " << m.reason;
    errors.push_back((m.p_sensor - r.p_sensor).norm());
    const double offset_px = (m.ellipse_centre_px - r.centre_px).norm();
    EXPECT_GT(offset_px, 12.0) << i;
    EXPECT_LT(offset_px, 35.0) << i;
    EXPECT_GT((m.ellipse_p_sensor - r.p_sensor).norm(), 1.0) << i;  // the ellipse centre would fail
    EXPECT_LT((m.centre_px - r.centre_px).norm(), 0.1) << i;
    EXPECT_LT(m.edge_rms_px, 0.2);
    EXPECT_LT(m.miss_mm, 0.01);  // planned with the true X: the laser crosses the centre
  }
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.03);
  EXPECT_LT(*std::max_element(errors.begin(), errors.end()), 0.05);
}

TEST_F(CaptureTest, UntiltedViewPicksThePlateNotItsMirrorSection) {
  // Sensor straight down the plate normal (no tilt about Y_L): both circular sections of the conic then
  // contain the stripe line, and only the circle's radius tells the plate from its mirror image. The
  // wrong one put the centre 1.3 mm off the laser plane and 3.3 mm deeper.
  const CapturePipeline pipeline(world_->sensor, world_->target, {});
  for (const double alpha_deg : {0.0, 2.0}) {
    const Eigen::Isometry3d T =
        pose_for(world_->T_base_target, world_->T_flange_sensor, {0.0, 0.0, 80.0},
                 10.0 * std::numbers::pi / 180.0, alpha_deg * std::numbers::pi / 180.0, 0.0);
    const SimCapture c = render(T, 31);
    const CaptureMeasurement m = pipeline.measure(c.laser_on, c.laser_off);
    ASSERT_TRUE(m.accepted()) << "alpha " << alpha_deg << ": " << m.reason;
    EXPECT_LT((m.p_sensor - c.p_sensor).norm(), 0.01) << "alpha " << alpha_deg;
  }
}

TEST_F(CaptureTest, LaserMissIsMeasuredAsYL) {
  // Plan with a nominal X 0.6 mm off across the laser plane: the laser misses the centre, and the
  // pipeline reports where the centre really is, y_L included.
  const auto poses = plan_missing_by(0.6, 3);
  const CapturePipeline pipeline(world_->sensor, world_->target, {});
  for (size_t i = 0; i < poses.size(); ++i) {
    const SimCapture r = render(poses[i].flange.to_isometry(), 300 + 2 * i);
    ASSERT_GT(std::abs(r.p_sensor.y()), 0.5);
    const CaptureMeasurement m = pipeline.measure(r.laser_on, r.laser_off);
    ASSERT_TRUE(m.accepted()) << m.reason;
    EXPECT_LT((m.p_sensor - r.p_sensor).norm(), 0.05) << i;
    EXPECT_NEAR(m.miss_mm, std::abs(r.p_sensor.y()), 0.05);
    EXPECT_GT(m.miss_px, 3.0);
  }
}

TEST_F(CaptureTest, MissBeyondTheLimitIsRejectedWithTheReason) {
  const auto poses = plan_missing_by(2.0, 4);
  const SimCapture r = render(poses[0].flange.to_isometry(), 400);
  const CaptureMeasurement m =
      CapturePipeline(world_->sensor, world_->target, {}).measure(r.laser_on, r.laser_off);
  EXPECT_FALSE(m.accepted());
  EXPECT_NE(m.reason.find("the laser misses the centre by 2.0"), std::string::npos) << m.reason;
}

TEST_F(CaptureTest, SixteenBitImages) {
  const auto poses = plan(4);
  const SimCapture r = render_capture(*world_, *renderer_, poses[1].flange.to_isometry(), 500, 16);
  ASSERT_EQ(r.laser_on.depth(), CV_16U);
  const CaptureMeasurement m =
      CapturePipeline(world_->sensor, world_->target, {}).measure(r.laser_on, r.laser_off);
  ASSERT_TRUE(m.accepted()) << m.reason;
  EXPECT_LT((m.p_sensor - r.p_sensor).norm(), 0.03);
}

TEST_F(CaptureTest, ShadowAndBorderClutter) {
  const auto poses = plan(4);
  SimCapture r = render(poses[2].flange.to_isometry(), 600);
  // A shadow over a quarter of the frame and dark and bright clutter along the border.
  for (cv::Mat* img : {&r.laser_on, &r.laser_off}) {
    cv::Mat quarter = (*img)(cv::Rect(0, 0, img->cols / 2, img->rows / 2));
    quarter.convertTo(quarter, -1, 0.6);
    cv::rectangle(*img, cv::Rect(0, img->rows - 60, 300, 60), cv::Scalar(5), cv::FILLED);
    cv::circle(*img, {img->cols - 40, 60}, 35, cv::Scalar(0), cv::FILLED);
    cv::rectangle(*img, cv::Rect(img->cols - 200, img->rows - 30, 200, 30), cv::Scalar(255), cv::FILLED);
  }
  const CaptureMeasurement m =
      CapturePipeline(world_->sensor, world_->target, {}).measure(r.laser_on, r.laser_off);
  ASSERT_TRUE(m.accepted()) << m.reason;
  EXPECT_LT((m.p_sensor - r.p_sensor).norm(), 0.05);
}

TEST_F(CaptureTest, ClearReasonsForBadCaptures) {
  const CapturePipeline pipeline(world_->sensor, world_->target, {});
  const auto poses = plan(4);
  const SimCapture r = render(poses[0].flange.to_isometry(), 700);
  // Laser never switched on: both images without stripe.
  CaptureMeasurement m = pipeline.measure(r.laser_off, r.laser_off);
  EXPECT_FALSE(m.accepted());
  EXPECT_NE(m.reason.find("laser stripe"), std::string::npos) << m.reason;
  // No target in view.
  const cv::Mat grey(r.laser_on.size(), CV_8UC1, cv::Scalar(40));
  m = pipeline.measure(grey, grey);
  EXPECT_FALSE(m.accepted());
  EXPECT_EQ(m.reason, "no circle found in the laser-off image");
  // Wrong size or type.
  m = pipeline.measure(cv::Mat(10, 10, CV_8UC1), r.laser_off);
  EXPECT_NE(m.reason.find("1280x1024"), std::string::npos) << m.reason;
  m = pipeline.measure(cv::Mat(r.laser_on.size(), CV_8UC3), r.laser_off);
  EXPECT_NE(m.reason.find("single-channel"), std::string::npos) << m.reason;
}

}  // namespace
}  // namespace handeye
