#pragma once
// A run's evaluation: what is made of its recorded captures once they are all taken. The seam between
// the run engine and the method's result: a hand-eye solve, a sensor calibration, a verification, a robot
// calibration. It reads the run's files, as the offline tool does, so a recorded run reproduces the
// daemon's result exactly. A run made while a robot model was active has it as kRobotModel: its flange
// poses come from that model and the joints (`--robot DIR/active-robot.json` offline).

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/capture.hpp"
#include "calib/robot_calib.hpp"
#include "calib/run_policy.hpp"
#include "calib/sawtooth.hpp"
#include "calib/sensor_calib.hpp"
#include "calib/solve.hpp"
#include "core/error.hpp"

namespace handeye {

struct RunOutcome {
  std::string run;
  int recorded = 0;                         // captures in the run
  bool accepted = false;                    // met the limits: may become the active result
  std::vector<std::string> problems;        // why not accepted
  nlohmann::json document;                  // result.json
  std::optional<SolveReport> hand_eye;      // a hand-eye run's solve
  std::optional<SensorCalibration> sensor;  // a sensor run's calibration
  std::optional<RobotCalibResult> robot;    // a robot run's calibration
  std::string brief() const;                // one line for the log
};

// The X of a hand-eye run against the sensor run's AX = XB estimate with the same sensor model: the
// cell's best honest accuracy figure, as two independent methods disagree (DESIGN.md 9). The document's
// "hand_eye_check": {"run", "translation_mm", "rotation_deg"}.
nlohmann::json hand_eye_check(const Eigen::Isometry3d& X, const Eigen::Isometry3d& X_ax_xb,
                              const std::string& sensor_run);

class Evaluation {
 public:
  static constexpr std::string_view kRobotModel = "active-robot.json";
  virtual ~Evaluation() = default;
  virtual Result<RunOutcome> evaluate(const std::filesystem::path& run_dir, const std::string& run) const = 0;
};

// `handeye solve DIR` with the daemon's capture options, checked against the validation limits.
class HandEyeEvaluation final : public Evaluation {
 public:
  HandEyeEvaluation(CaptureOptions capture, ValidationLimits limits) : capture_(capture), limits_(limits) {}
  Result<RunOutcome> evaluate(const std::filesystem::path& run_dir, const std::string& run) const override;

 private:
  CaptureOptions capture_;
  ValidationLimits limits_;
};

// `handeye verify DIR --result DIR/verified-result.json` (the result the run was started to verify, copied
// into it), with the daemon's capture options; it passes when K meets validate.max_K_mm.
class VerifyEvaluation final : public Evaluation {
 public:
  VerifyEvaluation(CaptureOptions capture, ValidationLimits limits) : capture_(capture), limits_(limits) {}
  Result<RunOutcome> evaluate(const std::filesystem::path& run_dir, const std::string& run) const override;
  static constexpr std::string_view kVerifiedResult = "verified-result.json";

 private:
  CaptureOptions capture_;
  ValidationLimits limits_;
};

// `handeye measure DIR --result DIR/verified-result.json`: the sawtooth gauge measured with the result the
// run checks; it passes when every spacing between crest lines is within max_spacing_error_mm of nominal.
class GaugeEvaluation final : public Evaluation {
 public:
  GaugeEvaluation(SawtoothOptions options, double max_spacing_error_mm)
      : options_(options), max_spacing_error_mm_(max_spacing_error_mm) {}
  Result<RunOutcome> evaluate(const std::filesystem::path& run_dir, const std::string& run) const override;

 private:
  SawtoothOptions options_;
  double max_spacing_error_mm_;
};

// `handeye sensor-calib DIR` with the daemon's options, checked against the sensor limits. The result is
// the sensor report (handeye-sensor/1) with the run's fields; the model is in outcome.sensor.
class SensorEvaluation final : public Evaluation {
 public:
  SensorEvaluation(SensorCalibOptions options, SensorLimits limits) : options_(options), limits_(limits) {}
  Result<RunOutcome> evaluate(const std::filesystem::path& run_dir, const std::string& run) const override;

 private:
  SensorCalibOptions options_;
  SensorLimits limits_;
};

// `handeye robot-calib DIR --robot <the dataset's robot.model>`: the arm's geometric errors, X and the
// boards from the run's chessboard views (DESIGN.md 13); it passes when the corrected reprojection RMS is
// within max_rms_px. The result is the robot-calib report with the run's fields; the model is in
// outcome.robot.
class RobotEvaluation final : public Evaluation {
 public:
  RobotEvaluation(RobotCalibOptions options, double max_rms_px)
      : options_(options), max_rms_px_(max_rms_px) {}
  Result<RunOutcome> evaluate(const std::filesystem::path& run_dir, const std::string& run) const override;

 private:
  RobotCalibOptions options_;
  double max_rms_px_;
};

}  // namespace handeye
