#pragma once
// The dataset directory's index, dataset.json ("handeye-dataset/1", DESIGN.md section 5), as text in and
// text out. Paths inside are relative to the dataset directory.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "calib/chessboard.hpp"
#include "calib/robot_model.hpp"
#include "calib/target.hpp"
#include "core/epson_pose.hpp"
#include "core/error.hpp"
#include "core/joints.hpp"

namespace handeye {

inline constexpr std::string_view kDatasetFormat = "handeye-dataset/1";

// "timing_ms": where a recorded capture's time went (DESIGN.md 15), milliseconds, each retake's time
// included: the robot's (the moves, and the flange readings after them and after the frames), the settle
// after a move, the laser's switching and settling, the camera's grabs, the image pipeline's measurement,
// and the writing of the two images. The daemon's runs record it; an offline dataset has none.
struct CaptureTiming {
  double move = 0.0, settle = 0.0, laser = 0.0, grab = 0.0, measure = 0.0, write = 0.0;
  double total() const { return move + settle + laser + grab + measure + write; }
  CaptureTiming& operator+=(const CaptureTiming& o);
};

struct DatasetCapture {
  std::string id;
  EpsonPose pose;  // T_base_flange as the controller reported it
  std::string laser_on;
  std::string laser_off;
  // "joints": the joint angles the controller reported with `pose`, degrees J1..J6 (DESIGN.md 13); none
  // in a dataset recorded without them.
  std::optional<Joints> joints = std::nullopt;
  // "board": which of a robot run's two chessboards the view shows (1 or 2, DESIGN.md 13); none: the
  // dataset's only board.
  std::optional<int> board = std::nullopt;
  std::optional<CaptureTiming> timing = std::nullopt;
};

struct Dataset {
  std::string sensor = "sensor.yaml";        // may be empty for a chessboard dataset (it makes the sensor)
  TargetSpec target;                         // target kind "circle"
  std::optional<ChessboardSpec> chessboard;  // target kind "chessboard" (DESIGN.md 9): target unused
  std::optional<SphereSpec> sphere;          // target kind "sphere" (DESIGN.md 10): target unused
  std::optional<SawtoothSpec> sawtooth;      // target kind "sawtooth" (DESIGN.md 10): target unused
  // "robot": {"model": ...}: the controller's nominal kinematic model (handeye-robot/1, DESIGN.md 13),
  // the one its poses come from; with the joints, what X's uncertainty needs of the arm.
  std::optional<RobotModel> robot_model;
  bool robot_model_corrected = false;  // in memory only: a robot calibration's model gave the poses
  std::vector<DatasetCapture> captures;

  TargetKind kind() const {
    return chessboard ? TargetKind::chessboard
           : sphere   ? TargetKind::sphere
           : sawtooth ? TargetKind::sawtooth
                      : TargetKind::circle;
  }
};

std::string_view to_string(TargetKind kind);
std::optional<TargetKind> parse_target_kind(std::string_view text);

Result<Dataset> parse_dataset_json(std::string_view text, std::string_view source);
// The robot model is the controller's (DESIGN.md 13): its forward kinematics of every capture's joints
// is the reported pose within 0.01 mm and 0.001 deg; else invalid, naming the worst capture.
Result<void> check_robot_model(const Dataset& dataset, std::string_view source);
std::string dataset_json(const Dataset& dataset);

}  // namespace handeye
