#!/bin/bash
# Accuracy of the whole system on the simulated cell: N automatic calibrations through handeyed, each with
# its own noise (robot repeatability 0.02 mm / 0.005 deg, image noise), printed as a table of the error
# of X against the simulator's truth, with the RMS over the runs.
#   tools/sim_accuracy.sh [N] [POSES]        (defaults 5 and 18; needs a build: tools/setup.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-5} poses=${2:-18}
bin=build/bin port=${HANDEYED_DEMO_PORT:-5021}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
printf '%4s %9s %10s %10s %9s %6s\n' seed K_mm err_mm err_deg seconds used
for seed in $(seq "$n"); do
  printf '[noise]\nseed = %d\n' "$seed" >"$work/world.toml"
  "$bin/handeyed" --sim --world "$work/world.toml" --data-dir "$work/$seed" --port "$port" 2>"$work/$seed.log" &
  daemon=$!
  until "$bin/handeyectl" --port "$port" ping >/dev/null 2>&1; do sleep 0.2; done
  start=$(date +%s.%N)
  out=$("$bin/handeyectl" --port "$port" calib start --poses "$poses" --wait --truth "$work/$seed/sim-truth.json" 2>/dev/null || true)
  end=$(date +%s.%N)
  kill "$daemon"; wait "$daemon" 2>/dev/null || true
  k=$(sed -n 's/^K: //p' <<<"$out")
  used=$(sed -n 's/^used: //p' <<<"$out")
  mm=$(sed -n 's/.*error: translation \([0-9.]*\) mm.*/\1/p' <<<"$out")
  deg=$(sed -n 's/.*rotation \([0-9.]*\) deg.*/\1/p' <<<"$out")
  printf '%4d %9s %10s %10s %9.1f %6s\n' "$seed" "${k:-?}" "${mm:-?}" "${deg:-?}" "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')" "${used:-?}"
  echo "$mm $deg" >>"$work/errors"
done
awk '$1 != "" { t += $1 * $1; r += $2 * $2; m++ } END { if (m) printf "RMS over %d runs: %.4f mm, %.4f deg\n", m, sqrt(t / m), sqrt(r / m) }' "$work/errors"
