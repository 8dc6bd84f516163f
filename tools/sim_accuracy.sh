#!/bin/bash
# Accuracy of the whole system on the simulated cell: N automatic calibrations through handeyed, each with
# its own noise (robot repeatability 0.02 mm / 0.005 deg, image noise), printed as a table of the error
# of X against the simulator's truth, with the RMS over the runs.
#   tools/sim_accuracy.sh [N] [POSES] [SENSOR]      (defaults 5, 18, true; needs a build: tools/setup.sh)
# SENSOR: true (the daemon is given the true sensor.yaml) or calibrated (it starts from the nominal one, a
# sensor run calibrates it, and the hand-eye run uses that: the table then also shows the sensor run's
# AX = XB estimate against the truth). HANDEYE_ARM=erring: the simulated arm errs as real arms do
# (DESIGN.md 13); the default, ideal, is the arm of docs/EXPERIMENTS.md's tables.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-5} poses=${2:-18} sensor=${3:-true}
[[ $sensor == true || $sensor == calibrated ]] || { echo "sim_accuracy: SENSOR is true or calibrated" >&2; exit 2; }
bin=build/bin port=${HANDEYED_DEMO_PORT:-5021}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The error lines handeyectl prints after a result: "translation_mm rotation_deg".
error_of() { sed -n 's/.*error: translation \([0-9.]*\) mm.*rotation \([0-9.]*\) deg.*/\1 \2/p' <<<"$1"; }
printf '%4s %9s %10s %10s %9s %6s %12s\n' seed K_mm err_mm err_deg seconds used axxb_mm,deg
for seed in $(seq "$n"); do
  printf '[noise]\nseed = %d\n[sensor]\ngiven = "%s"\n[robot_errors]\nideal = %s\n' "$seed" \
    "$([[ $sensor == true ]] && echo true || echo nominal)" \
    "$([[ ${HANDEYE_ARM:-ideal} == erring ]] && echo false || echo true)" >"$work/world.toml"
  "$bin/handeyed" --sim --world "$work/world.toml" --data-dir "$work/$seed" --port "$port" 2>"$work/$seed.log" &
  daemon=$!
  until "$bin/handeyectl" --port "$port" ping >/dev/null 2>&1; do sleep 0.2; done
  start=$(date +%s.%N)
  axxb=-
  if [[ $sensor == calibrated ]]; then
    out=$("$bin/handeyectl" --port "$port" sensor start --wait --truth "$work/$seed/sim-truth.json" 2>/dev/null || true)
    axxb=$(error_of "$out" | tr ' ' ,)
  fi
  out=$("$bin/handeyectl" --port "$port" calib start --poses "$poses" --wait --truth "$work/$seed/sim-truth.json" 2>/dev/null || true)
  end=$(date +%s.%N)
  kill "$daemon"; wait "$daemon" 2>/dev/null || true
  k=$(sed -n 's/^K: //p' <<<"$out")
  used=$(sed -n 's/^used: //p' <<<"$out")
  read -r mm deg <<<"$(error_of "$out")" || true
  printf '%4d %9s %10s %10s %9.1f %6s %12s\n' "$seed" "${k:-?}" "${mm:-?}" "${deg:-?}" "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')" "${used:-?}" "${axxb:--}"
  echo "${mm:-} ${deg:-}" >>"$work/errors"
done
awk '$1 != "" { t += $1 * $1; r += $2 * $2; m++ } END { if (m) printf "RMS over %d runs: %.4f mm, %.4f deg\n", m, sqrt(t / m), sqrt(r / m) }' "$work/errors"
