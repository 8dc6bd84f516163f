#pragma once
// The laser stripe of a laser-on image as points of the laser plane: where the measurement of every
// target starts (circle, sphere, sawtooth gauge). The stripe is extracted across whichever image axis the
// laser line crosses (calib/stripe works on columns; a line that runs down the image is extracted on the
// transposed image), then each centre is mapped onto the plane y_L = 0.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "calib/sensor_model.hpp"
#include "calib/stripe.hpp"
#include "core/error.hpp"

namespace handeye {

class LaserProfiler {
 public:
  LaserProfiler(const SensorModel& sensor, const StripeOptions& options);

  // Stripe centres, distorted pixels, one per image column (or row), in order along the line.
  std::vector<Eigen::Vector2d> pixels(const cv::Mat& laser_on) const;
  // Those centres on the laser plane, (x_L, 0, z_L) in the sensor frame, mm, in the same order; centres
  // whose ray misses the plane in front of the camera are left out.
  std::vector<Eigen::Vector3d> points(const std::vector<Eigen::Vector2d>& pixels) const;

  // Single channel, 8 or 16 bit, of the sensor's size; the error says what was wrong.
  Result<void> check_image(const cv::Mat& image) const;
  const SensorModel& sensor() const { return sensor_; }

 private:
  SensorModel sensor_;
  StripeExtractor stripe_;
  bool vertical_ = false;  // the laser line runs down the image
};

}  // namespace handeye
