#pragma once
// Dataset directories on disk (DESIGN.md section 5): dataset.json, sensor.yaml and images/. Reading,
// writing (crash-safe, file by file), and running the image pipeline over every capture.

#include <filesystem>
#include <functional>
#include <opencv2/core.hpp>
#include <vector>

#include "calib/capture.hpp"
#include "calib/dataset.hpp"
#include "calib/observation.hpp"
#include "calib/sawtooth.hpp"
#include "calib/sensor_calib.hpp"
#include "calib/sensor_model.hpp"
#include "core/error.hpp"

namespace handeye {

struct LoadedDataset {
  std::filesystem::path dir;
  Dataset index;
  SensorModel sensor;  // none (default) for a chessboard dataset without a sensor key
};

Result<LoadedDataset> load_dataset(const std::filesystem::path& dir);
// The X (T_flange_sensor) of a result or truth file (handeye-result/1, handeye-truth/1).
Result<Eigen::Isometry3d> read_truth(const std::filesystem::path& path);

// A robot model document (handeye-robot/1, DESIGN.md 13) from its file.
Result<RobotModel> read_robot_model(const std::filesystem::path& path);
// The dataset's flange poses from `model` and each capture's joints, in place of the reported ones (a robot
// calibration's corrected model, `--robot`): a capture without joints is an error naming it. The model
// becomes the dataset's robot.model, so that what error it keeps goes into X's uncertainty as an arm's
// would (calib/kinematic_error.hpp): a corrected arm still errs by some 0.01 to 0.07 mm over a workspace,
// and the residuals' uncertainty alone covered X just barely (tests/robot_calib_test.cpp).
Result<void> use_robot_model(LoadedDataset& dataset, const RobotModel& model, std::string_view model_source);
// load_dataset, then use_robot_model of the model file at `robot_model` unless it is empty (`--robot`).
Result<LoadedDataset> load_dataset(const std::filesystem::path& dir,
                                   const std::filesystem::path& robot_model);

// An 8- or 16-bit single-channel image; anything else is an error naming the file.
Result<cv::Mat> load_image(const std::filesystem::path& path);
Result<void> write_image(const std::filesystem::path& path, const cv::Mat& image);

// Writes sensor.yaml (unless index.sensor is empty) and dataset.json (the images are the caller's,
// written before).
Result<void> write_dataset_index(const std::filesystem::path& dir, const Dataset& index,
                                 const SensorModel& sensor);

struct DatasetMeasurement {
  std::vector<CaptureMeasurement> captures;  // in dataset order
  std::vector<Observation> observations;     // the accepted captures, for the solver
};

// Loads each capture's laser-on and laser-off image in turn and hands them to `use`; a capture whose image
// cannot be read (truncated, missing) goes to `unreadable` with the reason instead, so that one bad file
// costs that capture, not the run. progress(i, n) after each.
using CaptureUse = std::function<void(const DatasetCapture&, cv::Mat laser_on, cv::Mat laser_off)>;
using UnreadableCapture = std::function<void(const DatasetCapture&, const Error& why)>;
void each_capture(const LoadedDataset& dataset, const CaptureUse& use, const UnreadableCapture& unreadable,
                  const std::function<void(int, int)>& progress = {});

// The views of a chessboard dataset, images loaded, for calibrate_sensor(); progress(i, n) after each. The
// first image that cannot be read is the error (a view has no place for a reason).
Result<std::vector<SensorView>> load_sensor_views(const LoadedDataset& dataset,
                                                  const std::function<void(int, int)>& progress = {});

// Runs the capture pipeline on every capture; progress(i, n) is called after each. A capture whose image
// cannot be read is rejected (bad_image) with the reason, and left out of the observations.
Result<DatasetMeasurement> measure_dataset(const LoadedDataset& dataset, const CaptureOptions& options,
                                           const std::function<void(int, int)>& progress = {});

struct GaugeDatasetMeasurement {
  std::vector<CrestMeasurement> captures;      // in dataset order
  std::vector<CrestObservation> observations;  // the accepted captures' crests, base frame
  std::vector<PlyPoint> cloud;                 // every profile point in the base frame, by capture index
};

// A sawtooth dataset measured with X (DESIGN.md 10): each capture's profile and its crest at x_L = 0,
// mapped into the base frame (T_base_flange * X); progress(i, n) after each. Not a sawtooth dataset: the
// error; a capture whose image cannot be read is rejected (bad_image) with the reason.
Result<GaugeDatasetMeasurement> measure_gauge_dataset(const LoadedDataset& dataset,
                                                      const SawtoothOptions& options,
                                                      const Eigen::Isometry3d& X,
                                                      const std::function<void(int, int)>& progress = {});

}  // namespace handeye
