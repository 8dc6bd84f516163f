// handeye render --out DIR: a dataset directory rendered from the default simulated world along a pose
// plan, with the truth beside it (truth.json): of the circle target (a hand-eye run's), the sphere (the
// paper's baseline, --target sphere), the sawtooth gauge (a measurement's, --target sawtooth: rounds of
// one pose per crest), or the chessboard (a sensor calibration's, --target chessboard; no sensor.yaml: it
// is what the data make).

#include <fmt/format.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "calib/pose_plan.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"
#include "sim/scene_render.hpp"
#include "sim/sim_arm.hpp"
#include "sim/sim_devices.hpp"
#include "sim/sim_truth.hpp"
#include "sim/sim_world.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

struct RenderArgs {
  std::string out;
  std::string target = "circle";
  PosePlanOptions plan;
  std::uint64_t seed = 1;
  double robot_noise_mm = -1.0;  // negative: the world's own
  double robot_noise_deg = -1.0;
  double image_noise = -1.0;
  int depth = 8;
  double laser_miss_mm = 0.0;
  bool ideal_arm = false;
  int board = 1;  // which of the cell's chessboards (DESIGN.md 13)
  std::uint64_t arm_seed = 1;
};

// The laser-on and laser-off images of one planned pose, and what the truth file says of it.
struct RenderedCapture {
  cv::Mat laser_on, laser_off;
  nlohmann::json truth;
};

// Renders every planned capture, writing its images as it goes; returns the truth document.
template <typename Render>
Result<nlohmann::json> render_all(const RenderArgs& args, const SimWorld& world,
                                  const std::vector<PlannedPose>& plan, Dataset& index,
                                  const Render& render) {
  // The simulated arm (DESIGN.md 13), from where the simulated cell starts: each planned pose is commanded,
  // the camera sees from where the flange stands, the dataset records what the controller reports.
  SimArm arm(world.robot, world.robot_true, world.robot_noise_mm, world.robot_noise_deg, args.seed);
  index.robot_model = world.robot;  // the controller's, as a daemon's run records it
  auto home = arm.home_joints(SimDevices::start_pose(world));
  if (!home) return fail(home.error(), "the simulated cell's start pose: ");
  Joints q = *home;
  nlohmann::json truth_captures = nlohmann::json::array();
  std::filesystem::create_directories(std::filesystem::path(args.out) / "images");
  const bool show = ::isatty(::fileno(stderr));  // a progress line only where a person watches
  for (size_t i = 0; i < plan.size(); ++i) {
    const std::string id = fmt::format("{:04d}", i + 1);
    auto reached = arm.reach(plan[i].flange, q);
    if (!reached) return fail(reached.error(), fmt::format("capture {}: ", id));
    q = reached->joints;
    RenderedCapture c = render(reached->flange, args.seed * 1000 + 2 * i);
    DatasetCapture dc{id, reached->reported, "images/" + id + "-on.png", "images/" + id + "-off.png",
                      reached->joints};
    if (auto ok = write_image(std::filesystem::path(args.out) / dc.laser_on, c.laser_on); !ok)
      return std::unexpected(ok.error());
    if (auto ok = write_image(std::filesystem::path(args.out) / dc.laser_off, c.laser_off); !ok)
      return std::unexpected(ok.error());
    const EpsonPose p = EpsonPose::from_isometry(reached->flange);
    c.truth["id"] = id;
    c.truth["pose_true"] = {p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg};
    truth_captures.push_back(std::move(c.truth));
    index.captures.push_back(std::move(dc));
    if (show) fmt::print(stderr, "\rhandeye render: capture {}/{}", i + 1, plan.size());
  }
  if (show) fmt::print(stderr, "\n");
  nlohmann::json truth = truth_json(world);
  truth["captures"] = std::move(truth_captures);
  return truth;
}

Result<nlohmann::json> render_circle(const RenderArgs& args, const SimWorld& world, Dataset& index) {
  // The plan uses a nominal X whose translation is off by laser_miss_mm across the laser plane, so that
  // the laser misses the centre by about that much, as it does before calibration.
  Eigen::Isometry3d nominal = world.T_flange_sensor;
  nominal.translation() += world.T_flange_sensor.linear() * Eigen::Vector3d(0.0, args.laser_miss_mm, 0.0);
  const auto plan = plan_poses(world.T_base_target, nominal, world.target, args.plan, &world.sensor);
  const SceneRenderer renderer(world.sensor);
  index.target = world.target;
  return render_all(args, world, plan, index, [&](const Eigen::Isometry3d& T, std::uint64_t seed) {
    const SimCapture c = render_capture(world, renderer, T, seed, args.depth);
    return RenderedCapture{c.laser_on,
                           c.laser_off,
                           {{"point_sensor", {c.p_sensor.x(), c.p_sensor.y(), c.p_sensor.z()}},
                            {"centre_px", {c.centre_px.x(), c.centre_px.y()}}}};
  });
}

Result<nlohmann::json> render_chessboard(const RenderArgs& args, const SimWorld& world, Dataset& index) {
  const ChessboardSpec& board = world.chessboard;
  BoardPlanOptions plan_options;
  plan_options.poses = args.plan.poses;
  const Eigen::Isometry3d& T_base_board = args.board == 2 ? world.T_base_board_2 : world.T_base_board;
  const auto plan = plan_board_poses(T_base_board, world.T_flange_sensor, board, plan_options, world.sensor);
  const SceneRenderer renderer(world.sensor);
  index.chessboard = board;
  index.sensor.clear();
  return render_all(args, world, plan, index, [&](const Eigen::Isometry3d& T, std::uint64_t seed) {
    const Eigen::Isometry3d T_camera_board =
        world.sensor.T_camera_laser * (T * world.T_flange_sensor).inverse() * T_base_board;
    return RenderedCapture{renderer.render(T_camera_board, board, world.light, true, seed, args.depth),
                           renderer.render(T_camera_board, board, world.light, false, seed + 1, args.depth),
                           nlohmann::json::object()};
  });
}

Result<nlohmann::json> render_sphere(const RenderArgs& args, const SimWorld& world, Dataset& index) {
  const auto plan =
      plan_sphere_poses(world.T_base_sphere, world.T_flange_sensor, world.sphere, args.plan, world.sensor);
  const SceneRenderer renderer(world.sensor);
  index.sphere = world.sphere;
  auto truth = render_all(args, world, plan, index, [&](const Eigen::Isometry3d& T, std::uint64_t seed) {
    const Eigen::Isometry3d T_sensor_sphere = (T * world.T_flange_sensor).inverse() * world.T_base_sphere;
    const Eigen::Isometry3d T_camera_sphere = world.sensor.T_camera_laser * T_sensor_sphere;
    const Eigen::Vector3d c = T_sensor_sphere.translation();
    return RenderedCapture{
        renderer.render(T_camera_sphere, world.sphere, world.light, true, seed, args.depth),
        renderer.render(T_camera_sphere, world.sphere, world.light, false, seed + 1, args.depth),
        {{"point_sensor", {c.x(), c.y(), c.z()}}}};
  });
  const Eigen::Vector3d q = world.T_base_sphere.translation();
  if (truth) (*truth)["fixed_points_base"] = {{q.x(), q.y(), q.z()}};  // this dataset's fixed point
  return truth;
}

Result<nlohmann::json> render_gauge(const RenderArgs& args, const SimWorld& world, Dataset& index) {
  GaugePlanOptions options;
  options.rounds = std::max(1, args.plan.poses / world.gauge.crests);
  options.first = args.plan.first;
  const auto plan = plan_gauge_poses(world.T_base_gauge, world.T_flange_sensor, world.gauge, options);
  const SceneRenderer renderer(world.sensor);
  index.sawtooth = world.gauge;
  int next = 0;
  return render_all(args, world, plan, index, [&](const Eigen::Isometry3d& T, std::uint64_t seed) {
    const Eigen::Isometry3d T_camera_gauge =
        world.sensor.T_camera_laser * (T * world.T_flange_sensor).inverse() * world.T_base_gauge;
    return RenderedCapture{
        renderer.render(T_camera_gauge, world.gauge, world.light, true, seed, args.depth),
        renderer.render(T_camera_gauge, world.gauge, world.light, false, seed + 1, args.depth),
        {{"crest", next++ % world.gauge.crests}}};
  });
}

Result<nlohmann::json> render_target(const RenderArgs& args, const SimWorld& world, Dataset& index) {
  if (args.target == "chessboard") return render_chessboard(args, world, index);
  if (args.target == "sphere") return render_sphere(args, world, index);
  if (args.target == "sawtooth") return render_gauge(args, world, index);
  return render_circle(args, world, index);
}

int run(const RenderArgs& args) {
  if (auto ok = args.plan.validate(); !ok) {
    fmt::print(stderr, "handeye render: error: {}\n", ok.error().message);
    return 1;
  }
  SimWorld world = default_sim_world();
  if (args.robot_noise_mm >= 0) world.robot_noise_mm = args.robot_noise_mm;
  if (args.robot_noise_deg >= 0) world.robot_noise_deg = args.robot_noise_deg;
  if (args.image_noise >= 0) world.light.noise = args.image_noise;
  world.robot_true = erring_model(world.robot, {.seed = args.arm_seed, .ideal = args.ideal_arm});
  Dataset index;
  auto truth = render_target(args, world, index);
  Result<void> ok =
      truth ? write_dataset_index(args.out, index, world.sensor) : std::unexpected(truth.error());
  if (ok) ok = write_file_atomic(std::filesystem::path(args.out) / "truth.json", truth->dump(2) + "\n");
  if (!ok) {
    fmt::print(stderr, "handeye render: error: {}\n", ok.error().message);
    return 1;
  }
  fmt::print("wrote {} captures to {} (dataset.json, {}images/, truth.json)\n", index.captures.size(),
             args.out, index.sensor.empty() ? "" : "sensor.yaml, ");
  return 0;
}

}  // namespace

void add_render_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "render", "Render a dataset directory of the default simulated world, with its truth");
  cmd->add_option("--out", args->out, "Dataset directory to write")->required();
  cmd->add_option("--target", args->target,
                  "circle or sphere (a hand-eye run's), sawtooth (a measurement's: --poses / crests "
                  "rounds of one pose per crest) or chessboard (a sensor calibration's, no sensor.yaml)")
      ->check(CLI::IsMember({"circle", "sphere", "sawtooth", "chessboard"}));
  cmd->add_option("--poses", args->plan.poses, "Number of captures")->check(CLI::Range(4, 1000));
  cmd->add_option("--first", args->plan.first,
                  "Circle, sphere, sawtooth: the first pose of the plan's sequence (a verification's: past "
                  "the calibration's, say 100)")
      ->check(CLI::Range(0, 100000));
  cmd->add_option("--x-range", args->plan.x_half_range_mm, "Centre x_L within +-this, mm");
  cmd->add_option("--z-min", args->plan.z_min_mm, "Centre z_L from, mm");
  cmd->add_option("--z-max", args->plan.z_max_mm, "Centre z_L to, mm");
  cmd->add_option("--tilt", args->plan.max_tilt_deg,
                  "Largest tilt about the line and the laser-plane normal, deg");
  cmd->add_option("--guide-offset", args->plan.guide_offset_deg,
                  "Laser line this far from a guide line, deg (0: along it)");
  cmd->add_option("--seed", args->seed, "Seed of the image and robot noise");
  cmd->add_option("--robot-noise-mm", args->robot_noise_mm,
                  "The robot's repeatability per axis, mm (default 0.02)");
  cmd->add_option("--robot-noise-deg", args->robot_noise_deg,
                  "The robot's repeatability per axis, deg (default 0.005)");
  cmd->add_option("--arm-seed", args->arm_seed,
                  "Seed of the simulated arm's kinematic errors (DESIGN.md 13)");
  cmd->add_option("--board", args->board, "Which chessboard of the cell, 1 or 2 (target chessboard)")
      ->check(CLI::IsMember({1, 2}));
  cmd->add_flag("--ideal-arm", args->ideal_arm,
                "An arm without kinematic error: the robot errs by its repeatability only");
  cmd->add_option("--image-noise", args->image_noise, "Image noise, 8-bit levels (default 1.5)");
  cmd->add_option("--depth", args->depth, "Image depth, 8 or 16 bits")->check(CLI::IsMember({8, 16}));
  cmd->add_option("--laser-miss", args->laser_miss_mm,
                  "Plan with a nominal X off by this across the laser plane, mm");
  cmd->callback([args, exit_code] { *exit_code = run_guarded("render", [&] { return run(*args); }); });
}

}  // namespace handeye::cli
