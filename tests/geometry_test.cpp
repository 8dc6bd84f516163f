// Sensor model, conics and the pose plan against hand-built geometry.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <numbers>

#include "calib/conic.hpp"
#include "calib/dataset.hpp"
#include "calib/pose_plan.hpp"
#include "calib/sensor_model.hpp"
#include "calib/solve.hpp"
#include "sim/sim_world.hpp"

namespace handeye {
namespace {

TEST(SensorModel, YamlRoundTripAndErrors) {
  const SensorModel s = default_sim_world().sensor;
  auto back = SensorModel::parse_yaml(s.to_yaml(), "sensor.yaml");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->image_width, 1280);
  EXPECT_LT((back->camera_matrix - s.camera_matrix).norm(), 1e-12);
  EXPECT_LT((back->T_camera_laser.matrix() - s.T_camera_laser.matrix()).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(back->distortion[0], s.distortion[0]);

  std::string text = s.to_yaml();
  auto missing = SensorModel::parse_yaml(text.substr(0, text.find("camera_matrix")), "sensor.yaml");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().message, "sensor.yaml: key 'camera_matrix' is missing (expected a 3x3 matrix)");
  EXPECT_FALSE(SensorModel::parse_yaml("%YAML:1.0\nimage_width: 0\n", "s.yaml"));
  EXPECT_FALSE(SensorModel::parse_yaml("not yaml at all: [", "s.yaml"));
}

TEST(SensorModel, NormalizeInvertsDistortAndLaserPointsLieOnThePlane) {
  const SensorModel s = default_sim_world().sensor;
  std::vector<Eigen::Vector2d> px = {{0, 0}, {1279, 1023}, {640, 512}, {100, 900}, {1200, 40}};
  const auto n = s.normalize(px);
  const auto back = s.distort(n);
  for (size_t i = 0; i < px.size(); ++i) EXPECT_LT((back[i] - px[i]).norm(), 1e-6) << i;
  // A laser-plane point projects to a pixel whose ray meets the laser plane at that point again.
  for (const Eigen::Vector3d& p_laser :
       {Eigen::Vector3d(7.0, 0.0, 83.0), Eigen::Vector3d(-19.0, 0.0, 56.0)}) {
    const auto pixel = s.pixel_of(p_laser);
    ASSERT_TRUE(pixel);
    const auto seen = s.laser_point(*pixel);
    ASSERT_TRUE(seen);
    EXPECT_LT((*seen - p_laser).norm(), 1e-6);
  }
  // The middle of the measuring range is seen near the middle of the image (the camera aims there).
  EXPECT_LT((*s.pixel_of({0, 0, 80}) - Eigen::Vector2d(641.3, 509.8)).norm(), 1.0);
}

// A circle of radius r on a plane seen by a pinhole camera (normalised coordinates).
struct ProjectedCircle {
  std::vector<Eigen::Vector2d> points;
  Eigen::Vector3d normal;
  Eigen::Vector2d centre;
};

ProjectedCircle project_circle(const Eigen::Isometry3d& T_camera_target, double r) {
  ProjectedCircle out;
  for (int k = 0; k < 90; ++k) {
    const double a = 2 * std::numbers::pi * k / 90;
    const Eigen::Vector3d p = T_camera_target * Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0);
    out.points.push_back(p.head<2>() / p.z());
  }
  out.normal = T_camera_target.linear().col(2);
  const Eigen::Vector3d c = T_camera_target.translation();
  out.centre = c.head<2>() / c.z();
  return out;
}

TEST(Conic, TrueCentreIsThePoleOfTheVanishingLine) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, 0.3, 0).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(10, -5, 100);
  const ProjectedCircle pc = project_circle(T, 17.5);
  const auto C = fit_ellipse(pc.points);
  ASSERT_TRUE(C);
  for (const auto& p : pc.points) EXPECT_LT(sampson_distance(*C, p), 1e-9);
  // The ellipse centre is not the centre's image...
  EXPECT_GT((conic_centre(*C) - pc.centre).norm() * 1250.0, 10.0);
  // ...the pole of the vanishing line is, and one of the two circular sections is the plate.
  EXPECT_LT((pole(*C, pc.normal) - pc.centre).norm(), 1e-9);
  const auto normals = circle_plane_normals(*C);
  const double best = std::min(std::abs(std::abs(normals[0].dot(pc.normal)) - 1.0),
                               std::abs(std::abs(normals[1].dot(pc.normal)) - 1.0));
  EXPECT_LT(best, 1e-9);
}

TEST(Conic, FrontalViewHasOneNormal) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0, 0, 120);
  const auto C = fit_ellipse(project_circle(T, 17.5).points);
  ASSERT_TRUE(C);
  for (const auto& n : circle_plane_normals(*C)) EXPECT_NEAR(std::abs(n.z()), 1.0, 1e-6);
  EXPECT_FALSE(fit_ellipse({{0, 0}, {1, 0}, {2, 0}, {3, 0}, {4, 0}}));
}

TEST(PosePlan, PutsTheCentreWhereItSaysAndDeterminesX) {
  const SimWorld w = default_sim_world();
  PosePlanOptions o;
  const auto plan = plan_poses(w.T_base_target, w.T_flange_sensor, w.target, o, &w.sensor);
  ASSERT_EQ(plan.size(), 18u);
  std::vector<Observation> obs;
  double x_min = 1e9, x_max = -1e9, z_min = 1e9, z_max = -1e9;
  for (size_t i = 0; i < plan.size(); ++i) {
    const Eigen::Isometry3d T_sensor_target =
        (plan[i].flange.to_isometry() * w.T_flange_sensor).inverse() * w.T_base_target;
    EXPECT_LT((T_sensor_target.translation() - plan[i].p_sensor).norm(), 1e-9);
    // The laser line on the plate (laser plane meets plate: perpendicular to both normals) runs at the
    // planned angle, whatever the tilts.
    const Eigen::Vector3d y_in_target = T_sensor_target.inverse().linear().col(1);
    const Eigen::Vector3d line = y_in_target.cross(Eigen::Vector3d::UnitZ()).normalized();
    const double angle = std::atan2(line.y(), line.x()) * 180 / std::numbers::pi;
    EXPECT_NEAR(std::abs(wrap_deg(2.0 * (angle - plan[i].line_angle_deg))), 0.0, 1e-6);  // modulo 180
    x_min = std::min(x_min, plan[i].p_sensor.x()), x_max = std::max(x_max, plan[i].p_sensor.x());
    z_min = std::min(z_min, plan[i].p_sensor.z()), z_max = std::max(z_max, plan[i].p_sensor.z());
    obs.push_back({std::to_string(i), plan[i].flange, plan[i].p_sensor, 0});
  }
  EXPECT_GT(x_max - x_min, 30.0);
  EXPECT_GT(z_max - z_min, 35.0);
  const auto r = solve(obs);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(r->observability.condition_number, 20.0);
  EXPECT_TRUE(r->warnings.empty()) << r->warnings.front();
}

TEST(DatasetJson, RoundTripAndErrors) {
  Dataset ds;
  ds.captures.push_back({"0001", EpsonPose{1, 2, 3, 4, 5, 6}, "images/0001-on.png", "images/0001-off.png"});
  auto back = parse_dataset_json(dataset_json(ds), "dataset.json");
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_EQ(back->captures.size(), 1u);
  EXPECT_DOUBLE_EQ(back->captures[0].pose.w_deg, 6.0);
  EXPECT_EQ(back->captures[0].laser_off, "images/0001-off.png");
  EXPECT_DOUBLE_EQ(back->target.diameter_mm, 35.0);

  auto err = [](std::string_view text) {
    auto r = parse_dataset_json(text, "d.json");
    return r ? std::string() : r.error().message;
  };
  EXPECT_NE(err("{").find("d.json: not JSON"), std::string::npos);
  EXPECT_EQ(err(R"({"format": "other/1"})"), "d.json: format is 'other/1', expected 'handeye-dataset/1'");
  const std::string head = R"({"format": "handeye-dataset/1", "sensor": "sensor.yaml", )"
                           R"("target": {"kind": "circle", "diameter_mm": 35.0}, )";
  EXPECT_EQ(err(head + R"("captures": [{"id": "1", "pose": [1, 2, 3], "laser_on": "a", "laser_off": "b"}]})"),
            "d.json: captures[0]: field 'pose' must be [X, Y, Z, U, V, W]");
  EXPECT_EQ(err(head + R"("captures": [{"id": "1", "pose": [1, 2, 3, 4, 5, 6], "laser_on": "a"}]})"),
            "d.json: captures[0]: field 'laser_off' is missing");
  EXPECT_EQ(
      err(head + R"("captures": [{"id": "1", "pose": [1, 2, 3, 4, 5, 6], "laser_on": "a", "laser_off": "b"},)"
                 R"({"id": "1", "pose": [1, 2, 3, 4, 5, 6], "laser_on": "a", "laser_off": "b"}]})"),
      "d.json: captures[1]: id '1' appears twice");
}

// A capture may carry the joints the controller reported with its pose (DESIGN.md 13); a dataset recorded
// without them reads as before, and writes none.
TEST(DatasetJson, JointsRoundTripAndAreOptional) {
  Dataset ds;
  ds.captures.push_back({"0001", EpsonPose{1, 2, 3, 4, 5, 6}, "images/0001-on.png", "images/0001-off.png",
                         Joints{90.0, -12.5, 30.25, 0.0, -72.0001, 180.0}});
  ds.captures.push_back({"0002", EpsonPose{1, 2, 3, 4, 5, 6}, "images/0002-on.png", "images/0002-off.png"});
  const std::string written_text = dataset_json(ds);
  const nlohmann::json written = nlohmann::json::parse(written_text);
  EXPECT_EQ(written["captures"][0]["joints"], nlohmann::json({90.0, -12.5, 30.25, 0.0, -72.0001, 180.0}));
  EXPECT_FALSE(written["captures"][1].contains("joints"));
  auto back = parse_dataset_json(written_text, "dataset.json");
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_EQ(back->captures.size(), 2u);
  ASSERT_TRUE(back->captures[0].joints);
  EXPECT_EQ(*back->captures[0].joints, (Joints{90.0, -12.5, 30.25, 0.0, -72.0001, 180.0}));
  EXPECT_FALSE(back->captures[1].joints);

  auto err = [](std::string_view joints) {
    const std::string text = std::string(R"({"format": "handeye-dataset/1", "sensor": "sensor.yaml", )"
                                         R"("target": {"kind": "circle", "diameter_mm": 35.0}, )"
                                         R"("captures": [{"id": "0007", "pose": [1, 2, 3, 4, 5, 6], )"
                                         R"("laser_on": "a", "laser_off": "b", "joints": )") +
                             std::string(joints) + "}]}";
    auto r = parse_dataset_json(text, "runs/x/dataset.json");
    return r ? std::string() : r.error().message;
  };
  EXPECT_EQ(err("[1, 2, 3, 4, 5]"),
            "runs/x/dataset.json: captures[0] (capture '0007'): field 'joints' must be [q1, q2, q3, q4, q5, "
            "q6] (degrees), got array of 5 elements");
  EXPECT_NE(err("[1, 2, 3, 4, 5, 6, 7]").find("got array of 7 elements"), std::string::npos);
  EXPECT_NE(err("null").find("field 'joints' must be [q1"), std::string::npos);
  EXPECT_EQ(err(R"([1, 2, 3, "4", 5, 6])"),
            "runs/x/dataset.json: captures[0] (capture '0007'): field 'joints' element 3 is not a finite "
            "number: \"4\"");
  EXPECT_EQ(err("[1, 2, 3, 4, 5, 6]"), "");
}

// A robot run's capture says which of its two boards it shows (DESIGN.md 13): 1 or 2, and nothing else.
TEST(DatasetJson, TheBoardOfACaptureRoundTripsAndIsOneOrTwo) {
  Dataset ds;
  ds.chessboard = ChessboardSpec{};
  ds.captures.push_back({"0001", EpsonPose{}, "a", "b", Joints{}, 2});
  ds.captures.push_back({"0002", EpsonPose{}, "c", "d"});
  const std::string text = dataset_json(ds);
  EXPECT_EQ(nlohmann::json::parse(text)["captures"][0]["board"], 2);
  EXPECT_FALSE(nlohmann::json::parse(text)["captures"][1].contains("board"));
  auto back = parse_dataset_json(text, "dataset.json");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->captures[0].board, 2);
  EXPECT_EQ(back->captures[1].board, std::nullopt);
  for (const char* bad : {"0", "3", "1.5", "\"2\""}) {
    nlohmann::json doc = nlohmann::json::parse(text);
    doc["captures"][0]["board"] = nlohmann::json::parse(bad);
    auto r = parse_dataset_json(doc.dump(), "runs/r/dataset.json");
    ASSERT_FALSE(r) << bad;
    EXPECT_EQ(
        r.error().message,
        std::string("runs/r/dataset.json: captures[0] (capture '0001'): field 'board' must be 1 or 2, got ") +
            bad);
  }
}

// A capture's timing_ms (DESIGN.md 15) round-trips to a tenth of a millisecond; a part missing, negative
// or no number is an error naming it.
TEST(DatasetJson, TheTimingOfACaptureRoundTripsAndHasEveryPart) {
  Dataset ds;
  ds.captures.push_back(
      {"0001", EpsonPose{}, "a", "b", std::nullopt, std::nullopt,
       CaptureTiming{
           .move = 412.34, .settle = 20, .laser = 61.06, .grab = 98.5, .measure = 33.3, .write = 75}});
  ds.captures.push_back({"0002", EpsonPose{}, "c", "d"});
  const std::string text = dataset_json(ds);
  EXPECT_EQ(
      nlohmann::json::parse(text)["captures"][0]["timing_ms"],
      nlohmann::json::parse(
          R"({"move": 412.3, "settle": 20.0, "laser": 61.1, "grab": 98.5, "measure": 33.3, "write": 75.0})"));
  EXPECT_FALSE(nlohmann::json::parse(text)["captures"][1].contains("timing_ms"));
  auto back = parse_dataset_json(text, "dataset.json");
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_TRUE(back->captures[0].timing);
  EXPECT_DOUBLE_EQ(back->captures[0].timing->total(), 412.3 + 20.0 + 61.1 + 98.5 + 33.3 + 75.0);
  EXPECT_FALSE(back->captures[1].timing);
  const struct {
    const char* part;
    const char* value;
    const char* said;
  } bad[] = {{"grab", nullptr, "'grab' is missing"},
             {"write", "-1", "'write' is -1"},
             {"move", "\"5\"", "'move' is \"5\""}};
  for (const auto& b : bad) {
    nlohmann::json doc = nlohmann::json::parse(text);
    if (b.value)
      doc["captures"][0]["timing_ms"][b.part] = nlohmann::json::parse(b.value);
    else
      doc["captures"][0]["timing_ms"].erase(b.part);
    auto r = parse_dataset_json(doc.dump(), "runs/r/dataset.json");
    ASSERT_FALSE(r) << b.part;
    EXPECT_NE(r.error().message.find(
                  "runs/r/dataset.json: captures[0] (capture '0001'): field 'timing_ms' must be"),
              std::string::npos)
        << r.error().message;
    EXPECT_NE(r.error().message.find(b.said), std::string::npos) << r.error().message;
  }
}

// The dataset names the controller's nominal model (DESIGN.md 13), and a model that does not give the
// reported poses from the joints is not the controller's.
TEST(DatasetJson, TheRobotModelRoundTripsAndMustGiveTheReportedPoses) {
  RobotModel model;
  model.joints = {DhJoint{100, -90, 320, 0}, DhJoint{400, 0, 0, -90}, DhJoint{0, -90, 0, 0},
                  DhJoint{0, 90, 400, 0},    DhJoint{0, -90, 0, 0},   DhJoint{0, 0, 65, 0}};
  const Joints q{90.0, 10.0, -20.0, 5.0, 80.0, -30.0}, r{80.0, 0.0, 0.0, 0.0, 90.0, 0.0};
  Dataset ds;
  ds.robot_model = model;
  ds.captures.push_back({"0001", EpsonPose::from_isometry(model.flange(q)), "a", "b", q});
  ds.captures.push_back({"0002", EpsonPose::from_isometry(model.flange(r)), "c", "d", r});
  auto back = parse_dataset_json(dataset_json(ds), "dataset.json");
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_TRUE(back->robot_model);
  for (int i = 0; i < kRobotParameters; ++i) EXPECT_EQ(parameter(*back->robot_model, i), parameter(model, i));
  EXPECT_TRUE(check_robot_model(*back, "dataset.json"));

  back->robot_model->joints[1].a_mm += 0.05;  // another arm's upper arm: 0.05 mm longer
  const auto wrong = check_robot_model(*back, "dataset.json");
  ASSERT_FALSE(wrong);
  EXPECT_NE(wrong.error().message.find(
                "dataset.json: robot.model is not the controller's: from the joints of capture"),
            std::string::npos)
      << wrong.error().message;

  nlohmann::json doc = nlohmann::json::parse(dataset_json(ds));
  doc["robot"]["model"]["joints"][5].erase("d_mm");
  const auto bad = parse_dataset_json(doc.dump(), "dataset.json");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "dataset.json: robot.model: joints[5].d_mm: expected a finite number");
}

}  // namespace
}  // namespace handeye
