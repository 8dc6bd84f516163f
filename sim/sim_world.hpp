#pragma once
// The default simulated world: the sensor, the target and where they are. The simulators, the demo and
// the tests use it; its truth (X, the target pose) is what results are checked against.

#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <random>

#include "calib/chessboard.hpp"
#include "calib/robot_model.hpp"
#include "calib/sensor_model.hpp"
#include "calib/target.hpp"
#include "sim/scene_render.hpp"
#include "sim/sim_arm.hpp"

namespace handeye {

struct SimWorld {
  SensorModel sensor;
  TargetSpec target;
  // The sensor calibration's board: 11 x 8 inner corners of 5 mm (about 70 x 55 mm with its margin, most
  // of the image at mid-range).
  ChessboardSpec chessboard{11, 8, 5.0, 5.0};
  Illumination light;
  Eigen::Isometry3d T_flange_sensor;  // the true X
  Eigen::Isometry3d T_base_target;    // the target on the table, plate normal up
  // The chessboard on the table beside it, squares up, 200 mm away: no view of one holds the other.
  Eigen::Isometry3d T_base_board;
  // A second chessboard at another place (DESIGN.md 13): a robot calibration sees the arm from two.
  Eigen::Isometry3d T_base_board_2;
  // The paper's other two targets (DESIGN.md 10), each some 200 mm from the others: the standard sphere
  // (on a post, above the plate's height) and the sawtooth gauge, its crests along the base's y.
  SphereSpec sphere;
  Eigen::Isometry3d T_base_sphere;
  SawtoothSpec gauge;
  Eigen::Isometry3d T_base_gauge;
  // The arm (DESIGN.md 13): the controller's nominal model, and the true one its joints follow.
  RobotModel robot = default_arm_model();
  RobotModel robot_true = erring_model(robot, {});
  double robot_noise_mm = 0.02;  // repeatability: where the flange settles about its true pose, per axis
  double robot_noise_deg = 0.005;
};

// 1280x1024 camera (f = 1250 px, mild barrel distortion) 56 mm beside the laser plane, looking at the
// middle of the measuring range (z_L = 80 mm) 35 degrees off the plane; X about 330 mm below the flange.
SimWorld default_sim_world();

// The sensor model of a new sensor, as its drawings give it: the true one with the nominal focal length
// (1 % off), the principal point at the image centre, no distortion, and the laser plane 0.5 deg and
// 0.3 mm off. What `handeyed --sim` starts from (a sensor run then calibrates it).
SensorModel nominal_sensor(const SimWorld& world);

// What the camera sees of the circle target with the flange at T_base_flange (exactly), and the truth of
// that capture (p_sensor: the circle centre).
struct SimCapture {
  cv::Mat laser_on, laser_off;
  Eigen::Vector3d p_sensor;   // the circle centre in the sensor frame
  Eigen::Vector2d centre_px;  // its image
};
SimCapture render_capture(const SimWorld& world, const SceneRenderer& renderer,
                          const Eigen::Isometry3d& T_base_flange, std::uint64_t noise_seed, int depth = 8);

// The image of whichever target the camera faces (the one nearest its optical axis): the circle target,
// the chessboard, the sphere or the gauge, with the flange at T_base_flange (exactly).
cv::Mat render_view(const SimWorld& world, const SceneRenderer& renderer,
                    const Eigen::Isometry3d& T_base_flange, bool laser_on, std::uint64_t noise_seed);

// The pose a robot of the given repeatability reports when it stands at T_true: Gaussian translation
// noise (mm, per axis) and a Gaussian rotation vector (deg, per axis) in the flange frame.
Eigen::Isometry3d reported_pose(const Eigen::Isometry3d& T_true, double noise_mm, double noise_deg,
                                std::mt19937_64& rng);

}  // namespace handeye
