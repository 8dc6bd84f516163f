#pragma once
// The views a robot calibration (calib/robot_calib, DESIGN.md 13) is made of, from chessboard datasets
// with joints on disk: the corners found in each view, which board it shows, and a start for X and each
// board's pose. Shared by `handeye robot-calib` and the daemon's robot run, so that a recorded run
// reproduces the daemon's model.

#include <vector>

#include "calib/robot_calib.hpp"
#include "core/error.hpp"
#include "io/dataset_io.hpp"

namespace handeye {

struct RobotCalibInput {
  std::vector<RobotCalibView> views;
  ChessboardSpec board;
  SensorModel sensor;  // the first dataset's sensor.yaml where it names one, else calibrated from its views
  RobotCalibStart start;  // X and each board from the sensor calibration's AX = XB under the nominal model
  int without_board = 0;  // views whose board was not found whole (left out)
  std::vector<std::string> boards;  // where each board's views came from: "DIR" or "DIR board 2"
};

// Every dataset's views, in order; a board is a dataset's captures of one "board" value (none: 1), each at
// a fixed place of its own. Errors (invalid, naming the dataset): not a chessboard dataset, another board
// than the first dataset's, a capture without joints, too few posed views of a board for its start.
Result<RobotCalibInput> robot_calib_input(const std::vector<LoadedDataset>& datasets);

}  // namespace handeye
