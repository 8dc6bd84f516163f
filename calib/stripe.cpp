#include "calib/stripe.hpp"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>
#include <limits>
#include <memory>

namespace handeye {
namespace {

// Scratch arrays live for one call (so that extract() stays const and thread-safe) and are not
// zero-filled: every element is written before it is read.
template <typename T>
std::unique_ptr<T[]> scratch(size_t n) {
  return std::make_unique_for_overwrite<T[]>(n);
}

// The streaming pass. Per column, the largest ridge response over the rows first, first + step, ... < last,
// and the row step where it is first reached. The rows go in bands of at most kBandSteps steps, so that
// that step fits 8 bits like the pixels and the compiler packs 64 columns (AVX-512) or 32 (AVX2) per
// instruction, for the response as for the argmax; the bands are merged per column after each band.
constexpr int kBandSteps = 256;

// The saturating differences are written as m - max(min(m, up), min(m, down)), which compilers turn into
// packed min, max and subtract.
template <typename Pixel>
[[gnu::always_inline]] inline Pixel ridge_response(Pixel m, Pixel up, Pixel down) {
  return m - std::max(std::min(m, up), std::min(m, down));
}

// One pass over the columns for two rows, so that best and best_step are loaded and stored half as often
// (about 10% off the whole extraction). The parameters carry the no-alias promises: GCC ignores
// __restrict on local pointers and, with six rows, gives up on run-time alias checks.
template <typename Pixel>
[[gnu::always_inline]] inline void search_two_rows(int w, const Pixel* __restrict up0,
                                                   const Pixel* __restrict mid0,
                                                   const Pixel* __restrict down0, const Pixel* __restrict up1,
                                                   const Pixel* __restrict mid1,
                                                   const Pixel* __restrict down1, uint8_t id0,
                                                   Pixel* __restrict best, uint8_t* __restrict best_step) {
  const uint8_t id1 = static_cast<uint8_t>(id0 + 1);
  for (int c = 0; c < w; ++c) {
    const Pixel a = ridge_response(mid0[c], up0[c], down0[c]), b = ridge_response(mid1[c], up1[c], down1[c]);
    const Pixel response = std::max(a, b);
    const uint8_t id = b > a ? id1 : id0;  // ties: the first row
    const bool better = response > best[c];
    best[c] = better ? response : best[c];
    best_step[c] = better ? id : best_step[c];
  }
}

template <typename Pixel>
[[gnu::always_inline]] inline void search_band(const cv::Mat& img, int first, int last, int step, int k,
                                               Pixel* __restrict best, uint8_t* __restrict best_step) {
  const int w = img.cols;
  std::fill(best, best + w, Pixel{0});
  std::fill(best_step, best_step + w, uint8_t{0});
  for (int j = 0, r = first; r < last; j += 2, r += 2 * step) {
    const int r1 = r + step < last ? r + step : r;  // a last single row pairs with itself
    search_two_rows(w, img.ptr<Pixel>(r - k), img.ptr<Pixel>(r), img.ptr<Pixel>(r + k),
                    img.ptr<Pixel>(r1 - k), img.ptr<Pixel>(r1), img.ptr<Pixel>(r1 + k),
                    static_cast<uint8_t>(j), best, best_step);
  }
}

// Most of the work per frame: built for AVX-512 and AVX2 too, chosen at run time. (So are the per-column
// passes below; the x86-64-v3/v4 builds use FMA, which moves the centres by ~1e-5 px against the default.)
[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void search_band_any(
    const cv::Mat& img, int first, int last, int step, int k, uint8_t* best, uint8_t* best_step) {
  search_band<uint8_t>(img, first, last, step, k, best, best_step);
}

[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void search_band_any(
    const cv::Mat& img, int first, int last, int step, int k, uint16_t* best, uint8_t* best_step) {
  search_band<uint16_t>(img, first, last, step, k, best, best_step);
}

// v where keep, else NaN, in bit operations: GCC (under the default -ftrapping-math) turns `keep ? v : NaN`
// into a branch around the divisions that compute v, and then does not vectorise the loop around it.
[[gnu::always_inline]] inline float nan_unless(bool keep, float v) {
  const uint32_t mask = keep ? ~0u : 0u;
  return std::bit_cast<float>((std::bit_cast<uint32_t>(v) & mask) |
                              (std::bit_cast<uint32_t>(std::numeric_limits<float>::quiet_NaN()) & ~mask));
}

// The offset s of one column from its five sums A1..A5: Steger's first-order step, within ~0.05 px, then
// two Newton steps on the polynomial (each squares the error). NaN without a maximum there (df <= 0).
[[gnu::always_inline]] inline float newton_offset(float A1, float A2, float A3, float A4, float A5) {
  const float a1 = A1, a2 = A2, a3 = 0.5f * A3, a4 = A4 * (1.0f / 6.0f), a5 = A5 * (1.0f / 24.0f);
  const float b1 = -a2, b2 = 2.0f * a3, b3 = -3.0f * a4, b4 = 4.0f * a5;  // df = b1 + s b2 + ...
  float s = a1 / a2;
  s -= (a1 + s * (-a2 + s * (a3 + s * (-a4 + s * a5)))) / (b1 + s * (b2 + s * (b3 + s * b4)));
  const float slope = b1 + s * (b2 + s * (b3 + s * b4));
  s -= (a1 + s * (-a2 + s * (a3 + s * (-a4 + s * a5)))) / slope;
  return nan_unless(slope > 0.0f, s);
}

// strip[j * w + c] = img(peak[c] - reach + j, c) for j <= 2 reach, in chunks of columns. Where the peaks
// of a chunk lie within a few row steps (a stripe that is not steep), every row of the strip is a few
// vector loads and blends; otherwise the chunk is copied column by column. Columns without a ridge
// (best < threshold) are left out of the spread; their strip holds some rows of the image, which enter
// only results that are discarded. So do rows clamped at the image border.
template <typename Pixel>
[[gnu::always_inline]] inline void gather_strip(const cv::Mat& img, const int* __restrict peak,
                                                const Pixel* __restrict best, int threshold, int reach,
                                                int step, Pixel* __restrict strip) {
  constexpr int kChunk = 64, kSpread = 8;
  const int w = img.cols, h = img.rows, span = 2 * reach + 1;
  const ptrdiff_t stride = static_cast<ptrdiff_t>(img.step1());
  for (int c0 = 0; c0 < w; c0 += kChunk) {
    const int n = std::min(kChunk, w - c0);
    int lo = std::numeric_limits<int>::max(), hi = std::numeric_limits<int>::min();
    for (int c = c0; c < c0 + n; ++c) {
      const bool ridge = best[c] >= threshold;
      lo = std::min(lo, ridge ? peak[c] : lo);
      hi = std::max(hi, ridge ? peak[c] : hi);
    }
    if (lo > hi) lo = hi = peak[c0];
    if (hi - lo <= kSpread && lo - reach >= 0 && hi + reach < h) {
      // The peak row of each column above lo, a multiple of the step. (Here and below, the loads come
      // before the ?:, so that GCC sees they are unconditional and vectorises the loops for AVX2 too.)
      uint8_t at[kChunk];
      for (int c = 0; c < n; ++c) {
        const int row = peak[c0 + c];
        at[c] = static_cast<uint8_t>(best[c0 + c] >= threshold ? row - lo : 0);
      }
      for (int j = 0; j < span; ++j) {
        Pixel* __restrict dst = strip + static_cast<size_t>(j) * w + c0;
        const Pixel* __restrict src = img.ptr<Pixel>(lo - reach + j) + c0;
        for (int c = 0; c < n; ++c) dst[c] = src[c];
        for (int d = step; d <= hi - lo; d += step) {
          src += step * stride;
          for (int c = 0; c < n; ++c) {
            const Pixel v = src[c];
            dst[c] = at[c] == d ? v : dst[c];
          }
        }
      }
    } else {
      for (int c = c0; c < c0 + n; ++c) {
        const int top = peak[c] - reach;
        Pixel* dst = strip + c;
        if (top >= 0 && top + span <= h) {
          const Pixel* src = img.ptr<Pixel>(top) + c;
          for (int j = 0; j < span; ++j, src += stride, dst += w) *dst = *src;
        } else {
          for (int j = 0; j < span; ++j, dst += w) *dst = img.ptr<Pixel>(std::clamp(top + j, 0, h - 1))[c];
        }
      }
    }
  }
}

[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void gather_strip_any(
    const cv::Mat& img, const int* peak, const uint8_t* best, int threshold, int reach, int step,
    uint8_t* strip) {
  gather_strip<uint8_t>(img, peak, best, threshold, reach, step, strip);
}

[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void gather_strip_any(
    const cv::Mat& img, const int* peak, const uint16_t* best, int threshold, int reach, int step,
    uint16_t* strip) {
  gather_strip<uint16_t>(img, peak, best, threshold, reach, step, strip);
}

[[gnu::always_inline]] inline int ridge(int m, int up, int down) {
  return std::max(0, std::min(m - up, m - down));
}

// The search stepped over rows; a parabola through the ridge responses one row either side of the peak
// gives the nearest row: shift[c] in {-1, 0, 1}. (The ridge response peaks at the centre of a clipped stripe
// too, where the intensity is flat.) centre points to the peak row of a strip of w columns.
template <typename Pixel>
[[gnu::always_inline]] inline void ridge_shifts(const Pixel* __restrict centre, int w, int k,
                                                const Pixel* __restrict best, const int* __restrict peak,
                                                int first, int last, int8_t* __restrict shift) {
  const ptrdiff_t dk = static_cast<ptrdiff_t>(k) * w;
  const Pixel* __restrict above = centre - w, * __restrict below = centre + w;
  for (int c = 0; c < w; ++c) {
    const int a = ridge(above[c], above[c - dk], above[c + dk]),
              b = ridge(below[c], below[c - dk], below[c + dk]);
    const int curvature = a - 2 * best[c] + b;
    const bool inside = peak[c] - 1 >= first && peak[c] + 1 < last;
    const int d = a - b < curvature ? 1 : (b - a < curvature ? -1 : 0);  // the vertex is beyond +-0.5 rows
    shift[c] = static_cast<int8_t>(inside && curvature < 0 ? d : 0);
  }
}

[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void ridge_shifts_any(
    const uint8_t* centre, int w, int k, const uint8_t* best, const int* peak, int first, int last,
    int8_t* shift) {
  ridge_shifts<uint8_t>(centre, w, k, best, peak, first, last, shift);
}

[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void ridge_shifts_any(
    const uint16_t* centre, int w, int k, const uint16_t* best, const int* peak, int first, int last,
    int8_t* shift) {
  ridge_shifts<uint16_t>(centre, w, k, best, peak, first, last, shift);
}

// The centre row + s is the zero of f(s) = sum_j I(row + j) G'(j - s), j = -h..h. Expanding the kernel in s,
//   f(s) = A1 - s A2 + s^2/2 A3 - s^3/6 A4 + s^4/24 A5,   A_m = sum_j I(row + j) G^(m)(j),
// with fixed kernels G^(m), so the sums run over all columns at once; the truncation error is below
// (s/sigma)^5 / 120 relative, under 3e-3 px for |s| <= 0.5 and sigma >= 1. Newton on the polynomial then
// finds s per column. A symmetric profile of any shape (a clipped stripe too) has its zero at the centre.
//
// Here for every column of a strip of w columns, whose window row j is strip row top + j + shift[c]
// (shift in {-1, 0, 1}). The columns go in chunks whose sums stay in L1 over the taps; each loop over a
// chunk is one vectorised pass.
template <typename Pixel>
[[gnu::always_inline]] inline void window_offsets(const Pixel* __restrict strip, int w, int top,
                                                  const int8_t* __restrict shift, int taps,
                                                  const float* __restrict kernels, float* __restrict offset) {
  constexpr int kOrders = 5, kChunk = 256;
  for (int c0 = 0; c0 < w; c0 += kChunk) {
    const int n = std::min(kChunk, w - c0);
    const int8_t* __restrict d = shift + c0;
    float A[kOrders][kChunk], v[kChunk];
    Pixel window[kChunk];
    for (int j = 0; j < taps; ++j) {
      const Pixel* __restrict at = strip + static_cast<size_t>(top + j) * w + c0;
      const Pixel* __restrict up = at - w, * __restrict down = at + w;
      // Select, then convert: GCC (under -ftrapping-math) does not vectorise a ?: over loads nor one whose
      // operands it converts to float.
      for (int c = 0; c < n; ++c) {
        const Pixel u = up[c], m = at[c], l = down[c];
        const Pixel row = d[c] < 0 ? u : m;
        window[c] = d[c] > 0 ? l : row;
      }
      for (int c = 0; c < n; ++c) v[c] = window[c];
      for (int m = 0; m < kOrders; ++m) {
        const float k = kernels[m * taps + j];
        float* __restrict a = A[m];
        if (j == 0)
          for (int c = 0; c < n; ++c) a[c] = k * v[c];
        else
          for (int c = 0; c < n; ++c) a[c] += k * v[c];
      }
    }
    for (int c = 0; c < n; ++c) offset[c0 + c] = newton_offset(A[0][c], A[1][c], A[2][c], A[3][c], A[4][c]);
  }
}

[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void window_offsets_any(
    const uint8_t* strip, int w, int top, const int8_t* shift, int taps, const float* kernels,
    float* offset) {
  window_offsets<uint8_t>(strip, w, top, shift, taps, kernels, offset);
}

[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void window_offsets_any(
    const uint16_t* strip, int w, int top, const int8_t* shift, int taps, const float* kernels,
    float* offset) {
  window_offsets<uint16_t>(strip, w, top, shift, taps, kernels, offset);
}

// Column c has its centre at row + s if the offset s is within half a row.
void accept(StripeProfile& out, int c, int row, float s) {
  if (!(std::abs(s) <= 0.5f)) {  // no zero near the peak: not a stripe of the expected shape
    out.contrast[c] = 0.0f;
    out.saturated[c] = 0;
    return;
  }
  out.row[c] = static_cast<float>(row + s);
  ++out.found;
}

}  // namespace

Result<void> StripeOptions::validate() const {
  if (!(sigma_px >= 0.5 && sigma_px <= 20.0))
    return fail(ErrorKind::invalid, "stripe sigma_px must be in [0.5, 20]");
  if (ridge_offset_px < 0 || ridge_offset_px > 100)
    return fail(ErrorKind::invalid, "stripe ridge_offset_px must be in [0, 100]");
  if (!(min_contrast > 0.0)) return fail(ErrorKind::invalid, "stripe min_contrast must be > 0");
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

template <typename Pixel>
StripeProfile StripeExtractor::run(const cv::Mat& image) const {
  const int w = image.cols, h = image.rows, taps = 2 * h_ + 1;
  StripeProfile out;
  out.row.assign(w, std::numeric_limits<float>::quiet_NaN());
  out.contrast.assign(w, 0.0f);
  out.saturated.assign(w, 0);
  if (h < 2 * std::max(k_, h_ + 1) + 1) return out;

  // 1. Streaming pass, band by band: per column the ridge maximum and its (first) row.
  const int first = k_, last = h - k_;  // rows with both ridge neighbours inside the image
  auto best = scratch<Pixel>(w), band_best = scratch<Pixel>(w);
  auto band_step = scratch<uint8_t>(w);
  auto peak = scratch<int>(w);
  for (int r0 = first; r0 < last; r0 += kBandSteps * row_step_) {
    search_band_any(image, r0, std::min(r0 + kBandSteps * row_step_, last), row_step_, k_, band_best.get(),
                    band_step.get());
    for (int c = 0; c < w; ++c) {
      const bool better = r0 == first || band_best[c] > best[c];  // ties: the earlier band
      best[c] = better ? band_best[c] : best[c];
      peak[c] = better ? r0 + band_step[c] * row_step_ : peak[c];
    }
  }

  // 2. Per column, the rows around the peak copied into a strip: row j of the strip holds row
  // peak - reach + j of every column, enough for the ridge responses one row either side of the peak and
  // for the kernel window moved by one row.
  const double scale = sizeof(Pixel) == 1 ? 1.0 : 257.0;
  const int threshold = static_cast<int>(std::ceil(options_.min_contrast * scale));
  const int reach = std::max(k_, h_) + 1, span = 2 * reach + 1;
  auto strip = scratch<Pixel>(static_cast<size_t>(span) * w);
  gather_strip_any(image, peak.get(), best.get(), threshold, reach, row_step_, strip.get());
  const Pixel* centre = strip.get() + static_cast<size_t>(reach) * w;

  // 3. The nearest row to the centre, and the offset from there, for every column at once.
  auto shift = scratch<int8_t>(w);
  if (row_step_ > 1)
    ridge_shifts_any(centre, w, k_, best.get(), peak.get(), first, last, shift.get());
  else
    std::fill(shift.get(), shift.get() + w, int8_t{0});
  static_assert(kOrders == 5, "window_offsets sums orders 1..5");
  auto offset = scratch<float>(w);
  window_offsets_any(strip.get(), w, reach - h_, shift.get(), taps, kernels_.data(), offset.get());

  // 4. The centres. Where the offset says that the window was off by a pixel or more (a flat, clipped
  // top), the column is recentred once and summed again, below, all such columns at once.
  auto retry = scratch<int>(w), retry_row = scratch<int>(w);
  int retries = 0;
  for (int c = 0; c < w; ++c) {
    if (best[c] < threshold) continue;  // no ridge: leave the column out
    const int p = peak[c] + shift[c];
    if (p - h_ < 0 || p + h_ >= h) continue;
    out.contrast[c] = static_cast<float>(best[c]);
    out.saturated[c] = centre[static_cast<ptrdiff_t>(shift[c]) * w + c] == std::numeric_limits<Pixel>::max();
    const float s = offset[c];
    if (std::abs(s) > 0.5f && std::abs(s) < 2.0f) {
      const int q = p + static_cast<int>(s + std::copysign(0.5f, s));  // s rounded half away from zero
      if (q - h_ < 0 || q + h_ >= h) {
        accept(out, c, p, s);  // cannot recentre inside the image: rejected like any far offset
        continue;
      }
      retry[retries] = c;
      retry_row[retries++] = q;
      continue;
    }
    accept(out, c, p, s);
  }
  if (retries == 0) return out;

  // The retried columns side by side, rows q - h - 1 .. q + h + 1 (the window and a row either side,
  // which the zero shifts do not select).
  const int retry_span = taps + 2;
  auto retry_strip = scratch<Pixel>(static_cast<size_t>(retry_span) * retries);
  const ptrdiff_t stride = static_cast<ptrdiff_t>(image.step1());
  for (int i = 0; i < retries; ++i) {
    const int top = retry_row[i] - h_ - 1;
    Pixel* dst = retry_strip.get() + i;
    if (top >= 0 && top + retry_span <= h) {
      const Pixel* src = image.ptr<Pixel>(top) + retry[i];
      for (int j = 0; j < retry_span; ++j, src += stride, dst += retries) *dst = *src;
    } else {  // the row either side may be outside the image
      for (int j = 0; j < retry_span; ++j, dst += retries)
        *dst = image.ptr<Pixel>(std::clamp(top + j, 0, h - 1))[retry[i]];
    }
  }
  auto no_shift = scratch<int8_t>(retries);
  std::fill(no_shift.get(), no_shift.get() + retries, int8_t{0});
  auto retry_offset = scratch<float>(retries);
  window_offsets_any(retry_strip.get(), retries, 1, no_shift.get(), taps, kernels_.data(),
                     retry_offset.get());
  for (int i = 0; i < retries; ++i) accept(out, retry[i], retry_row[i], retry_offset[i]);
  return out;
}

}  // namespace handeye
