// Stripe extraction: accuracy against the Cramer-Rao bound, and speed against one sequential read of the
// same frame, measured in the same run on one core.
//   build/bin/stripe_bench            (both tables; Google Benchmark flags apply to the speed part)

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <random>

#include "calib/stripe.hpp"

namespace {

using handeye::StripeExtractor;
using handeye::StripeOptions;

// --- accuracy ----------------------------------------------------------------------------------------

struct AccuracyRow {
  double sigma, snr, rms, crb, crb_formula;
};

// 16-bit stripes (quantisation negligible) with a random sub-pixel centre per column.
AccuracyRow accuracy(double sigma, double snr, unsigned seed) {
  const int w = 4000, h = 64;
  const double amplitude = 20000.0, background = 2000.0, noise = amplitude / snr;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> where(h / 2.0 - 3.0, h / 2.0 + 3.0);
  std::normal_distribution<double> n(0.0, noise);
  cv::Mat img(h, w, CV_16UC1);
  std::vector<double> truth(w);
  double crb_var = 0.0;
  for (int c = 0; c < w; ++c) {
    truth[c] = where(rng);
    double info = 0.0;  // Fisher information of the centre: sum of (dI/dmu)^2 / noise^2
    for (int r = 0; r < h; ++r) {
      const double x = (r - truth[c]) / sigma;
      const double g = amplitude * std::exp(-0.5 * x * x);
      info += std::pow(g * x / sigma, 2) / (noise * noise);
      img.at<uint16_t>(r, c) =
          static_cast<uint16_t>(std::clamp(std::lround(background + g + n(rng)), 0L, 65535L));
    }
    crb_var += 1.0 / info;
  }
  StripeOptions o;
  o.sigma_px = sigma;
  const handeye::StripeProfile p = StripeExtractor(o).extract(img);
  double sum = 0.0;
  int found = 0;
  for (int c = 0; c < w; ++c) {
    if (std::isnan(p.row[c])) continue;
    sum += std::pow(p.row[c] - truth[c], 2);
    ++found;
  }
  return {sigma, snr, std::sqrt(sum / found), std::sqrt(crb_var / w), 1.06 * std::sqrt(sigma) / snr};
}

void print_accuracy() {
  fmt::print(
      "Stripe centre accuracy (4000 columns each; CRB: exact discrete bound, and 1.06 sqrt(sigma)/SNR)\n");
  fmt::print("{:>7} {:>6} {:>10} {:>10} {:>10} {:>8}\n", "sigma", "SNR", "rms px", "CRB px", "formula",
             "rms/CRB");
  unsigned seed = 1;
  for (double sigma : {1.0, 1.5, 2.0, 3.0}) {
    for (double snr : {10.0, 20.0, 50.0, 100.0}) {
      const AccuracyRow r = accuracy(sigma, snr, seed++);
      fmt::print("{:7.1f} {:6.0f} {:10.4f} {:10.4f} {:10.4f} {:8.2f}\n", r.sigma, r.snr, r.rms, r.crb,
                 r.crb_formula, r.rms / r.crb);
    }
  }
  fmt::print("\n");
}

// --- speed -------------------------------------------------------------------------------------------

// A laser-on frame as the sensor sees it: ambient white plate, a black disc, the stripe across.
cv::Mat frame(int w, int h) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 2.0);
  cv::Mat img(h, w, CV_8UC1);
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const double dx = c - w / 2.0, dy = r - h / 2.0;
      const bool black = dx * dx + dy * dy < std::pow(0.25 * h, 2);
      const double albedo = black ? 0.05 : 0.9;
      const double x = (r - (h / 2.0 + 0.05 * dx)) / 1.5;
      const double v = 55.0 * albedo + 400.0 * albedo * std::exp(-0.5 * x * x) + n(rng);
      img.at<uint8_t>(r, c) = static_cast<uint8_t>(std::clamp(v, 0.0, 255.0));
    }
  }
  return img;
}

const cv::Mat& cached_frame(int w, int h) {
  static std::map<std::pair<int, int>, cv::Mat> frames;
  auto [it, inserted] = frames.try_emplace({w, h});
  if (inserted) it->second = frame(w, h);
  return it->second;
}

void BM_ReadFrame(benchmark::State& state) {
  const cv::Mat& img = cached_frame(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  const size_t words = img.total() / sizeof(uint64_t);
  const auto* p = reinterpret_cast<const uint64_t*>(img.data);
  for (auto _ : state) benchmark::DoNotOptimize(std::accumulate(p, p + words, uint64_t{0}));
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(img.total()));
}

void BM_Stripe(benchmark::State& state) {
  const cv::Mat& img = cached_frame(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  const StripeExtractor extractor({});
  for (auto _ : state) benchmark::DoNotOptimize(extractor.extract(img));
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(img.total()));
}

BENCHMARK(BM_ReadFrame)
    ->Args({1280, 1024})
    ->Args({2048, 1536})
    ->Unit(benchmark::kMicrosecond)
    ->Repetitions(5);
BENCHMARK(BM_Stripe)->Args({1280, 1024})->Args({2048, 1536})->Unit(benchmark::kMicrosecond)->Repetitions(5);

// Collects per-run times so that the ratio to the read can be printed after the runs.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  // With repetitions, the median is kept (this machine's timings scatter); without, the single run.
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.run_type == Run::RT_Aggregate && r.aggregate_name != "median") continue;
      times_[r.run_name.function_name + "/" + r.run_name.args] = r.GetAdjustedCPUTime();
    }
    ConsoleReporter::ReportRuns(runs);
  }
  void print_ratios() const {
    fmt::print("\nStripe extraction / sequential read of the same frame, CPU time (target <= 2.0):\n");
    for (const char* size : {"1280/1024", "2048/1536"}) {
      auto read = times_.find(fmt::format("BM_ReadFrame/{}", size));
      auto stripe = times_.find(fmt::format("BM_Stripe/{}", size));
      if (read == times_.end() || stripe == times_.end()) continue;
      fmt::print("  {:>10}: stripe {:8.1f} us, read {:8.1f} us, ratio {:.2f}\n", size, stripe->second,
                 read->second, stripe->second / read->second);
    }
  }

 private:
  std::map<std::string, double> times_;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  bool accuracy_table = true;
  for (int i = 1; i < argc; ++i) accuracy_table &= std::strcmp(argv[i], "--no-accuracy") != 0;
  if (accuracy_table) print_accuracy();
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  reporter.print_ratios();
  benchmark::Shutdown();
  return 0;
}
