#pragma once
// A run's evaluation: what is made of its recorded captures once they are all taken. The seam between
// the run engine and the method's result: a hand-eye solve today; a sensor calibration and a verification
// are further implementations. It reads the run's files, as the offline tool does, so a recorded run
// reproduces the daemon's result exactly.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/capture.hpp"
#include "calib/error.hpp"
#include "calib/run_policy.hpp"
#include "calib/solve.hpp"

namespace handeye {

struct RunOutcome {
  std::string run;
  int recorded = 0;                   // captures in the run
  bool accepted = false;              // met the limits: may become the active result
  std::vector<std::string> problems;  // why not accepted
  nlohmann::json document;            // result.json
  std::optional<SolveReport> hand_eye;
  std::string brief() const;  // one line for the log
};

class Evaluation {
 public:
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

}  // namespace handeye
