#include "calib/chessboard.hpp"

#include <fmt/format.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace handeye {

Result<void> ChessboardSpec::validate() const {
  if (cols < 3 || rows < 3 || cols > 100 || rows > 100)
    return fail(ErrorKind::invalid,
                fmt::format("chessboard inner_corners must be 3..100 each, got [{}, {}]", cols, rows));
  if ((cols + rows) % 2 == 0)
    return fail(
        ErrorKind::invalid,
        fmt::format("chessboard inner_corners [{}, {}]: one must be odd and the other even, or a view "
                    "cannot tell the board from its half turn",
                    cols, rows));
  if (!(square_mm > 0.0) || !(margin_mm >= 0.0))
    return fail(ErrorKind::invalid, "chessboard square_mm must be > 0 and margin_mm >= 0");
  return {};
}

Eigen::Vector3d ChessboardSpec::corner(int i, int j) const {
  return {(i - (cols - 1) / 2.0) * square_mm, (j - (rows - 1) / 2.0) * square_mm, 0.0};
}

std::vector<Eigen::Vector3d> ChessboardSpec::corners() const {
  std::vector<Eigen::Vector3d> out;
  out.reserve(static_cast<size_t>(cols) * rows);
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < cols; ++i) out.push_back(corner(i, j));
  return out;
}

bool ChessboardSpec::black_at(double x_mm, double y_mm) const {
  const int a = static_cast<int>(std::floor(x_mm / square_mm + (cols - 1) / 2.0)) + 1;
  const int b = static_cast<int>(std::floor(y_mm / square_mm + (rows - 1) / 2.0)) + 1;
  if (a < 0 || a > cols || b < 0 || b > rows) return false;
  return (a + b) % 2 == 0;
}

namespace {

// The mean level of a 5x5 patch around a pixel (clamped to the image).
double patch_level(const cv::Mat& image8, const Eigen::Vector2d& at) {
  const cv::Rect r =
      cv::Rect(static_cast<int>(std::lround(at.x())) - 2, static_cast<int>(std::lround(at.y())) - 2, 5, 5) &
      cv::Rect(0, 0, image8.cols, image8.rows);
  return r.area() > 0 ? cv::mean(image8(r))[0] : 0.0;
}

}  // namespace

ChessboardDetection detect_chessboard(const cv::Mat& image, const ChessboardSpec& spec) {
  ChessboardDetection d;
  if (image.empty() || image.channels() != 1 || (image.depth() != CV_8U && image.depth() != CV_16U)) {
    d.reason = "not a single-channel 8- or 16-bit image";
    return d;
  }
  cv::Mat image8 = image;
  if (image.depth() == CV_16U) image.convertTo(image8, CV_8U, 1.0 / 257.0);
  // The sector-based detector finds the grid; the gradient refinement then gives each corner to a few
  // hundredths of a pixel (SB's own CALIB_CB_ACCURACY does as well at six times the time).
  std::vector<cv::Point2f> found;
  if (!cv::findChessboardCornersSB(image8, cv::Size(spec.cols, spec.rows), found, 0) ||
      found.size() != static_cast<size_t>(spec.cols) * spec.rows) {
    d.reason = fmt::format("the chessboard ({} x {} inner corners) is not found whole", spec.cols, spec.rows);
    return d;
  }
  cv::cornerSubPix(image8, found, cv::Size(4, 4), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 0.001));
  auto at = [&](int i, int j) {
    const cv::Point2f& p = found[static_cast<size_t>(j) * spec.cols + i];
    return Eigen::Vector2d(p.x, p.y);
  };
  // Board z towards the camera: x (columns) then y (rows) turn clockwise in the image (v down). The
  // detector may have numbered the columns the other way: a mirror image, read from the board's back.
  const Eigen::Vector2d ux = at(spec.cols - 1, 0) - at(0, 0), uy = at(0, spec.rows - 1) - at(0, 0);
  const bool mirrored = ux.x() * uy.y() - ux.y() * uy.x() > 0.0;
  std::vector<Eigen::Vector2d> corners;
  corners.reserve(found.size());
  for (int j = 0; j < spec.rows; ++j)
    for (int i = 0; i < spec.cols; ++i) corners.push_back(at(mirrored ? spec.cols - 1 - i : i, j));
  // Square (1, 1) is black; if it is the lighter of it and its neighbour (2, 1), the board is half-turned.
  auto c = [&](int i, int j) { return corners[static_cast<size_t>(j) * spec.cols + i]; };
  const Eigen::Vector2d s11 = (c(0, 0) + c(1, 0) + c(0, 1) + c(1, 1)) / 4.0;
  const Eigen::Vector2d s21 = (c(1, 0) + c(2, 0) + c(1, 1) + c(2, 1)) / 4.0;
  if (patch_level(image8, s11) > patch_level(image8, s21)) std::reverse(corners.begin(), corners.end());
  d.corners = std::move(corners);
  return d;
}

}  // namespace handeye
