#pragma once
// The live image's overlays (DESIGN.md 14): what the image pipeline measures on a frame of the cell's
// target, drawn in colour on that frame with a short caption, as a JPEG at the camera's size. Pure: images
// and measurements in, bytes out; no devices, no threads. It lives with the daemon, not in calib/: calib is
// the math and draws nothing, and only the operator's console shows these pictures.
//
// The marks, one colour for each kind of thing (BGR constants below, so that a test can look for them):
//   stripe centres                                   green
//   a fitted shape and its centre: the circle's      yellow (the ellipse's centre a small cross)
//     ellipse, the sphere's circle on the laser plane
//   the stripe points a fit used (the sphere's arc)  cyan
//   features found: chessboard corners, gauge crests magenta (rings)
//   the measured point: the image of the circle's     red (a dot and a cross), the laser's miss beside it
//     true centre, the sphere's centre, the crest
//     at x_L = 0

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/capture.hpp"
#include "calib/chessboard.hpp"
#include "calib/sawtooth.hpp"
#include "calib/sphere.hpp"
#include "calib/target.hpp"

namespace handeye {

// What the overlays are measured with: the active sensor model and the cell's targets, as the runs have
// them.
struct OverlaySetup {
  SensorModel sensor;
  TargetSpec circle;
  ChessboardSpec board;
  SphereSpec sphere;
  SawtoothSpec gauge;
  CaptureOptions capture;
  SawtoothOptions sawtooth;
};

// What the image pipeline found on a frame, each part where it applies to the target.
struct FrameMeasurement {
  TargetKind target = TargetKind::circle;
  std::string problem;  // why nothing was measured: an image the pipelines cannot take (size, type)
  std::vector<Eigen::Vector2d> stripe_px;     // stripe centres along the line, distorted pixels
  std::optional<CaptureMeasurement> capture;  // circle and sphere: the pipeline's result
  std::optional<PlaneCircle> arc;             // sphere: the stripe's arc on the laser plane, when it has one
  std::optional<ChessboardDetection> board;   // chessboard: the corners, or why not found
  std::optional<CrestMeasurement> crests;     // sawtooth gauge: the profile's crests, or why none
};

// Measures what applies to `target`. A live grab passes its one image (the laser as it is) as both;
// `measured` is a run's own measurement of a capture (circle, sphere), used rather than measured again.
FrameMeasurement measure_frame(const OverlaySetup& setup, TargetKind target, const cv::Mat& laser_on,
                               const cv::Mat& laser_off,
                               const std::optional<CaptureMeasurement>& measured = std::nullopt);

// The findings in a few words: what was measured ("miss 0.12 mm", "88 corners"), or why not (the
// pipeline's reason).
std::string findings(const FrameMeasurement& m);

namespace overlay_colour {  // BGR
inline const cv::Scalar stripe{0, 255, 0};
inline const cv::Scalar fit{0, 255, 255};
inline const cv::Scalar used{255, 255, 0};
inline const cv::Scalar feature{255, 0, 255};
inline const cv::Scalar point{0, 0, 255};
}  // namespace overlay_colour

// The 8-bit picture of a frame: an 8-bit image as it is, a 16-bit one divided by 257, so that 65535 is
// 255: the full range, as the pipeline reads it (the drivers' Mono16 and Y16 are full-range formats).
cv::Mat display_8bit(const cv::Mat& image);

// `image` (single channel, 8 or 16 bit: a camera's Frame) in colour with the marks of `m` and the caption's
// lines on a band across its top, as a JPEG of `quality` (0..100), at the image's size. An empty image is
// drawn as a dark one of the sensor's size (a frame that could not be grabbed: the caption says why).
std::string render_overlay(const cv::Mat& image, const SensorModel& sensor, const FrameMeasurement& m,
                           const std::vector<std::string>& caption, int quality = 80);

}  // namespace handeye
