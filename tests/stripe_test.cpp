// Stripe centres against stripes drawn from a known analytic profile.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "calib/stripe.hpp"

namespace handeye {
namespace {

// A Gaussian stripe of the given sigma along a gently sloped line, over a background, optionally clipped.
cv::Mat stripe_image(int depth, double amplitude, double background, double sigma, double noise,
                     unsigned seed, std::vector<double>* truth, int w = 320, int h = 240) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  cv::Mat img(h, w, depth == 8 ? CV_8UC1 : CV_16UC1);
  const double full = depth == 8 ? 255.0 : 65535.0;
  truth->resize(w);
  for (int c = 0; c < w; ++c) {
    const double centre = 0.4 * h + 0.07 * c + 0.8 * std::sin(c * 0.05);
    (*truth)[c] = centre;
    for (int r = 0; r < h; ++r) {
      const double x = (r - centre) / sigma;
      const double v = std::clamp(background + amplitude * std::exp(-0.5 * x * x) + n(rng), 0.0, full);
      if (depth == 8)
        img.at<uint8_t>(r, c) = static_cast<uint8_t>(std::lround(v));
      else
        img.at<uint16_t>(r, c) = static_cast<uint16_t>(std::lround(v));
    }
  }
  return img;
}

double rms_error(const StripeProfile& p, const std::vector<double>& truth) {
  double sum = 0.0;
  int n = 0;
  for (size_t c = 0; c < truth.size(); ++c) {
    if (std::isnan(p.row[c])) continue;
    sum += std::pow(p.row[c] - truth[c], 2);
    ++n;
  }
  return n ? std::sqrt(sum / n) : INFINITY;
}

TEST(Stripe, NoiseFreeCentreIsExact) {
  for (double sigma : {1.0, 1.5, 3.0}) {
    std::vector<double> truth;
    const cv::Mat img = stripe_image(16, 30000, 2000, sigma, 0.0, 1, &truth);
    StripeOptions o;
    o.sigma_px = sigma;
    const StripeProfile p = StripeExtractor(o).extract(img);
    EXPECT_EQ(p.found, img.cols);
    EXPECT_LT(rms_error(p, truth), 0.01) << "sigma " << sigma;
  }
}

TEST(Stripe, EightBitWithNoiseAndAmbient) {
  std::vector<double> truth;
  const cv::Mat img = stripe_image(8, 150, 60, 1.5, 2.0, 2, &truth);
  const StripeProfile p = StripeExtractor({}).extract(img);
  EXPECT_EQ(p.found, img.cols);
  // Cramer-Rao bound: 1.06 sqrt(1.5) / (150 / 2) = 0.017 px (plus quantisation).
  EXPECT_LT(rms_error(p, truth), 0.03);
}

TEST(Stripe, SaturatedStripeIsCentredAndFlagged) {
  std::vector<double> truth;
  // Twice full scale: clipped over about +-1.2 sigma.
  const cv::Mat img = stripe_image(8, 500, 40, 1.5, 1.0, 3, &truth);
  const StripeProfile p = StripeExtractor({}).extract(img);
  EXPECT_EQ(p.found, img.cols);
  int saturated = 0;
  for (uint8_t s : p.saturated) saturated += s;
  EXPECT_GT(saturated, img.cols / 2);
  EXPECT_LT(rms_error(p, truth), 0.1);
}

TEST(Stripe, FaintStripeOnBlackNextToBrightAmbient) {
  // Left half: bright ambient (white plate, no laser); the stripe is faint on the right (black circle).
  std::vector<double> truth;
  cv::Mat img = stripe_image(8, 20, 4, 1.5, 1.0, 4, &truth);
  img(cv::Rect(0, 0, img.cols / 2, img.rows)).setTo(90);  // white without stripe in those columns
  const StripeProfile p = StripeExtractor({}).extract(img);
  for (int c = 0; c < img.cols / 2; ++c) EXPECT_TRUE(std::isnan(p.row[c])) << c;
  int found_right = 0;
  for (int c = img.cols / 2; c < img.cols; ++c) found_right += !std::isnan(p.row[c]);
  EXPECT_EQ(found_right, img.cols - img.cols / 2);
  EXPECT_LT(rms_error(p, truth), 0.1);
}

TEST(Stripe, EdgesAreNotStripes) {
  // A black disc on white, no laser: strong edges, no ridge.
  cv::Mat img(240, 320, CV_8UC1, cv::Scalar(200));
  cv::circle(img, {160, 120}, 70, cv::Scalar(10), cv::FILLED, cv::LINE_AA);
  const StripeProfile p = StripeExtractor({}).extract(img);
  EXPECT_EQ(p.found, 0);
}

TEST(Stripe, EmptyAndTinyImages) {
  EXPECT_EQ(StripeExtractor({}).extract(cv::Mat(240, 320, CV_8UC1, cv::Scalar(0))).found, 0);
  EXPECT_EQ(StripeExtractor({}).extract(cv::Mat(5, 320, CV_8UC1, cv::Scalar(0))).found, 0);
}

TEST(Stripe, OptionsAreValidated) {
  StripeOptions o;
  o.sigma_px = 0.1;
  EXPECT_FALSE(o.validate());
  o = {};
  o.min_contrast = 0;
  EXPECT_FALSE(o.validate());
  EXPECT_TRUE(StripeOptions{}.validate());
}

}  // namespace
}  // namespace handeye
