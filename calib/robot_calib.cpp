#include "calib/robot_calib.hpp"

#include "calib/pose_prior.hpp"
#include "core/epson_pose.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <fmt/format.h>

#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace handeye {
namespace {

constexpr int kPoseSize = 6;  // a rotation vector on top of the start's rotation, then the translation

template <typename T>
Eigen::Matrix<T, 4, 4> pose_matrix(const T* v, const Eigen::Matrix3d& R0) {
  Eigen::Matrix<T, 3, 3> R;
  ceres::AngleAxisToRotationMatrix(v, R.data());  // column-major, as Eigen's default
  Eigen::Matrix<T, 4, 4> M = Eigen::Matrix<T, 4, 4>::Identity();
  M.template topLeftCorner<3, 3>() = R * R0.cast<T>();
  M.template topRightCorner<3, 1>() << v[3], v[4], v[5];
  return M;
}

template <typename T>
Eigen::Matrix<T, 4, 4> rigid_inverse(const Eigen::Matrix<T, 4, 4>& M) {
  Eigen::Matrix<T, 4, 4> I = Eigen::Matrix<T, 4, 4>::Identity();
  I.template topLeftCorner<3, 3>() = M.template topLeftCorner<3, 3>().transpose();
  I.template topRightCorner<3, 1>() = -I.template topLeftCorner<3, 3>() * M.template topRightCorner<3, 1>();
  return I;
}

// One view's corners through the camera where the arm (nominal + delta) puts it at the view's joints, the
// flange off that by the view's own repeatability error E: p_C = (F E X T_laser_camera)^-1 B p_G, projected
// with the sensor's camera, in units of the corners' noise.
class ViewCost {
 public:
  ViewCost(const RobotModel& nominal, const RobotCalibView& view, const std::vector<Eigen::Vector3d>& object,
           const Eigen::Matrix3d& R_x0, const Eigen::Matrix3d& R_b0, const SensorModel& sensor,
           double sigma_px)
      : nominal_(nominal),
        view_(view),
        object_(object),
        R_x0_(R_x0),
        R_b0_(R_b0),
        sensor_(sensor),
        T_laser_camera_(sensor.T_camera_laser.inverse().matrix()),
        sigma_px_(sigma_px) {}

  template <typename T>
  bool operator()(const T* delta, const T* x, const T* b, const T* e, T* residual) const {
    const Eigen::Matrix<T, 4, 4> camera = flange_matrix(nominal_, delta, view_.joints) *
                                          pose_matrix(e, Eigen::Matrix3d::Identity()) *
                                          pose_matrix(x, R_x0_) * T_laser_camera_.cast<T>();
    const Eigen::Matrix<T, 4, 4> camera_board = rigid_inverse(camera) * pose_matrix(b, R_b0_);
    for (size_t c = 0; c < object_.size(); ++c) {
      const Eigen::Matrix<T, 3, 1> p = camera_board.template topLeftCorner<3, 3>() * object_[c].cast<T>() +
                                       camera_board.template topRightCorner<3, 1>();
      T pixel[2];
      project_brown(sensor_, p.data(), pixel);
      residual[2 * c] = (pixel[0] - T(view_.corners[c].x())) / T(sigma_px_);
      residual[2 * c + 1] = (pixel[1] - T(view_.corners[c].y())) / T(sigma_px_);
    }
    return true;
  }

 private:
  const RobotModel& nominal_;
  const RobotCalibView& view_;
  const std::vector<Eigen::Vector3d>& object_;
  Eigen::Matrix3d R_x0_, R_b0_;
  const SensorModel& sensor_;
  Eigen::Matrix4d T_laser_camera_;
  double sigma_px_;
};

std::array<double, kPoseSize> start_of(const Eigen::Isometry3d& T) {
  return {0.0, 0.0, 0.0, T.translation().x(), T.translation().y(), T.translation().z()};
}

Eigen::Isometry3d isometry_of(const std::array<double, kPoseSize>& v, const Eigen::Matrix3d& R0) {
  return Eigen::Isometry3d(pose_matrix(v.data(), R0));
}

// The identified parameters' Jacobian with X and the boards projected out, columns in units of a typical
// error: its singular values.
Eigen::VectorXd identification_singular_values(ceres::Problem& problem,
                                               const std::vector<ceres::ResidualBlockId>& corners,
                                               double* delta, const std::vector<double*>& others,
                                               int identified) {
  ceres::Problem::EvaluateOptions eval;
  eval.residual_blocks = corners;
  eval.parameter_blocks = {delta};
  eval.parameter_blocks.insert(eval.parameter_blocks.end(), others.begin(), others.end());
  ceres::CRSMatrix crs;
  problem.Evaluate(eval, nullptr, nullptr, nullptr, &crs);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r)
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) J(r, crs.cols[k]) = crs.values[k];
  Eigen::MatrixXd J_dh = J.leftCols(identified);
  const Eigen::MatrixXd J_other = J.rightCols(J.cols() - identified);
  const std::vector<int> fixed = robot_calib_fixed_parameters();
  for (int k = 0, column = 0; k < kRobotParameters; ++k) {
    if (std::find(fixed.begin(), fixed.end(), k) != fixed.end()) continue;
    J_dh.col(column++) *= k % 2 == 0 ? 0.1 : 0.02;  // a and d in mm, alpha and theta in deg
  }
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(J_other);
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(J.rows(), J_other.cols());
  const Eigen::MatrixXd projected = J_dh - Q * (Q.transpose() * J_dh);
  return Eigen::JacobiSVD<Eigen::MatrixXd>(projected).singularValues();
}

// One joint configuration's flange under the truth against base F_model flange, at the flange and at
// 300 mm along its axes.
class GaugeCost {
 public:
  GaugeCost(const Eigen::Matrix4d& truth, const Eigen::Matrix4d& model) : truth_(truth), model_(model) {}
  static constexpr double kReachMm = 300.0;

  template <typename T>
  bool operator()(const T* base, const T* flange, T* residual) const {
    const Eigen::Matrix<T, 4, 4> M = pose_matrix(base, Eigen::Matrix3d::Identity()) * model_.cast<T>() *
                                     pose_matrix(flange, Eigen::Matrix3d::Identity());
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector4d p(0, 0, 0, 1);
      if (k > 0) p(k - 1) = kReachMm;
      const Eigen::Matrix<T, 4, 1> d = M * p.cast<T>() - (truth_ * p).cast<T>();
      for (int i = 0; i < 3; ++i) residual[3 * k + i] = d(i);
    }
    return true;
  }

 private:
  Eigen::Matrix4d truth_, model_;
};

}  // namespace

RobotGauge robot_gauge(const RobotModel& truth, const RobotModel& model, const std::vector<Joints>& q) {
  std::array<double, kPoseSize> base{}, flange{};
  ceres::Problem problem;
  for (const Joints& joints : q)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GaugeCost, 12, kPoseSize, kPoseSize>(
                                 new GaugeCost(truth.flange(joints).matrix(), model.flange(joints).matrix())),
                             nullptr, base.data(), flange.data());
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const double points = 4.0 * static_cast<double>(std::max<size_t>(q.size(), 1));
  return {isometry_of(base, I), isometry_of(flange, I), std::sqrt(2.0 * summary.final_cost / points)};
}

nlohmann::json robot_calib_json(const RobotCalibResult& r, const std::vector<RobotCalibView>& views) {
  nlohmann::json X = nlohmann::json::array();
  for (int row = 0; row < 4; ++row)
    X.push_back({r.T_flange_sensor(row, 0), r.T_flange_sensor(row, 1), r.T_flange_sensor(row, 2),
                 r.T_flange_sensor(row, 3)});
  const EpsonPose tool = EpsonPose::from_isometry(r.T_flange_sensor);
  nlohmann::json per_view = nlohmann::json::array();
  for (size_t i = 0; i < views.size() && i < r.view_rms_px.size(); ++i)
    per_view.push_back({{"id", views[i].id}, {"board", views[i].board}, {"rms_px", r.view_rms_px[i]}});
  return {{"format", "handeye-robot-calib/1"},
          {"robot", robot_model_json(r.robot)},
          {"T_flange_sensor", X},
          {"tool_xyzuvw", {tool.x_mm, tool.y_mm, tool.z_mm, tool.u_deg, tool.v_deg, tool.w_deg}},
          {"identified", r.identified},
          {"fixed", r.fixed},
          {"singular_values", std::vector<double>(r.singular_values.data(),
                                                  r.singular_values.data() + r.singular_values.size())},
          {"reprojection_rms_px", {{"nominal", r.rms_nominal_px}, {"corrected", r.rms_corrected_px}}},
          {"views", per_view},
          {"termination", r.termination}};
}

std::vector<int> robot_calib_fixed_parameters() {
  // parameter() order: joint i's a, alpha, d, theta at 4i .. 4i + 3.
  return {2, 3, 10, 20, 21, 22, 23};  // j1.d, j1.theta; j3.d; j6.*
}

Result<RobotCalibResult> calibrate_robot(const std::vector<RobotCalibView>& views,
                                         const ChessboardSpec& board, const SensorModel& sensor,
                                         const RobotModel& nominal, const RobotCalibStart& start,
                                         const RobotCalibOptions& options) {
  if (!(options.flange_noise_mm > 0.0 && options.flange_noise_deg > 0.0 && options.sigma_px > 0.0))
    return fail(
        ErrorKind::invalid,
        fmt::format("the robot's repeatability ({} mm, {} deg) and the corners' noise ({} px) must be "
                    "above 0",
                    options.flange_noise_mm, options.flange_noise_deg, options.sigma_px));
  constexpr size_t kMinViews = 10;
  if (views.size() < kMinViews)
    return fail(ErrorKind::invalid,
                fmt::format("{} views; a robot calibration needs at least {}", views.size(), kMinViews));
  const std::vector<Eigen::Vector3d> object = board.corners();
  for (const RobotCalibView& v : views) {
    if (v.board < 0 || v.board >= static_cast<int>(start.T_base_board.size()))
      return fail(ErrorKind::invalid,
                  fmt::format("view '{}' is of board {}, which has no start pose", v.id, v.board));
    if (v.corners.size() != object.size())
      return fail(ErrorKind::invalid, fmt::format("view '{}' has {} corners, the board {}", v.id,
                                                  v.corners.size(), object.size()));
  }
  std::array<double, kRobotParameters> delta{};
  std::array<double, kPoseSize> x = start_of(start.T_flange_sensor);
  std::vector<std::array<double, kPoseSize>> boards;
  for (const Eigen::Isometry3d& B : start.T_base_board) boards.push_back(start_of(B));
  const Eigen::Matrix3d R_x0 = start.T_flange_sensor.linear();

  std::vector<std::array<double, kPoseSize>> flange_errors(views.size(), std::array<double, kPoseSize>{});
  const PosePrior prior{options.flange_noise_deg * std::numbers::pi / 180.0, options.flange_noise_mm};
  ceres::Problem problem;
  std::vector<ceres::ResidualBlockId> corner_blocks;
  for (size_t i = 0; i < views.size(); ++i) {
    const RobotCalibView& v = views[i];
    auto* cost = new ceres::AutoDiffCostFunction<ViewCost, ceres::DYNAMIC, kRobotParameters, kPoseSize,
                                                 kPoseSize, kPoseSize>(
        new ViewCost(nominal, v, object, R_x0, start.T_base_board[v.board].linear(), sensor,
                     options.sigma_px),
        static_cast<int>(2 * object.size()));
    corner_blocks.push_back(problem.AddResidualBlock(cost, nullptr, delta.data(), x.data(),
                                                     boards[v.board].data(), flange_errors[i].data()));
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<PosePrior, kPoseSize, kPoseSize>(new PosePrior(prior)), nullptr,
        flange_errors[i].data());
  }
  const std::vector<int> fixed = robot_calib_fixed_parameters();
  problem.SetManifold(delta.data(), new ceres::SubsetManifold(kRobotParameters, fixed));

  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = options.max_iterations;
  // The model's own reprojection: every view where the arm puts it, without its repeatability error.
  const std::array<double, kPoseSize> no_error{};
  const auto view_rms = [&](size_t i) {
    std::vector<double> residual(2 * object.size());
    ViewCost(nominal, views[i], object, R_x0, start.T_base_board[views[i].board].linear(), sensor,
             options.sigma_px)(delta.data(), x.data(), boards[views[i].board].data(), no_error.data(),
                               residual.data());
    double sum = 0.0;
    for (double e : residual) sum += e * e;
    return options.sigma_px * std::sqrt(sum / static_cast<double>(object.size()));
  };
  const auto rms_px = [&] {
    double sum = 0.0;
    for (size_t i = 0; i < views.size(); ++i) sum += std::pow(view_rms(i), 2);
    return std::sqrt(sum / static_cast<double>(views.size()));
  };
  RobotCalibResult r;
  ceres::Solver::Summary summary;
  // First X and the boards under the nominal model, the views as the controller reports them.
  problem.SetParameterBlockConstant(delta.data());
  for (auto& e : flange_errors) problem.SetParameterBlockConstant(e.data());
  ceres::Solve(solver, &problem, &summary);
  r.rms_nominal_px = rms_px();
  problem.SetParameterBlockVariable(delta.data());
  for (auto& e : flange_errors) problem.SetParameterBlockVariable(e.data());
  ceres::Solve(solver, &problem, &summary);
  r.rms_corrected_px = rms_px();
  r.termination = fmt::format("{}, {} iterations", ceres::TerminationTypeToString(summary.termination_type),
                              summary.iterations.size());

  r.robot = nominal;
  for (int k = 0; k < kRobotParameters; ++k) {
    parameter(r.robot, k) += delta[k];
    const bool held = std::find(fixed.begin(), fixed.end(), k) != fixed.end();
    (held ? r.fixed : r.identified).push_back(parameter_name(k));
  }
  r.T_flange_sensor = isometry_of(x, R_x0);
  for (size_t b = 0; b < boards.size(); ++b)
    r.T_base_board.push_back(isometry_of(boards[b], start.T_base_board[b].linear()));
  std::vector<double*> others{x.data()};
  for (auto& b : boards) others.push_back(b.data());
  r.singular_values = identification_singular_values(problem, corner_blocks, delta.data(), others,
                                                     kRobotParameters - static_cast<int>(fixed.size()));
  for (size_t i = 0; i < views.size(); ++i) r.view_rms_px.push_back(view_rms(i));
  return r;
}

}  // namespace handeye
