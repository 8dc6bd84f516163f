#include "calib/stripe.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace handeye {
namespace {

constexpr int kBlockRows = 8;  // fewest rows per block of the streaming pass

// The streaming pass. Per column, the largest ridge response over the rows first, first + step, ... < last,
// and the index of the block of `block_rows` rows it lies in (at most 255 blocks, so that every array here
// is as narrow as the pixels and the compiler packs 32 columns or 16 per instruction). The saturating
// differences are written as a - min(a, b), which compilers turn into packed min and subtract.
template <typename Pixel>
[[gnu::always_inline]] inline void search_rows(const cv::Mat& img, int first, int last, int step, int k,
                                               int block_rows, Pixel* __restrict best,
                                               uint8_t* __restrict best_block) {
  const int w = img.cols;
  std::vector<Pixel> block(w);
  Pixel* __restrict out = block.data();
  std::fill(best, best + w, Pixel{0});
  std::fill(best_block, best_block + w, uint8_t{0});
  for (int b = 0, r0 = first; r0 < last; ++b, r0 += block_rows) {
    std::fill(out, out + w, Pixel{0});
    for (int r = r0; r < std::min(r0 + block_rows, last); r += step) {
      const Pixel* __restrict up = img.ptr<Pixel>(r - k);
      const Pixel* __restrict mid = img.ptr<Pixel>(r);
      const Pixel* __restrict down = img.ptr<Pixel>(r + k);
      for (int c = 0; c < w; ++c) {
        const Pixel m = mid[c];
        const Pixel shoulder = std::max(std::min(m, up[c]), std::min(m, down[c]));
        out[c] = std::max(out[c], Pixel(m - shoulder));
      }
    }
    const uint8_t id = static_cast<uint8_t>(b);
    for (int c = 0; c < w; ++c) {
      const bool better = out[c] > best[c];
      best[c] = better ? out[c] : best[c];
      best_block[c] = better ? id : best_block[c];
    }
  }
}

// Most of the work per frame: built for AVX2 too, chosen at run time.
[[gnu::target_clones("avx2", "default")]] void search_rows_any(const cv::Mat& img, int first, int last,
                                                               int step, int k, int block_rows, uint8_t* best,
                                                               uint8_t* best_block) {
  search_rows<uint8_t>(img, first, last, step, k, block_rows, best, best_block);
}

[[gnu::target_clones("avx2", "default")]] void search_rows_any(const cv::Mat& img, int first, int last,
                                                               int step, int k, int block_rows,
                                                               uint16_t* best, uint8_t* best_block) {
  search_rows<uint16_t>(img, first, last, step, k, block_rows, best, best_block);
}

// sums[m][c] = sum_j kernels[m][j] * strip[j][c]: the kernel sums of every column at once.
[[gnu::target_clones("avx2", "default")]] void kernel_sums(const float* __restrict strip, int taps, int w,
                                                           const float* __restrict kernels, int orders,
                                                           float* __restrict sums) {
  std::fill(sums, sums + static_cast<size_t>(orders) * w, 0.0f);
  for (int m = 0; m < orders; ++m) {
    float* __restrict A = sums + static_cast<size_t>(m) * w;
    for (int j = 0; j < taps; ++j) {
      const float k = kernels[m * taps + j];
      const float* __restrict row = strip + static_cast<size_t>(j) * w;
      for (int c = 0; c < w; ++c) A[c] += k * row[c];
    }
  }
}

// The offset s of every column from its five sums A1..A5 (stored [order][column]): Steger's first-order
// step, within ~0.05 px, then two Newton steps on the polynomial (each squares the error). Columns
// without a maximum there (df <= 0) get NaN.
[[gnu::target_clones("avx2", "default")]] void solve_offsets(const float* __restrict sums, int w,
                                                             float* __restrict offset) {
  const float *A1 = sums, *A2 = sums + w, *A3 = sums + 2 * w, *A4 = sums + 3 * w, *A5 = sums + 4 * w;
  for (int c = 0; c < w; ++c) {
    const float a1 = A1[c], a2 = A2[c], a3 = 0.5f * A3[c], a4 = A4[c] / 6.0f, a5 = A5[c] / 24.0f;
    auto f = [&](float s) { return a1 + s * (-a2 + s * (a3 + s * (-a4 + s * a5))); };
    auto df = [&](float s) { return -a2 + s * (2.0f * a3 + s * (-3.0f * a4 + s * 4.0f * a5)); };
    float s = a1 / a2;
    s -= f(s) / df(s);
    const float slope = df(s);
    s -= f(s) / slope;
    offset[c] = slope > 0.0f ? s : std::numeric_limits<float>::quiet_NaN();
  }
}

template <typename Pixel>
int ridge_at(const cv::Mat& img, int r, int c, int k) {
  const int m = img.at<Pixel>(r, c);
  return std::max(0, std::min(m - img.at<Pixel>(r - k, c), m - img.at<Pixel>(r + k, c)));
}

}  // namespace

Result<void> StripeOptions::validate() const {
  if (!(sigma_px >= 0.5 && sigma_px <= 20.0)) return fail("stripe sigma_px must be in [0.5, 20]");
  if (ridge_offset_px < 0 || ridge_offset_px > 100) return fail("stripe ridge_offset_px must be in [0, 100]");
  if (!(min_contrast > 0.0)) return fail("stripe min_contrast must be > 0");
  return {};
}

StripeExtractor::StripeExtractor(const StripeOptions& options) : options_(options) {
  assert(options.validate());
  const double sigma = options.sigma_px;
  k_ = options.ridge_offset_px > 0 ? options.ridge_offset_px : static_cast<int>(std::ceil(2.5 * sigma)) + 1;
  h_ = static_cast<int>(std::ceil(3.0 * sigma));
  // A stripe of sigma >= 1 px stands out on every other row, so the search reads half the rows; the
  // refinement then uses every row of the window.
  row_step_ = sigma >= 1.0 ? 2 : 1;
  // G^(m)(x) = (-1/sigma)^m He_m(x/sigma) G(x), He the probabilists' Hermite polynomials, m = 1..5.
  const int taps = 2 * h_ + 1;
  kernels_.resize(static_cast<size_t>(kOrders) * taps);
  for (int j = -h_; j <= h_; ++j) {
    const double x = j / sigma, g = std::exp(-0.5 * x * x);
    const double he[kOrders] = {x, x * x - 1.0, x * x * x - 3.0 * x, x * x * x * x - 6.0 * x * x + 3.0,
                                x * x * x * x * x - 10.0 * x * x * x + 15.0 * x};
    double factor = 1.0;
    for (int m = 0; m < kOrders; ++m) {
      factor *= -1.0 / sigma;
      kernels_[m * taps + j + h_] = static_cast<float>(factor * he[m] * g);
    }
  }
}

StripeProfile StripeExtractor::extract(const cv::Mat& image) const {
  assert(image.channels() == 1 && (image.depth() == CV_8U || image.depth() == CV_16U));
  return image.depth() == CV_8U ? run<uint8_t>(image) : run<uint16_t>(image);
}

// The centre row + s is the zero of f(s) = sum_j I(row + j) G'(j - s), j = -h..h. Expanding the kernel in s,
//   f(s) = A1 - s A2 + s^2/2 A3 - s^3/6 A4 + s^4/24 A5,   A_m = sum_j I(row + j) G^(m)(j),
// with fixed kernels G^(m), so the sums run over all columns at once; the truncation error is below
// (s/sigma)^5 / 120 relative, under 3e-3 px for |s| <= 0.5 and sigma >= 1. Newton on the polynomial then
// finds s per column. A symmetric profile of any shape (a clipped stripe too) has its zero at the centre.
template <typename Pixel>
void StripeExtractor::column_sums(const cv::Mat& image, int col, int row, float* A) const {
  const int taps = 2 * h_ + 1;
  for (int m = 0; m < kOrders; ++m) A[m] = 0.0f;
  for (int j = 0; j < taps; ++j) {
    const float v = image.at<Pixel>(row - h_ + j, col);
    for (int m = 0; m < kOrders; ++m) A[m] += kernels_[m * taps + j] * v;
  }
}

template <typename Pixel>
StripeProfile StripeExtractor::run(const cv::Mat& image) const {
  const int w = image.cols, h = image.rows, taps = 2 * h_ + 1;
  StripeProfile out;
  out.row.assign(w, std::numeric_limits<float>::quiet_NaN());
  out.contrast.assign(w, 0.0f);
  out.saturated.assign(w, 0);
  if (h < 2 * std::max(k_, h_ + 1) + 1) return out;

  // 1. Streaming pass: per block of rows the ridge maximum, keeping the best block per column.
  const int first = k_, last = h - k_;  // rows with both ridge neighbours inside the image
  // Blocks of 8 rows or more, as many as make at most 255 blocks, a whole number of row steps each.
  const int block_rows =
      (std::max(kBlockRows, (last - first + 254) / 255) + row_step_ - 1) / row_step_ * row_step_;
  std::vector<Pixel> best(w);
  std::vector<uint8_t> best_block(w);
  search_rows_any(image, first, last, row_step_, k_, block_rows, best.data(), best_block.data());

  // 2. Per column: the peak row within the best block, moved to the nearest row of the intensity maximum,
  // and the window around it copied into a strip (row j of the strip holds window row j of every column).
  const double scale = sizeof(Pixel) == 1 ? 1.0 : 257.0;
  const int threshold = static_cast<int>(std::ceil(options_.min_contrast * scale));
  const ptrdiff_t stride = static_cast<ptrdiff_t>(image.step1());
  std::vector<int> peak(w, -1);
  std::vector<float> strip(static_cast<size_t>(taps) * w, 0.0f);
  for (int c = 0; c < w; ++c) {
    if (best[c] < threshold) continue;  // no ridge: leave the column out
    const int r0 = first + best_block[c] * block_rows, r1 = std::min(r0 + block_rows, last);
    int p = r0, p_value = -1;
    for (int r = r0; r < r1; r += row_step_) {
      const int v = ridge_at<Pixel>(image, r, c, k_);
      if (v > p_value) p_value = v, p = r;
    }
    // The search stepped over rows; a parabola through the ridge responses around p gives the nearest row.
    // (The ridge response peaks at the centre of a clipped stripe too, where the intensity is flat.)
    if (row_step_ > 1 && p - 1 >= first && p + 1 < last) {
      const int a = ridge_at<Pixel>(image, p - 1, c, k_), b = ridge_at<Pixel>(image, p + 1, c, k_);
      const int curvature = a - 2 * p_value + b;
      if (curvature < 0) p += a - b < curvature ? 1 : (b - a < curvature ? -1 : 0);  // vertex beyond +-0.5
    }
    if (p - h_ < 0 || p + h_ >= h) continue;
    peak[c] = p;
    out.contrast[c] = static_cast<float>(p_value);
    out.saturated[c] = image.at<Pixel>(p, c) == std::numeric_limits<Pixel>::max();
    const Pixel* src = image.ptr<Pixel>(p - h_) + c;
    for (int j = 0; j < taps; ++j, src += stride) strip[static_cast<size_t>(j) * w + c] = *src;
  }

  // 3. The five kernel sums for all columns, vectorised along the row of the strip.
  std::vector<float> sums(static_cast<size_t>(kOrders) * w);
  kernel_sums(strip.data(), taps, w, kernels_.data(), kOrders, sums.data());

  // 4. The offset per column.
  std::vector<float> offset(w);
  solve_offsets(sums.data(), w, offset.data());
  for (int c = 0; c < w; ++c) {
    if (peak[c] < 0) continue;
    float s = offset[c];
    if (std::abs(s) > 0.5f && std::abs(s) < 2.0f) {
      // The peak row was off by a pixel or more (a flat, clipped top): recentre once and sum again.
      const int p = peak[c] + static_cast<int>(std::lround(s));
      if (p - h_ < 0 || p + h_ >= h) continue;
      peak[c] = p;
      float A[kOrders];
      column_sums<Pixel>(image, c, p, A);
      solve_offsets(A, 1, &s);
    }
    if (!(std::abs(s) <= 0.5)) {  // no zero near the peak: not a stripe of the expected shape
      out.contrast[c] = 0.0f;
      out.saturated[c] = 0;
      continue;
    }
    out.row[c] = static_cast<float>(peak[c] + s);
    ++out.found;
  }
  return out;
}

}  // namespace handeye
