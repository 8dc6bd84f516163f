// Sensor calibration accuracy and time on rendered chessboard views of the simulated world (distortion,
// noise, the robot's repeatability in the poses): a table per view count, against the truth.
//   build/bin/sensor_calib_bench [--views N,N,...] [--seeds K] [--robot-noise-mm MM] [--robot-noise-deg DEG]
// Columns: fx error (%), triangulation RMS over the measuring range (mm), X from the refined AX = XB
// (mm, deg), the worst of OpenCV's five methods (mm, deg), reprojection RMS (px), time of the calibration
// (s; the rendering is not counted).

#include <fmt/format.h>

#include <chrono>
#include <cstdlib>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "calib/sensor_calib.hpp"
#include "tests/support/board_scene.hpp"
#include "tests/support/synthetic.hpp"

namespace {

using namespace handeye;

std::vector<int> parse_list(const std::string& text) {
  std::vector<int> out;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');) out.push_back(std::atoi(item.c_str()));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> counts = {10, 20, 30};
  int seeds = 3;
  SimWorld world = default_sim_world();
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--views") counts = parse_list(argv[i + 1]);
    if (flag == "--seeds") seeds = std::atoi(argv[i + 1]);
    if (flag == "--robot-noise-mm") world.robot_noise_mm = std::atof(argv[i + 1]);
    if (flag == "--robot-noise-deg") world.robot_noise_deg = std::atof(argv[i + 1]);
  }
  const ChessboardSpec board = testing::test_board();
  const double deg = 180.0 / std::numbers::pi;
  fmt::print("{:>5} {:>4} {:>9} {:>10} {:>9} {:>8} {:>8} {:>9} {:>10} {:>10} {:>8} {:>7}\n", "views", "seed",
             "fx_err_%", "tri_rms_mm", "laser_deg", "X_mm", "X_deg", "Xcam_deg", "worst5_mm", "worst5_deg",
             "rms_px", "time_s");
  int failures = 0;
  for (int n : counts) {
    for (int seed = 1; seed <= seeds; ++seed) {
      const auto views = testing::render_board_views(world, board, n, static_cast<std::uint64_t>(seed));
      const auto start = std::chrono::steady_clock::now();
      auto c = calibrate_sensor(views, board, {});
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (!c || !c->hand_eye) {
        fmt::print("{:>5} {:>4} failed: {}\n", n, seed, c ? "no hand-eye" : c.error().message);
        ++failures;
        continue;
      }
      const Eigen::Isometry3d& X = c->hand_eye->T_flange_sensor;
      double worst_mm = 0.0, worst_deg = 0.0;
      for (const auto& [name, T] : c->hand_eye->methods) {
        worst_mm = std::max(worst_mm, (T.translation() - world.T_flange_sensor.translation()).norm());
        worst_deg = std::max(
            worst_deg, testing::rotation_difference(T.linear(), world.T_flange_sensor.linear()).norm() * deg);
      }
      // The two factors of X's rotation: the laser frame in the camera, and the camera on the flange.
      const Eigen::Matrix3d R_cl = c->sensor.T_camera_laser.linear();
      const Eigen::Matrix3d R_fc = X.linear() * R_cl.transpose();
      const Eigen::Matrix3d R_fc_true =
          world.T_flange_sensor.linear() * world.sensor.T_camera_laser.linear().transpose();
      fmt::print(
          "{:>5} {:>4} {:>9.4f} {:>10.4f} {:>9.4f} {:>8.4f} {:>8.4f} {:>9.4f} {:>10.4f} {:>10.4f} {:>8.4f} "
          "{:>7.2f}\n",
          views.size(), seed, 100.0 * (c->sensor.camera_matrix(0, 0) / 1250.0 - 1.0),
          testing::triangulation_rms_mm(world.sensor, c->sensor),
          testing::rotation_difference(R_cl, world.sensor.T_camera_laser.linear()).norm() * deg,
          (X.translation() - world.T_flange_sensor.translation()).norm(),
          testing::rotation_difference(X.linear(), world.T_flange_sensor.linear()).norm() * deg,
          testing::rotation_difference(R_fc, R_fc_true).norm() * deg, worst_mm, worst_deg,
          c->reprojection_rms_px, seconds);
      fmt::print("      std t {:.4f} {:.4f} {:.4f} mm  r {:.4f} {:.4f} {:.4f} deg\n", c->hand_eye->std(0),
                 c->hand_eye->std(1), c->hand_eye->std(2), c->hand_eye->std(3), c->hand_eye->std(4),
                 c->hand_eye->std(5));
    }
  }
  return failures ? 1 : 0;
}
