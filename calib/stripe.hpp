#pragma once
// Sub-pixel centre of a laser stripe that runs across the image columns, one centre per column.
//
// Two stages. A streaming pass over the rows finds, per column, the row with the strongest ridge
// response min(I(r) - I(r-k), I(r) - I(r+k)) (saturating): a ridge must stand above the image on both sides,
// so the edges of the black circle and an ambient level do not count, while a faint stripe on black does.
// Then, per column, the centre is refined to the zero of the stripe profile correlated with a Gaussian
// derivative matched to the stripe width (the maximum-likelihood position of a Gaussian stripe in white
// noise; Steger's detector in 1-D, carried to fifth order in the sub-pixel offset so that it is not
// pulled towards whole pixels). A clipped (saturated) stripe stays symmetric, so its centre is found the
// same way; it is flagged.

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "core/error.hpp"

namespace handeye {

struct StripeOptions {
  // Gaussian sigma of the stripe profile across the stripe, px. Sets the matched kernel.
  double sigma_px = 1.5;
  // Ridge test distance k, px: a centre must be brighter than the pixels k rows above and below.
  // 0: ceil(2.5 sigma) + 1, enough for a stripe clipped over its central +-sigma.
  int ridge_offset_px = 0;
  // Minimum ridge contrast for a column to count, in 8-bit levels (x257 for 16-bit images).
  double min_contrast = 6.0;

  Result<void> validate() const;
};

struct StripeProfile {
  std::vector<float> row;          // per column: the centre row (sub-pixel), NaN where there is no stripe
  std::vector<float> contrast;     // per column: ridge contrast at the centre, in the image's levels
  std::vector<uint8_t> saturated;  // per column: 1 if the profile reaches the image's full scale
  int found = 0;                   // columns with a centre
};

// Precomputed kernels for one StripeOptions; reuse it across frames.
class StripeExtractor {
 public:
  explicit StripeExtractor(const StripeOptions& options);

  // image: CV_8UC1 or CV_16UC1, continuous or not. The stripe must cross the columns (a caller with a
  // vertical stripe passes the transposed image). Keeps no state between calls (its scratch arrays are
  // per call), so one extractor may serve several threads.
  StripeProfile extract(const cv::Mat& image) const;

 private:
  static constexpr int kOrders = 5;  // Gaussian derivative orders 1..5 of the expansion in the offset
  template <typename Pixel>
  StripeProfile run(const cv::Mat& image) const;

  StripeOptions options_;
  int k_ = 0;                   // ridge offset
  int h_ = 0;                   // kernel half-width
  int row_step_ = 1;            // row step of the search pass
  std::vector<float> kernels_;  // [order][2h+1]: G^(m)(j), j = -h..h
};

}  // namespace handeye
