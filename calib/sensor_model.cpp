#include "calib/sensor_model.hpp"

#include <fmt/format.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include <algorithm>
#include <cctype>
#include <cstdint>

namespace handeye {
namespace {

// Reads a matrix node of the expected shape, or says which key is wrong and how.
Result<cv::Mat> read_matrix(const cv::FileStorage& fs, const char* key, int rows, int cols,
                            std::string_view source) {
  const cv::FileNode node = fs[key];
  if (node.empty())
    return fail(ErrorKind::invalid,
                fmt::format("{}: key '{}' is missing (expected a {}x{} matrix)", source, key, rows, cols));
  const auto wrong_shape = [&](int r, int c) {
    return fail(ErrorKind::invalid,
                fmt::format("{}: key '{}' is {}x{}, expected {}x{}", source, key, r, c, rows, cols));
  };
  // The declared shape first: OpenCV allocates what the node says before it reads the data (rows: 100000
  // and cols: 100000 asked for 80 GB).
  if (node.isMap()) {
    const int declared_rows = node["rows"], declared_cols = node["cols"];
    if (std::int64_t{declared_rows} * declared_cols != std::int64_t{rows} * cols)
      return wrong_shape(declared_rows, declared_cols);
  }
  cv::Mat m;
  try {
    node >> m;
  } catch (const cv::Exception&) {
    return fail(ErrorKind::invalid,
                fmt::format("{}: key '{}' is not a matrix (expected {}x{})", source, key, rows, cols));
  }
  // One channel: a 4x4 of three would reshape to 4x12, and overrun the Eigen 4x4 it is copied into.
  if (m.channels() != 1)
    return fail(ErrorKind::invalid,
                fmt::format("{}: key '{}' has {} channels, expected a {}x{} matrix of numbers", source, key,
                            m.channels(), rows, cols));
  if (m.empty() || m.total() != static_cast<size_t>(rows * cols)) return wrong_shape(m.rows, m.cols);
  m = m.reshape(1, rows);
  m.convertTo(m, CV_64F);
  if (!cv::checkRange(m))
    return fail(ErrorKind::invalid,
                fmt::format("{}: key '{}' has a value that is not a finite number", source, key));
  return m;
}

Result<int> read_positive_int(const cv::FileStorage& fs, const char* key, std::string_view source) {
  const cv::FileNode node = fs[key];
  if (node.empty() || !node.isInt() || static_cast<int>(node) <= 0)
    return fail(ErrorKind::invalid, fmt::format("{}: key '{}' must be a positive integer", source, key));
  return static_cast<int>(node);
}

cv::Mat camera_matrix_cv(const Eigen::Matrix3d& K) {
  cv::Mat m;
  cv::eigen2cv(K, m);
  return m;
}

cv::Mat distortion_cv(const std::array<double, 5>& d) {
  return cv::Mat(1, 5, CV_64F, const_cast<double*>(d.data())).clone();
}

// OpenCV 4.6's YAML parser loops for ever on some malformed text ("%YAML:1.0\n---l: 0\n1:.-data-\nx", found
// by the sensor_yaml fuzzer), so only lines of the shape sensor.yaml has reach it: the two header lines,
// then keys (an identifier and ':', at the start of a line or indented), comments, and the continuation
// lines of a matrix's data. The number (from 1) of the first other line, or 0.
size_t first_foreign_line(std::string_view text) {
  const auto is_key = [](std::string_view s) {
    const size_t colon = s.find(':');
    if (colon == 0 || colon == std::string_view::npos || (colon + 1 < s.size() && s[colon + 1] != ' '))
      return false;
    return std::isalpha(static_cast<unsigned char>(s[0])) &&
           std::all_of(s.begin(), s.begin() + colon,
                       [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
  };
  size_t number = 0;
  for (size_t pos = 0; pos < text.size(); ++number) {
    const size_t eol = std::min(text.find('\n', pos), text.size());
    std::string_view line = text.substr(pos, eol - pos);
    pos = eol + 1;
    if (line.ends_with('\r')) line.remove_suffix(1);
    const std::string_view body = line.substr(std::min(line.find_first_not_of(' '), line.size()));
    const bool ok = number == 0 ? line == "%YAML:1.0" || line == "%YAML 1.0"
                    : number == 1
                        ? line == "---"
                        : body.empty() || body.starts_with('#') || is_key(body) ||
                              (body.size() < line.size() &&
                               body.find_first_not_of("0123456789+-.eE,[] ") == std::string_view::npos);
    if (!ok) return number + 1;
  }
  return 0;
}

Result<SensorModel> read_model(const cv::FileStorage& fs, std::string_view source) {
  SensorModel s;
  auto w = read_positive_int(fs, "image_width", source);
  if (!w) return std::unexpected(w.error());
  auto h = read_positive_int(fs, "image_height", source);
  if (!h) return std::unexpected(h.error());
  auto K = read_matrix(fs, "camera_matrix", 3, 3, source);
  if (!K) return std::unexpected(K.error());
  auto D = read_matrix(fs, "distortion_coefficients", 1, 5, source);
  if (!D) return std::unexpected(D.error());
  auto T = read_matrix(fs, "T_camera_laser", 4, 4, source);
  if (!T) return std::unexpected(T.error());
  s.image_width = *w;
  s.image_height = *h;
  cv::cv2eigen(*K, s.camera_matrix);
  for (int i = 0; i < 5; ++i) s.distortion[i] = D->at<double>(0, i);
  Eigen::Matrix4d T_e;
  cv::cv2eigen(*T, T_e);
  const Eigen::Matrix3d R = T_e.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0 ||
      (T_e.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12)
    return fail(
        ErrorKind::invalid,
        fmt::format("{}: key 'T_camera_laser' is not a rigid transform (rotation and last row 0 0 0 1)",
                    source));
  s.T_camera_laser.matrix() = T_e;
  if (s.camera_matrix(0, 0) <= 0 || s.camera_matrix(1, 1) <= 0 || s.camera_matrix(2, 2) != 1.0)
    return fail(
        ErrorKind::invalid,
        fmt::format("{}: key 'camera_matrix' must be [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0", source));
  return s;
}

}  // namespace

Result<SensorModel> SensorModel::parse_yaml(const std::string& text, std::string_view source) {
  if (const size_t line = first_foreign_line(text); line > 0)
    return fail(ErrorKind::invalid,
                fmt::format("{}:{}: not a line of sensor.yaml (expected %YAML:1.0, then ---, then key: value "
                            "lines and a matrix's numbers)",
                            source, line));
  // FileStorage throws on what it cannot parse, and asserts (throws) where a node is not of the kind asked
  // for (a document that was a list, before first_foreign_line()): all of it the file's fault.
  try {
    cv::FileStorage fs;
    fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened())
      return fail(ErrorKind::invalid, fmt::format("{}: not OpenCV FileStorage YAML", source));
    return read_model(fs, source);
  } catch (const cv::Exception& e) {
    return fail(ErrorKind::invalid, fmt::format("{}: not OpenCV FileStorage YAML ({})", source, e.err));
  }
}

std::string SensorModel::to_yaml() const {
  cv::FileStorage fs("sensor.yaml",
                     cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  fs << "image_width" << image_width << "image_height" << image_height;
  fs << "camera_matrix" << camera_matrix_cv(camera_matrix);
  fs << "distortion_coefficients" << distortion_cv(distortion);
  cv::Mat T;
  cv::eigen2cv(Eigen::Matrix4d(T_camera_laser.matrix()), T);
  fs << "T_camera_laser" << T;
  return fs.releaseAndGetString();
}

std::vector<Eigen::Vector2d> SensorModel::normalize(const std::vector<Eigen::Vector2d>& pixels) const {
  if (pixels.empty()) return {};
  std::vector<cv::Point2d> in(pixels.size()), out;
  for (size_t i = 0; i < pixels.size(); ++i) in[i] = {pixels[i].x(), pixels[i].y()};
  // The default five iterations leave up to ~0.1 px of error at the image corners; iterate to convergence.
  cv::undistortPoints(in, out, camera_matrix_cv(camera_matrix), distortion_cv(distortion), cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
  std::vector<Eigen::Vector2d> result(out.size());
  for (size_t i = 0; i < out.size(); ++i) result[i] = {out[i].x, out[i].y};
  return result;
}

std::vector<Eigen::Vector2d> SensorModel::distort(const std::vector<Eigen::Vector2d>& normalized) const {
  if (normalized.empty()) return {};
  std::vector<cv::Point3d> in(normalized.size());
  for (size_t i = 0; i < normalized.size(); ++i) in[i] = {normalized[i].x(), normalized[i].y(), 1.0};
  std::vector<cv::Point2d> out;
  cv::projectPoints(in, cv::Vec3d::zeros(), cv::Vec3d::zeros(), camera_matrix_cv(camera_matrix),
                    distortion_cv(distortion), out);
  std::vector<Eigen::Vector2d> result(out.size());
  for (size_t i = 0; i < out.size(); ++i) result[i] = {out[i].x, out[i].y};
  return result;
}

std::optional<Eigen::Vector2d> SensorModel::project(const Eigen::Vector3d& p_camera) const {
  if (p_camera.z() <= 0) return std::nullopt;
  return distort({p_camera.head<2>() / p_camera.z()}).front();
}

std::pair<Eigen::Vector3d, double> SensorModel::laser_plane_camera() const {
  const Eigen::Vector3d n = T_camera_laser.linear().col(1);  // y_L in the camera frame
  return {n, n.dot(T_camera_laser.translation())};
}

}  // namespace handeye

namespace handeye {

std::optional<Eigen::Vector3d> SensorModel::laser_point(const Eigen::Vector2d& pixel) const {
  const auto [n, d] = laser_plane_camera();
  const auto p = intersect(normalize({pixel}).front(), n, d);
  if (!p) return std::nullopt;
  return T_camera_laser.inverse() * *p;
}

std::optional<Eigen::Vector2d> SensorModel::pixel_of(const Eigen::Vector3d& p_laser) const {
  return project(T_camera_laser * p_laser);
}

}  // namespace handeye
