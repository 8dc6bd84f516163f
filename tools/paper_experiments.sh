#!/bin/bash
# The paper's comparison (Wu et al. 2023, section 4.2: Tables 3 and 4), reproduced on the simulated cell
# through handeyed --sim and its PLC protocol: for each noise seed, a planar (circle) and a sphere
# calibration of the same cell, each X checked on 16 new circle poses and 16 new sphere poses (Table 3's
# repeatability K) and used to measure the sawtooth gauge over ROUNDS rounds of one pose per crest
# (Table 4's EF, CD, AB). Then `handeye report` prints the tables over the seeds, with their spread, beside
# the paper's, and writes them as one HTML page.
#   tools/paper_experiments.sh [SEEDS] [ROUNDS] [ROBOT_MM]   (defaults 5, 4, 0.02; needs a build: tools/setup.sh)
# ROBOT_MM: the robot's repeatability (the paper's robot: 0.02 mm), per axis; its angular part stays the
# cell's 0.005 deg. The daemon is given the true sensor model, so that the two hand-eye methods are
# compared alone. Output in $PAPER_OUT (default /tmp/handeye-paper): report.html, report.txt, the runs.
# HANDEYE_ARM=erring: the simulated arm errs as real arms do (DESIGN.md 13); the default, ideal, is the arm
# the tables in docs/EXPERIMENTS.md were made with (its repeatability only).
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=${1:-5} rounds=${2:-4} robot_mm=${3:-0.02}
bin=build/bin port=${HANDEYED_DEMO_PORT:-5022}
out=${PAPER_OUT:-/tmp/handeye-paper}
for b in handeyed handeyectl handeye; do
  [[ -x $bin/$b ]] || { echo "paper_experiments: $bin/$b is missing: run tools/setup.sh first" >&2; exit 1; }
done
rm -rf "$out"
mkdir -p "$out"
daemon=
trap '[[ -n $daemon ]] && kill $daemon 2>/dev/null; wait 2>/dev/null || true' EXIT

# One run through the PLC protocol, to its end; prints the result's lines. A run that does not pass is
# an outcome too (its result says why): it does not stop the comparison.
run() {
  "$bin/handeyectl" --port "$port" --timeout 600 "$@" --wait --truth "$data/sim-truth.json" 2>/dev/null || true
}

start=$(date +%s)
for seed in $(seq "$seeds"); do
  data=$out/seed$seed
  mkdir -p "$data"
  printf '[noise]\nseed = %d\nrobot_mm = %s\n[sensor]\ngiven = "true"\n[robot_errors]\nideal = %s\n' "$seed" \
    "$robot_mm" "$([[ ${HANDEYE_ARM:-ideal} == erring ]] && echo false || echo true)" >"$data/world.toml"
  "$bin/handeyed" --sim --world "$data/world.toml" --data-dir "$data" --port "$port" 2>"$data/handeyed.log" &
  daemon=$!
  until "$bin/handeyectl" --port "$port" ping >/dev/null 2>&1; do
    kill -0 $daemon 2>/dev/null || { cat "$data/handeyed.log" >&2; exit 1; }
    sleep 0.2
  done
  for method in circle sphere; do
    echo "== seed $seed/$seeds: $method calibration, then its verifications ($(($(date +%s) - start)) s)"
    calibration=$(run calib start --target "$method")
    sed -n 's/^  error: /  X error against the truth: /p' <<<"$calibration"
    # A calibration that was not accepted is not the active result: the verifications would check another X.
    if ! grep -q '^run ended: state done' <<<"$calibration"; then
      echo "  not accepted, its verifications skipped:" $(grep '^run ended' <<<"$calibration")
      continue
    fi
    run verify start --target circle --poses 16 | sed -n 's/^K: /  verified on the circle: K = /p'
    run verify start --target sphere --poses 16 | sed -n 's/^K: /  verified on the sphere: K = /p'
    run verify start --target sawtooth --poses $((10 * rounds)) | sed -n 's/^rmse: /  sawtooth: spacings RMSE = /p'
  done
  kill "$daemon"
  wait "$daemon" 2>/dev/null || true
  daemon=
done
echo "== all runs done in $(($(date +%s) - start)) s; the report:"
echo
"$bin/handeye" report "$out"/seed*/runs/* --truth "$out/seed1/sim-truth.json" --html "$out/report.html" |
  tee "$out/report.txt"
echo
echo "Written: $out/report.html (open it in a browser), $out/report.txt; the runs in $out/seed*/runs/"
