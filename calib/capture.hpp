#pragma once
// One capture (a laser-on and a laser-off image at one robot pose) to the circle centre in the sensor frame.
//
// Under perspective the centre of the fitted ellipse is not the image of the circle's centre (DESIGN.md
// section 4: 20 to 30 px in our geometry). The pipeline therefore:
//   1. finds the black circle in the laser-off image and its edge to sub-pixel accuracy along rays
//      (rays that meet a guide line are left out), and fits the conic in undistorted coordinates;
//   2. extracts the stripe from the laser-on image, maps it onto the laser plane and fits the 3-D line
//      where the laser meets the plate;
//   3. takes the plate's normal from the conic (of its two circular sections, the one that contains the
//      stripe line), and the image of the true centre as the pole of the plate's vanishing line;
//   4. intersects the ray through that point with the plate (the plane through the stripe line), so the
//      centre is measured in 3-D even when the laser misses it: y_L is then the miss, not an error.

#include <Eigen/Core>
#include <limits>
#include <opencv2/core.hpp>
#include <string>

#include "calib/laser_profile.hpp"
#include "calib/sensor_model.hpp"
#include "calib/stripe.hpp"
#include "calib/target.hpp"
#include "core/error.hpp"

namespace handeye {

struct CaptureOptions {
  StripeOptions stripe;
  double max_miss_mm = 1.0;      // largest accepted distance of the centre from the laser plane (|y_L|)
  double max_edge_rms_px = 0.5;  // largest accepted RMS distance of the edge points from the conic
  int min_stripe_points = 40;    // stripe points on the plate needed for its line
  int edge_rays = 720;           // rays cast across the circle's edge
  // The sphere target (calib/sphere): min_stripe_points is the fewest points of its arc.
  double min_arc_deg = 60.0;     // the least angle the stripe's arc spans on its circle
  double max_arc_rms_mm = 0.05;  // largest accepted RMS distance of the arc points from their circle

  Result<void> validate() const;
};

// Why a capture is not accepted. Only `miss` has a measured centre (off the laser plane): a re-centring
// move can fix it; the others cannot be measured at all.
enum class Rejection {
  none,               // accepted
  bad_image,          // not single-channel 8/16-bit of the sensor's size
  no_circle,          // no circle in the laser-off image
  few_edge_points,    // the circle's edge found on too few rays
  few_stripe_points,  // too little of the stripe on the plate
  behind_camera,      // the centre's ray does not meet the plate in front of the camera
  poor_edge_fit,      // the edge fits the conic worse than the limit
  miss,               // measured, but the laser misses the centre by more than the limit
  no_board,           // chessboard target (calib/run_target): the board not found whole
  no_sphere,          // sphere target (calib/sphere): no sphere in the laser-off image
  short_arc,          // sphere target: the stripe's arc spans too small an angle
  hidden_arc,         // sphere target: the centre on the camera's side, the arc seen past the sphere's edge
  poor_arc_fit,       // sphere target: the arc fits a circle worse than the limit, or larger than the sphere
  no_crest,           // sawtooth gauge (calib/sawtooth): no crest at x_L = 0
  poor_flank_fit,     // sawtooth gauge: that crest's flanks fit their lines worse than the limit
};

struct CaptureMeasurement {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  Rejection rejection = Rejection::none;
  std::string reason;  // for the operator, empty when accepted; behaviour follows `rejection`, never this
  bool accepted() const { return rejection == Rejection::none; }
  // The centre was measured (accepted, or missed by the laser): it has a p_sensor.
  bool measured() const { return rejection == Rejection::none || rejection == Rejection::miss; }
  CaptureMeasurement& reject(Rejection why, std::string text) {
    rejection = why;
    reason = std::move(text);
    return *this;
  }
  Eigen::Vector3d p_sensor = Eigen::Vector3d::Constant(kNaN);           // the circle centre, sensor frame, mm
  Eigen::Vector2d centre_px = Eigen::Vector2d::Constant(kNaN);          // image of the true centre
  Eigen::Vector2d ellipse_centre_px = Eigen::Vector2d::Constant(kNaN);  // centre of the ellipse (not it)
  // The circle's image: the conic fitted to its edge, x^T C x = 0 in undistorted normalised coordinates.
  Eigen::Matrix3d conic = Eigen::Matrix3d::Constant(kNaN);
  Eigen::Vector3d ellipse_p_sensor = Eigen::Vector3d::Constant(kNaN);  // the naive answer: the ellipse
                                                                       // centre's ray on the laser plane
  double miss_mm = kNaN;        // distance of the centre from the laser plane, |y_L|
  double miss_px = kNaN;        // distance in the image from the centre to the stripe line
  double edge_rms_px = kNaN;    // RMS distance of the edge points used from the conic
  int edge_points = 0;          // edge points used
  int stripe_points = 0;        // stripe points on the plate used for its line (a sphere: on the arc)
  double arc_radius_mm = kNaN;  // sphere target: radius r of the circle the laser plane cuts
  double arc_rms_mm = kNaN;     // sphere target: RMS distance of the arc points from that circle
  double arc_deg = kNaN;        // sphere target: the angle the arc spans
};

// What measures a capture's fixed point: the circle target's pipeline or the sphere's.
class FixedPointPipeline {
 public:
  virtual ~FixedPointPipeline() = default;
  virtual CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const = 0;
};

class CapturePipeline final : public FixedPointPipeline {
 public:
  CapturePipeline(const SensorModel& sensor, const TargetSpec& target, const CaptureOptions& options);

  // Images: single channel, 8 or 16 bit, of the sensor's size. Bad input gives a measurement that is not
  // accepted, with the reason.
  CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const override;

 private:
  SensorModel sensor_;
  TargetSpec target_;
  CaptureOptions options_;
  LaserProfiler profiler_;
};

}  // namespace handeye
