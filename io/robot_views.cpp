#include "io/robot_views.hpp"

#include <fmt/format.h>

#include <map>

#include "calib/sensor_calib.hpp"

namespace handeye {
namespace {

Result<void> check_dataset(const LoadedDataset& dataset, const RobotCalibInput& in) {
  const std::string dir = dataset.dir.string();
  if (!dataset.index.chessboard)
    return fail(ErrorKind::invalid, fmt::format("{}: not a chessboard dataset: a robot calibration needs "
                                                "chessboard runs with joints (DESIGN.md 13)",
                                                dir));
  const ChessboardSpec& spec = *dataset.index.chessboard;
  if (!in.boards.empty() &&
      (spec.cols != in.board.cols || spec.rows != in.board.rows || spec.square_mm != in.board.square_mm))
    return fail(ErrorKind::invalid, fmt::format("{}: another board than the first dataset's", dir));
  for (const DatasetCapture& c : dataset.index.captures)
    if (!c.joints)
      return fail(ErrorKind::invalid, fmt::format("{}: capture '{}' has no joints: a robot calibration needs "
                                                  "them with every pose (DESIGN.md 13)",
                                                  dir, c.id));
  return {};
}

// One board's views (those of `dataset` with board value `value`): its start from their AX = XB, and the
// corners of each view that shows it whole.
Result<void> add_board(const LoadedDataset& dataset, int value, const std::vector<SensorView>& views,
                       RobotCalibInput& in) {
  const ChessboardSpec& spec = *dataset.index.chessboard;
  const bool first = in.boards.empty();
  const std::string name =
      value == 1 ? dataset.dir.string() : fmt::format("{} board {}", dataset.dir.string(), value);
  auto calibration = calibrate_sensor(views, spec, {});
  if (!calibration) return fail(calibration.error(), fmt::format("{}: ", name));
  if (!calibration->hand_eye)
    return fail(ErrorKind::invalid,
                fmt::format("{}: too few posed views for a start of X and the board", name));
  if (first) {
    in.board = spec;
    in.sensor = dataset.index.sensor.empty() ? calibration->sensor : dataset.sensor;
    in.start.T_flange_sensor = calibration->hand_eye->T_flange_sensor;
  }
  const int board = static_cast<int>(in.boards.size());
  in.boards.push_back(name);
  in.start.T_base_board.push_back(calibration->hand_eye->T_base_board);
  std::map<std::string, Joints> joints;
  for (const DatasetCapture& c : dataset.index.captures) joints[c.id] = *c.joints;
  for (const SensorView& v : views) {
    ChessboardDetection found = detect_chessboard(v.laser_off, spec);
    if (!found.found()) {
      ++in.without_board;
      continue;
    }
    in.views.push_back(
        {fmt::format("{}:{}", board + 1, v.id), board, joints.at(v.id), std::move(found.corners)});
  }
  return {};
}

}  // namespace

Result<RobotCalibInput> robot_calib_input(const std::vector<LoadedDataset>& datasets) {
  RobotCalibInput in;
  for (const LoadedDataset& dataset : datasets) {
    if (auto ok = check_dataset(dataset, in); !ok) return std::unexpected(ok.error());
    auto views = load_sensor_views(dataset);
    if (!views) return std::unexpected(views.error());
    std::map<int, std::vector<SensorView>> by_board;  // in board order: 1, then 2
    for (size_t i = 0; i < views->size(); ++i)
      by_board[dataset.index.captures[i].board.value_or(1)].push_back(std::move((*views)[i]));
    for (const auto& [value, of_board] : by_board)
      if (auto ok = add_board(dataset, value, of_board, in); !ok) return std::unexpected(ok.error());
  }
  return in;
}

}  // namespace handeye
