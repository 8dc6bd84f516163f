#pragma once
// The robot's repeatability as a prior on a view's flange error d = (d_r, d_t): a rotation vector (rad)
// and a translation (mm), each axis in units of its standard deviation. A Ceres cost functor, shared by
// the bundle adjustments that let every view's flange stand off its reported or modelled pose (the sensor
// calibration's hand-eye refinement, the robot calibration).

namespace handeye {

struct PosePrior {
  double sigma_rad, sigma_mm;
  template <typename T>
  bool operator()(const T* d, T* residual) const {
    for (int i = 0; i < 3; ++i) {
      residual[i] = d[i] / T(sigma_rad);
      residual[3 + i] = d[3 + i] / T(sigma_mm);
    }
    return true;
  }
};

}  // namespace handeye
