#pragma once
// Rendered chessboard views of the default simulated world with known truth: the sensor calibration's
// synthetic datasets. The board lies where the world's circle target does; the views follow
// plan_board_poses under the true X; each is rendered at the exact flange pose (laser on and off, the
// world's optics, light and noise) and carries the pose a robot of the world's repeatability reports.

#include <vector>

#include "calib/chessboard.hpp"
#include "calib/sensor_calib.hpp"
#include "sim/sim_world.hpp"

namespace handeye::testing {

// The world's board (SimWorld::chessboard).
ChessboardSpec test_board();

std::vector<SensorView> render_board_views(const SimWorld& world, const ChessboardSpec& board, int views,
                                           std::uint64_t seed = 1);

// RMS over the measuring range (x_L -20..20, z_L 55..105 mm) of the distance between points of the true
// laser plane and the points the estimated sensor triangulates from their true images (camera frame).
double triangulation_rms_mm(const SensorModel& truth, const SensorModel& estimate);

}  // namespace handeye::testing
