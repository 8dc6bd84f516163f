// Solve time for 18 captures (the paper's count) and 1000 (a long automatic run), per method.
//   build/bin/solve_bench

#include <benchmark/benchmark.h>

#include "calib/solve.hpp"
#include "tests/support/synthetic.hpp"

namespace {

void solve_with(benchmark::State& state, handeye::SolveMethod method) {
  handeye::testing::SceneOptions so;
  so.captures = static_cast<int>(state.range(0));
  so.robot_noise_mm = 0.02;
  so.robot_noise_deg = 0.005;
  so.sensor_noise_mm = 0.02;
  const auto scene = handeye::testing::make_scene(so);
  handeye::SolveOptions options;
  options.method = method;
  for (auto _ : state) {
    auto report = handeye::solve(scene.observations, options);
    if (!report) state.SkipWithError(report.error().message.c_str());
    benchmark::DoNotOptimize(report);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

void BM_SolveMl(benchmark::State& state) {
  solve_with(state, handeye::SolveMethod::ml);
}
void BM_SolveLinear(benchmark::State& state) {
  solve_with(state, handeye::SolveMethod::linear);
}
void BM_SolvePaper(benchmark::State& state) {
  solve_with(state, handeye::SolveMethod::paper);
}

BENCHMARK(BM_SolveMl)->Arg(18)->Arg(1000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SolveLinear)->Arg(18)->Arg(1000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SolvePaper)->Arg(18)->Arg(1000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
