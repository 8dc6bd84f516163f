// The sensor calibration against rendered chessboard views of the simulated world, whose camera, laser
// plane and X are known: the board's geometry and orientation, the laser frame convention, a whole
// calibration against the truth, and bad input.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <numbers>

#include "calib/sensor_calib.hpp"
#include "sim/scene_render.hpp"
#include "tests/support/board_scene.hpp"
#include "tests/support/synthetic.hpp"

namespace handeye {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

TEST(Chessboard, CornersAndSquaresFollowTheBoardFrame) {
  const ChessboardSpec b = testing::test_board();  // 11 x 8 inner corners, 5 mm
  ASSERT_TRUE(b.validate());
  EXPECT_TRUE(b.corner(0, 0).isApprox(Eigen::Vector3d(-25.0, -17.5, 0.0)));
  EXPECT_TRUE(b.corner(10, 7).isApprox(Eigen::Vector3d(25.0, 17.5, 0.0)));
  EXPECT_EQ(b.corners().size(), 88u);
  EXPECT_TRUE(b.corners()[11].isApprox(b.corner(0, 1)));  // row by row
  EXPECT_TRUE(b.black_at(-27.5, -20.0));                  // square (0, 0): black
  EXPECT_FALSE(b.black_at(-22.5, -20.0));                 // square (1, 0): white
  EXPECT_TRUE(b.black_at(-22.5, -15.0));                  // square (1, 1): black
  EXPECT_FALSE(b.black_at(40.0, 0.0));                    // the margin
  ChessboardSpec square = b;
  square.rows = 9;  // both odd: a half turn looks the same
  EXPECT_FALSE(square.validate());
}

// The sim world's laser frame was built from its geometry (camera centre 56 mm off the plane, axis
// through z_L = 80 mm, image x along x_L): it is DESIGN.md 9's frame, which laser_frame() must give back
// from the plane alone, whichever way its normal points.
TEST(Chessboard, LaserFrameFollowsTheConvention) {
  const SimWorld world = default_sim_world();
  const auto [n, d] = world.sensor.laser_plane_camera();
  EXPECT_TRUE(laser_frame(n, d).isApprox(world.sensor.T_camera_laser, 1e-12));
  EXPECT_TRUE(laser_frame(-n, -d).isApprox(world.sensor.T_camera_laser, 1e-12));
}

// A view of the board and the same view with the board half-turned: the detected corners come back in the
// board's own order both times (corner 0 where corner (0, 0) projects).
TEST(Chessboard, DetectionKnowsTheBoardsOrientation) {
  const SimWorld world = default_sim_world();
  const ChessboardSpec board = testing::test_board();
  const SceneRenderer renderer(world.sensor);
  Eigen::Isometry3d T_laser_board = Eigen::Isometry3d::Identity();
  T_laser_board.linear() = Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ()) *
                           Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T_laser_board.translation() = Eigen::Vector3d(2.0, 3.0, 80.0);
  for (const double turn : {0.0, std::numbers::pi}) {
    Eigen::Isometry3d T_camera_board = world.sensor.T_camera_laser * T_laser_board;
    T_camera_board.rotate(Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()));
    const cv::Mat image = renderer.render(T_camera_board, board, world.light, false, 7);
    const ChessboardDetection d = detect_chessboard(image, board);
    ASSERT_TRUE(d.found()) << d.reason;
    for (const auto& [i, j] : {std::pair{0, 0}, std::pair{10, 0}, std::pair{0, 7}}) {
      const Eigen::Vector2d expected = *world.sensor.project(T_camera_board * board.corner(i, j));
      EXPECT_LT((d.corners[static_cast<size_t>(j) * board.cols + i] - expected).norm(), 0.5)
          << "turn " << turn << ", corner " << i << "," << j;
    }
  }
}

// Fourteen views: the camera, the laser plane and X against the world's truth. (The figures for twenty
// views are the benchmark's, tests/bench/sensor_calib_bench.)
TEST(SensorCalibration, RecoversTheCameraTheLaserPlaneAndX) {
  const SimWorld world = default_sim_world();
  const ChessboardSpec board = testing::test_board();
  const auto views = testing::render_board_views(world, board, 14);
  ASSERT_EQ(views.size(), 14u);
  auto c = calibrate_sensor(views, board, {});
  ASSERT_TRUE(c) << c.error().message;
  const Eigen::Matrix3d& K = c->sensor.camera_matrix;
  EXPECT_NEAR(K(0, 0) / 1250.0, 1.0, 0.003);
  EXPECT_NEAR(K(1, 1) / 1250.0, 1.0, 0.003);
  EXPECT_LT(c->reprojection_rms_px, 0.3);
  EXPECT_LT(c->laser_plane_rms_mm, 0.05);
  EXPECT_LT(testing::triangulation_rms_mm(world.sensor, c->sensor), 0.1);
  for (const auto& v : c->views) {
    EXPECT_TRUE(v.used) << v.id << ": " << v.reason;
    EXPECT_GT(v.stripe_points, 100) << v.id;
  }
  ASSERT_TRUE(c->hand_eye);
  const Eigen::Isometry3d& X = c->hand_eye->T_flange_sensor;
  EXPECT_LT((X.translation() - world.T_flange_sensor.translation()).norm(), 0.3);
  EXPECT_LT(testing::rotation_difference(X.linear(), world.T_flange_sensor.linear()).norm() * kDeg, 0.1);
  EXPECT_EQ(c->hand_eye->methods.size(), 5u);  // how far each is: the benchmark's table
  const Eigen::Isometry3d& park = c->hand_eye->methods.at("park");
  EXPECT_LT((park.translation() - world.T_flange_sensor.translation()).norm(), 2.0);
  for (int i = 0; i < 6; ++i) EXPECT_GT(c->hand_eye->std(i), 0.0);

  const auto report = sensor_report_json(*c);
  EXPECT_EQ(report.at("format"), "handeye-sensor/1");
  EXPECT_EQ(report.at("views").size(), 14u);
  EXPECT_EQ(report.at("hand_eye").at("methods").size(), 5u);
  EXPECT_EQ(report.at("hand_eye").at("tool_xyzuvw").size(), 6u);
}

TEST(SensorCalibration, ViewsWithoutTheBoardAreNamedAndTooFewAreAnError) {
  const SimWorld world = default_sim_world();
  const ChessboardSpec board = testing::test_board();
  auto views = testing::render_board_views(world, board, 2);
  ASSERT_EQ(views.size(), 2u);
  views.push_back(views[0]);
  views.back().id = "blank";
  views.back().laser_off = cv::Mat(views[0].laser_off.size(), CV_8UC1, cv::Scalar(40));
  auto c = calibrate_sensor(views, board, {});
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().kind, ErrorKind::invalid);
  EXPECT_NE(c.error().message.find("2 usable chessboard views, 6 needed"), std::string::npos)
      << c.error().message;
  EXPECT_NE(c.error().message.find("blank: the chessboard (11 x 8 inner corners) is not found whole"),
            std::string::npos)
      << c.error().message;
  views.back().laser_off = cv::Mat(100, 100, CV_8UC1);
  c = calibrate_sensor(views, board, {});
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("view blank: images of 100x100"), std::string::npos) << c.error().message;
}

}  // namespace
}  // namespace handeye
