// handeye sensor-calib DIR: a chessboard dataset to sensor.yaml (the camera and the laser plane) and the
// report (DESIGN.md 9), with a hand-eye estimate from the views' flange poses beside the circle method's.

#include <fmt/format.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numbers>

#include "calib/sensor_calib.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

struct SensorCalibArgs {
  std::string dir;
  std::string out;   // default DIR/sensor.yaml
  std::string json;  // the report; default DIR/sensor-report.json
  bool quiet = false;
};

std::string summary(const SensorCalibration& c) {
  const Eigen::Matrix3d& K = c.sensor.camera_matrix;
  std::string out = fmt::format(
      "camera: fx {:.2f} fy {:.2f} cx {:.2f} cy {:.2f} px (std {:.2f} {:.2f} {:.2f} {:.2f}), reprojection "
      "RMS "
      "{:.3f} px\n",
      K(0, 0), K(1, 1), K(0, 2), K(1, 2), c.std_intrinsics(0), c.std_intrinsics(1), c.std_intrinsics(2),
      c.std_intrinsics(3), c.reprojection_rms_px);
  out += fmt::format("laser plane: RMS {:.4f} mm over {} stripe points\n", c.laser_plane_rms_mm,
                     c.laser_plane_points);
  for (const SensorViewReport& v : c.views)
    out += fmt::format(
        "  view {:>6}: {}\n", v.id,
        v.used ? fmt::format("used, {:.3f} px, {} stripe points", v.reprojection_rms_px, v.stripe_points)
               : "left out: " + v.reason);
  if (c.hand_eye) {
    const EpsonPose p = EpsonPose::from_isometry(c.hand_eye->T_flange_sensor);
    out += fmt::format(
        "hand-eye (AX = XB from {}, refined): tool {:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f} (std {:.3f} "
        "{:.3f} "
        "{:.3f} mm, {:.4f} {:.4f} {:.4f} deg)\n",
        c.hand_eye->method, p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg, c.hand_eye->std(0),
        c.hand_eye->std(1), c.hand_eye->std(2), c.hand_eye->std(3), c.hand_eye->std(4), c.hand_eye->std(5));
  }
  return out;
}

int run(const SensorCalibArgs& args) {
  auto fail_with = [](const Error& e) {
    fmt::print(stderr, "handeye sensor-calib: error: {}\n", e.message);
    return 1;
  };
  auto dataset = load_dataset(args.dir);
  if (!dataset) return fail_with(dataset.error());
  const bool show = !args.quiet && ::isatty(::fileno(stderr));
  auto views = load_sensor_views(*dataset, [&](int i, int n) {
    if (show) fmt::print(stderr, "\rhandeye sensor-calib: loaded {}/{}", i, n);
  });
  if (show) fmt::print(stderr, "\n");
  if (!views) return fail_with(views.error());
  auto c = calibrate_sensor(*views, *dataset->index.chessboard, {});
  if (!c) return fail_with(c.error());
  const std::filesystem::path dir(args.dir);
  const std::filesystem::path out = args.out.empty() ? dir / "sensor.yaml" : std::filesystem::path(args.out);
  const std::filesystem::path json =
      args.json.empty() ? dir / "sensor-report.json" : std::filesystem::path(args.json);
  if (auto ok = write_file_atomic(out, c->sensor.to_yaml()); !ok) return fail_with(ok.error());
  if (auto ok = write_file_atomic(json, sensor_report_json(*c).dump(2) + "\n"); !ok)
    return fail_with(ok.error());
  if (!args.quiet) fmt::print("{}wrote {} and {}\n", summary(*c), out.string(), json.string());
  return 0;
}

}  // namespace

void add_sensor_calib_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<SensorCalibArgs>();
  CLI::App* cmd = app.add_subcommand(
      "sensor-calib",
      "Calibrate the camera and the laser plane from a chessboard dataset (and X from its poses)");
  cmd->add_option("DIR", args->dir, "Dataset directory (target kind chessboard)")->required();
  cmd->add_option("--out", args->out, "sensor.yaml to write (default DIR/sensor.yaml)");
  cmd->add_option("--json", args->json, "Report to write (default DIR/sensor-report.json)");
  cmd->add_flag("-q,--quiet", args->quiet, "Print nothing but errors");
  cmd->callback([args, exit_code] { *exit_code = run_guarded("sensor-calib", [&] { return run(*args); }); });
}

}  // namespace handeye::cli
