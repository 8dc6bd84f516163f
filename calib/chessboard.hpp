#pragma once
// The chessboard of the sensor calibration (DESIGN.md section 9). Frame G: origin at the centre of the
// inner-corner grid, x along the columns, y along the rows, z towards the sensor; inner corner (i, j) at
// ((i - (cols-1)/2) s, (j - (rows-1)/2) s, 0). Square (a, b), a = 0..cols, b = 0..rows, lies between
// corner columns a-1 and a and rows b-1 and b; it is black when a + b is even. With one of cols, rows odd
// and the other even, a half turn of the board changes the colour of every square, so a view tells the
// board's orientation.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace handeye {

struct ChessboardSpec {
  int cols = 11;  // inner corners along x
  int rows = 8;   // inner corners along y
  double square_mm = 5.0;
  double margin_mm = 5.0;  // white border around the outer squares

  Result<void> validate() const;
  // Where corner (i, j) lies in the board frame (z = 0).
  Eigen::Vector3d corner(int i, int j) const;
  std::vector<Eigen::Vector3d> corners() const;  // row by row: (0,0), (1,0), ... (cols-1, rows-1)
  // True when the board point (x, y) is on a black square; points off the squares are white (margin).
  bool black_at(double x_mm, double y_mm) const;
  // Half the size of the printed board, squares and margin (mm).
  double half_width_mm() const { return (cols + 1) * square_mm / 2.0 + margin_mm; }
  double half_height_mm() const { return (rows + 1) * square_mm / 2.0 + margin_mm; }
};

// The inner corners of the board in a laser-off image (8- or 16-bit, single channel), sub-pixel, in the
// order of ChessboardSpec::corners(): the detector's order is turned, if need be, so that the board's z
// points towards the camera and square (1, 1) is black. nullopt with the reason when the board is not
// found whole.
struct ChessboardDetection {
  std::vector<Eigen::Vector2d> corners;  // distorted pixels
  std::string reason;                    // why not found (empty when found)
  bool found() const { return !corners.empty(); }
};
ChessboardDetection detect_chessboard(const cv::Mat& image, const ChessboardSpec& spec);

}  // namespace handeye
