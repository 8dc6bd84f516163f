// The live image's overlays on rendered frames of the default simulated world: each test decodes the JPEG
// and looks for the marks where the world's geometry (not the pipeline) puts them.

#include <gtest/gtest.h>

#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/pose_plan.hpp"
#include "daemon/overlay.hpp"
#include "sim/scene_render.hpp"
#include "sim/sim_world.hpp"
#include "tests/support/rendered_world.hpp"

namespace handeye {
namespace {

// A pixel of an overlay's colour, after JPEG: each channel the colour has at 255 bright, each at 0 dark.
bool looks_like(const cv::Vec3b& px, const cv::Scalar& colour) {
  for (int c = 0; c < 3; ++c)
    if (colour[c] > 128 ? px[c] < 150 : px[c] > 110) return false;
  return true;
}

// Some pixel within r of p has the colour.
bool marked_near(const cv::Mat& bgr, const Eigen::Vector2d& p, const cv::Scalar& colour, int r) {
  const int x0 = static_cast<int>(std::lround(p.x())), y0 = static_cast<int>(std::lround(p.y()));
  for (int y = y0 - r; y <= y0 + r; ++y)
    for (int x = x0 - r; x <= x0 + r; ++x)
      if (x >= 0 && y >= 0 && x < bgr.cols && y < bgr.rows && looks_like(bgr.at<cv::Vec3b>(y, x), colour))
        return true;
  return false;
}

// A ring mark centred on p: its colour on every side at the ring's radius, and not at p itself.
bool ringed(const cv::Mat& bgr, const Eigen::Vector2d& p, const cv::Scalar& colour) {
  constexpr double kRadius = 7.0;  // the overlay's rings at 1280 px
  for (const Eigen::Vector2d& d :
       {Eigen::Vector2d(1, 0), Eigen::Vector2d(-1, 0), Eigen::Vector2d(0, 1), Eigen::Vector2d(0, -1)})
    if (!marked_near(bgr, p + kRadius * d, colour, 2)) return false;
  return !marked_near(bgr, p, colour, 2);
}

cv::Mat decode(const std::string& jpeg) {
  return cv::imdecode(cv::Mat(1, static_cast<int>(jpeg.size()), CV_8UC1, const_cast<char*>(jpeg.data())),
                      cv::IMREAD_COLOR);
}

// The caption's band: the top rows, darkened whatever the frame shows.
double band_difference(const cv::Mat& decoded, const cv::Mat& raw8) {
  constexpr int kRows = 40;
  cv::Mat grey;
  cv::cvtColor(decoded, grey, cv::COLOR_BGR2GRAY);
  return cv::norm(grey.rowRange(0, kRows), raw8.rowRange(0, kRows), cv::NORM_L1) / (kRows * raw8.cols);
}

class OverlayTest : public RenderedWorldTest {
 protected:
  static OverlaySetup setup() {
    return {world_->sensor, world_->target, world_->chessboard, world_->sphere, world_->gauge, {}, {}};
  }
  // Where `T_base_x` stands in the camera frame with the flange exactly at T_base_flange.
  static Eigen::Isometry3d in_camera(const Eigen::Isometry3d& T_base_flange,
                                     const Eigen::Isometry3d& T_base_x) {
    return world_->sensor.T_camera_laser * ((T_base_flange * world_->T_flange_sensor).inverse() * T_base_x);
  }
  static Eigen::Isometry3d circle_pose(int k) {
    PosePlanOptions o;
    o.poses = 4;
    return plan_poses(world_->T_base_target, world_->T_flange_sensor, world_->target, o, &world_->sensor)[k]
        .flange.to_isometry();
  }
  static std::string draw(const cv::Mat& image, const FrameMeasurement& m) {
    return render_overlay(image, world_->sensor, m, {"idle | live | test", findings(m)});
  }
};

// The true centre's mark where the circle's centre projects, the ellipse's centre (20-30 px away,
// DESIGN.md 4) marked apart from it, the ellipse through the images of the circle's edge, and the stripe
// where the laser plane meets the plate.
TEST_F(OverlayTest, CircleMarksLieWhereTheWorldPutsThem) {
  const Eigen::Isometry3d T = circle_pose(1);
  const SimCapture c = render_capture(*world_, *renderer_, T, 11);
  const FrameMeasurement m = measure_frame(setup(), TargetKind::circle, c.laser_on, c.laser_off);
  ASSERT_TRUE(m.capture && m.capture->accepted()) << findings(m);
  const cv::Mat img = decode(draw(c.laser_on, m));
  ASSERT_EQ(img.size(), c.laser_on.size());

  EXPECT_TRUE(marked_near(img, c.centre_px, overlay_colour::point, 1));
  const Eigen::Vector2d ellipse_centre = m.capture->ellipse_centre_px;
  ASSERT_GT((ellipse_centre - c.centre_px).norm(), 12.0);
  EXPECT_TRUE(marked_near(img, ellipse_centre, overlay_colour::fit, 1));
  EXPECT_FALSE(marked_near(img, ellipse_centre, overlay_colour::point, 2));

  const Eigen::Isometry3d T_camera_target = in_camera(T, world_->T_base_target);
  const double r = world_->target.radius_mm();
  for (int k = 0; k < 24; ++k) {
    const double t = 2.0 * std::numbers::pi * k / 24;
    const auto at = [&](double radius) {
      return *world_->sensor.project(T_camera_target *
                                     Eigen::Vector3d(radius * std::cos(t), radius * std::sin(t), 0));
    };
    EXPECT_TRUE(marked_near(img, at(r), overlay_colour::fit, 2)) << "edge point " << k;
    EXPECT_FALSE(marked_near(img, at(0.85 * r), overlay_colour::fit, 2)) << "inside, " << k;
    EXPECT_FALSE(marked_near(img, at(1.15 * r), overlay_colour::fit, 2)) << "outside, " << k;
  }

  // The plate's line on the laser plane: points (x_L, 0, z_L) of the plate z_G = 0, on white.
  const Eigen::Isometry3d T_laser_target = world_->sensor.T_camera_laser.inverse() * T_camera_target;
  const Eigen::Vector3d n = T_laser_target.linear().col(2), o = T_laser_target.translation();
  int on_white = 0, marked = 0;
  for (double x = -30.0; x <= 30.0; x += 0.5) {
    const Eigen::Vector3d p(x, 0.0, (n.dot(o) - n.x() * x) / n.z());
    const Eigen::Vector3d p_target = T_laser_target.inverse() * p;
    const auto px = world_->sensor.pixel_of(p);
    if (p_target.head<2>().norm() < r + 3.0 || !px || px->x() < 5 || px->x() > img.cols - 5) continue;
    ++on_white;
    marked += marked_near(img, *px, overlay_colour::stripe, 2);
  }
  ASSERT_GT(on_white, 30);
  EXPECT_GE(marked, on_white * 9 / 10);  // the guide lines break the stripe

  EXPECT_NE(findings(m).find("miss 0.0"), std::string::npos) << findings(m);
  EXPECT_GT(band_difference(img, c.laser_on), 20.0);
}

// A live grab is one frame with the laser as it is. Laser on: the whole measurement from it alone, the true
// centre where the world puts it. Laser off: the ellipse still, no centre, and the caption says why.
TEST_F(OverlayTest, ALiveFrameIsMeasuredAlone) {
  const Eigen::Isometry3d T = circle_pose(3);
  const SimCapture c = render_capture(*world_, *renderer_, T, 61);
  const FrameMeasurement on = measure_frame(setup(), TargetKind::circle, c.laser_on, c.laser_on);
  ASSERT_TRUE(on.capture && on.capture->accepted()) << findings(on);
  EXPECT_LT((on.capture->centre_px - c.centre_px).norm(), 0.3);

  const FrameMeasurement off = measure_frame(setup(), TargetKind::circle, c.laser_off, c.laser_off);
  ASSERT_TRUE(off.capture);
  EXPECT_EQ(off.capture->rejection, Rejection::few_stripe_points);
  EXPECT_NE(findings(off).find("laser stripe"), std::string::npos) << findings(off);
  const cv::Mat img = decode(draw(c.laser_off, off));
  EXPECT_FALSE(marked_near(img, c.centre_px, overlay_colour::point, 4));
  const Eigen::Isometry3d T_camera_target = in_camera(T, world_->T_base_target);
  const double r = world_->target.radius_mm();
  for (int k = 0; k < 8; ++k) {
    const double t = 2.0 * std::numbers::pi * k / 8;
    EXPECT_TRUE(marked_near(
        img, *world_->sensor.project(T_camera_target * Eigen::Vector3d(r * std::cos(t), r * std::sin(t), 0)),
        overlay_colour::fit, 2))
        << k;
  }
}

// A 16-bit frame is drawn as its 8-bit original (the renderer's 16-bit levels are its 8-bit ones times
// 257), with the overlays where they are on it.
TEST_F(OverlayTest, SixteenBitFramesAreDrawnAsTheirEightBitOriginals) {
  const Eigen::Isometry3d T = circle_pose(2);
  const SimCapture c8 = render_capture(*world_, *renderer_, T, 21);
  const SimCapture c16 = render_capture(*world_, *renderer_, T, 21, 16);
  ASSERT_EQ(c16.laser_on.depth(), CV_16U);
  const FrameMeasurement m = measure_frame(setup(), TargetKind::circle, c16.laser_on, c16.laser_off);
  ASSERT_TRUE(m.capture && m.capture->accepted()) << findings(m);
  const cv::Mat img = decode(draw(c16.laser_on, m));
  ASSERT_EQ(img.size(), c16.laser_on.size());
  EXPECT_TRUE(marked_near(img, c16.centre_px, overlay_colour::point, 1));

  EXPECT_LE(cv::norm(display_8bit(c16.laser_on), c8.laser_on, cv::NORM_INF), 1.0);
}

// The ring of each inner corner centred where the board's corner projects.
TEST_F(OverlayTest, ChessboardCornersAreRingedAtTheirProjections) {
  const auto plan =
      plan_board_poses(world_->T_base_board, world_->T_flange_sensor, world_->chessboard, {}, world_->sensor);
  ASSERT_FALSE(plan.empty());
  const Eigen::Isometry3d T_camera_board = in_camera(plan[0].flange.to_isometry(), world_->T_base_board);
  const cv::Mat off = renderer_->render(T_camera_board, world_->chessboard, world_->light, false, 31);
  const FrameMeasurement m = measure_frame(setup(), TargetKind::chessboard, off, off);
  ASSERT_TRUE(m.board && m.board->found()) << findings(m);
  EXPECT_EQ(findings(m), "88 corners");
  const cv::Mat img = decode(draw(off, m));
  for (const Eigen::Vector3d& corner : world_->chessboard.corners())
    EXPECT_TRUE(ringed(img, *world_->sensor.project(T_camera_board * corner), overlay_colour::feature))
        << corner.transpose();
  // Not at the squares' centres, half a square from every corner.
  const double half = world_->chessboard.square_mm / 2.0;
  EXPECT_FALSE(marked_near(img, *world_->sensor.project(T_camera_board * Eigen::Vector3d(half, half, 0)),
                           overlay_colour::feature, 3));
}

// The sphere's fitted circle through the true circle the laser plane cuts, the arc of stripe points it was
// fitted to on it, and the image of the sphere's centre marked.
TEST_F(OverlayTest, SphereArcAndCentreWhereTheSphereIs) {
  PosePlanOptions o;
  o.poses = 4;
  const auto plan =
      plan_sphere_poses(world_->T_base_sphere, world_->T_flange_sensor, world_->sphere, o, world_->sensor);
  ASSERT_FALSE(plan.empty());
  const Eigen::Isometry3d T = plan[0].flange.to_isometry();
  const Eigen::Isometry3d T_camera_sphere = in_camera(T, world_->T_base_sphere);
  const cv::Mat on = renderer_->render(T_camera_sphere, world_->sphere, world_->light, true, 41);
  const cv::Mat off = renderer_->render(T_camera_sphere, world_->sphere, world_->light, false, 42);
  const FrameMeasurement m = measure_frame(setup(), TargetKind::sphere, on, off);
  ASSERT_TRUE(m.capture && m.capture->accepted() && m.arc) << findings(m);
  const cv::Mat img = decode(draw(on, m));

  const Eigen::Vector3d c = world_->sensor.T_camera_laser.inverse() * T_camera_sphere.translation();
  const double R = world_->sphere.radius_mm(), r = std::sqrt(R * R - c.y() * c.y());
  int arc = 0;  // of the true circle's points, those on the arc the fit used (the rest: on the fitted circle)
  for (int k = 0; k < 24; ++k) {
    const double t = 2.0 * std::numbers::pi * k / 24;
    const auto px = world_->sensor.pixel_of({c.x() + r * std::cos(t), 0.0, c.z() + r * std::sin(t)});
    ASSERT_TRUE(px);
    const bool used = marked_near(img, *px, overlay_colour::used, 2);
    EXPECT_TRUE(used || marked_near(img, *px, overlay_colour::fit, 2)) << k;
    arc += used;
  }
  EXPECT_TRUE(
      marked_near(img, *world_->sensor.project(T_camera_sphere.translation()), overlay_colour::point, 1));
}

// The gauge's crests ringed where the crest lines cross the laser plane; the one at x_L = 0 marked.
TEST_F(OverlayTest, GaugeCrestsWhereTheCrestLinesCrossTheLaserPlane) {
  GaugePlanOptions o;
  o.rounds = 1;
  const auto plan = plan_gauge_poses(world_->T_base_gauge, world_->T_flange_sensor, world_->gauge, o);
  ASSERT_FALSE(plan.empty());
  const Eigen::Isometry3d T = plan[plan.size() / 2].flange.to_isometry();
  const Eigen::Isometry3d T_camera_gauge = in_camera(T, world_->T_base_gauge);
  const cv::Mat on = renderer_->render(T_camera_gauge, world_->gauge, world_->light, true, 51);
  const FrameMeasurement m = measure_frame(setup(), TargetKind::sawtooth, on, on);
  ASSERT_TRUE(m.crests && m.crests->accepted()) << findings(m);
  const cv::Mat img = decode(draw(on, m));

  // Crest k: the line (crest_x(k), y, 0) of the gauge's frame, where y_L = 0.
  const Eigen::Isometry3d T_laser_gauge = world_->sensor.T_camera_laser.inverse() * T_camera_gauge;
  int ringed_crests = 0;
  double nearest_x = std::numeric_limits<double>::infinity();
  Eigen::Vector2d nearest_px;
  for (int k = 0; k < world_->gauge.crests; ++k) {
    const Eigen::Vector3d a = T_laser_gauge * Eigen::Vector3d(world_->gauge.crest_x(k), 0, 0);
    const Eigen::Vector3d d = T_laser_gauge.linear() * Eigen::Vector3d::UnitY();
    const Eigen::Vector3d p = a - a.y() / d.y() * d;
    const auto px = world_->sensor.pixel_of(p);
    if (!px || px->x() < 0 || px->y() < 0 || px->x() >= img.cols || px->y() >= img.rows) continue;
    ringed_crests += ringed(img, *px, overlay_colour::feature);
    if (std::abs(p.x()) < std::abs(nearest_x)) nearest_x = p.x(), nearest_px = *px;
  }
  EXPECT_GE(ringed_crests, 2);
  EXPECT_EQ(ringed_crests, static_cast<int>(m.crests->crests.size()));
  EXPECT_TRUE(marked_near(img, nearest_px, overlay_colour::point, 1));
}

// Nothing to find: still a JPEG of the frame's size, the reason in the caption, no mark on the frame; a
// frame that could not be grabbed (none) is a dark one of the sensor's size; an image the pipelines cannot
// take says why.
TEST_F(OverlayTest, AFrameWithNothingFoundSaysWhy) {
  const cv::Mat grey(world_->sensor.image_height, world_->sensor.image_width, CV_8UC1, cv::Scalar(90));
  const FrameMeasurement m = measure_frame(setup(), TargetKind::circle, grey, grey);
  EXPECT_EQ(findings(m), "no circle found in the laser-off image");
  const cv::Mat img = decode(draw(grey, m));
  ASSERT_EQ(img.size(), grey.size());
  EXPECT_GT(band_difference(img, grey), 20.0);
  cv::Mat hsv;
  cv::cvtColor(img.rowRange(60, img.rows), hsv, cv::COLOR_BGR2HSV);
  std::vector<cv::Mat> channels;
  cv::split(hsv, channels);
  double saturation = 0.0;
  cv::minMaxLoc(channels[1], nullptr, &saturation);
  EXPECT_LT(saturation, 30.0) << "a mark on a frame where nothing was found";

  const cv::Mat none =
      decode(render_overlay({}, world_->sensor, {}, {"idle | live | circle", "camera: timeout"}));
  EXPECT_EQ(none.size(), grey.size());

  const cv::Mat small(10, 10, CV_8UC1, cv::Scalar(90));
  const FrameMeasurement bad = measure_frame(setup(), TargetKind::sawtooth, small, small);
  EXPECT_NE(findings(bad).find("1280x1024"), std::string::npos) << findings(bad);
  EXPECT_FALSE(decode(draw(small, bad)).empty());
}

}  // namespace
}  // namespace handeye
