#!/bin/bash
# The paper's comparison (Wu et al. 2023, section 4.2: Tables 3 and 4), reproduced on the simulated cell
# through handeyed --sim and its PLC protocol: for each seed, a planar (circle) and a sphere calibration of
# the same cell, each X checked on 16 new circle poses and 16 new sphere poses (Table 3's repeatability K)
# and used to measure the sawtooth gauge over ROUNDS rounds of one pose per crest (Table 4's EF, CD, AB).
# On the erring arm (the default) the same again after a robot calibration (ROBOT START over the cell's
# two chessboards): both methods through the corrected kinematic model. Then `handeye report` prints the
# tables over the seeds, with their spread, beside the paper's, and writes them as one HTML page.
#   tools/paper_experiments.sh [SEEDS] [ROUNDS] [ROBOT_MM]   (defaults 5, 4, 0.02; needs a build: tools/setup.sh)
# ROBOT_MM: the robot's repeatability (the paper's robot: 0.02 mm), per axis; its angular part stays the
# cell's 0.005 deg. The daemon is given the true sensor model, so that the two hand-eye methods are
# compared alone. Output in $PAPER_OUT (default /tmp/handeye-paper): report.html, report.txt, seeds.txt
# (one line per seed), the runs.
# HANDEYE_ARM=erring (default): the simulated arm errs as real arms do (DESIGN.md 13), each seed an arm of
# its own (the DH errors' seed is the noise seed). HANDEYE_ARM=ideal: the arm errs by its repeatability only,
# no robot calibration: the run the first tables of docs/EXPERIMENTS.md were made with.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=${1:-5} rounds=${2:-4} robot_mm=${3:-0.02}
arm=${HANDEYE_ARM:-erring}
[[ $arm == erring || $arm == ideal ]] || { echo "paper_experiments: HANDEYE_ARM=erring or ideal" >&2; exit 1; }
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

# The value of "key: value" in a run's printed result.
field() { sed -n "s/^$1: //p" <<<"$2" | head -1; }

# |(a, b, c)| of "a,b,c".
norm() { awk -F, '{ printf "%.4f", sqrt($1 * $1 + $2 * $2 + $3 * $3) }' <<<"$1"; }

# The default limits (calib/run_policy.hpp): each std of X at most 0.2 mm and 0.2 deg.
default_std_mm=0.2 default_std_deg=0.2

# A calibration on $1 (circle or sphere), then, when accepted, its three verifications. $2 names the
# setting ("plain" or "robot calib") in the lines printed and in seeds.txt.
calibrate_and_verify() {
  local method=$1 setting=$2 calibration K_circle=- K_sphere=- rmse=-
  echo "== seed $seed/$seeds, $setting: $method calibration, then its verifications ($(($(date +%s) - start)) s)"
  calibration=$(run calib start --target "$method")
  local std_t std_r err_mm=- err_deg=- covered=-
  std_t=$(field std_t "$calibration") std_r=$(field std_r "$calibration")
  if [[ -n $std_t && -n $std_r ]]; then
    local passes
    passes=$(awk -F, -v m=$default_std_mm -v d=$default_std_deg -v t="$std_t" -v r="$std_r" 'BEGIN {
      split(t, a, ","); split(r, b, ","); ok = 1
      for (i = 1; i <= 3; ++i) if (a[i] > m || b[i] > d) ok = 0
      print ok ? "yes" : "no" }')
    echo "  stated std: translation $std_t mm (|std| $(norm "$std_t")), rotation $std_r deg" \
      "(|std| $(norm "$std_r")); within the default limits ($default_std_mm mm, $default_std_deg deg): $passes"
  fi
  if [[ $setting == plain ]]; then
    # The truth's X is relative to the true flange; a corrected model's flange differs from it by what the
    # robot calibration cannot observe, so only the plain X has an error against the truth.
    read -r err_mm err_deg < <(sed -n 's/^  error: translation \([0-9.]*\) mm.*rotation \([0-9.]*\) deg/\1 \2/p' \
      <<<"$calibration") || true
    if [[ -n ${err_mm:-} && -n $std_t ]]; then
      covered=$(awk -v e="$err_mm" -v s="$(norm "$std_t")" -v f="$err_deg" -v g="$(norm "$std_r")" \
        'BEGIN { print (e <= 2 * s ? "yes" : "no") "/" (f <= 2 * g ? "yes" : "no") }')
      echo "  X error against the truth: $err_mm mm, $err_deg deg; within 2|std| (translation/rotation): $covered"
    fi
  fi
  # A calibration that was not accepted is not the active result: the verifications would check another X.
  if ! grep -q '^run ended: state done' <<<"$calibration"; then
    echo "  not accepted, its verifications skipped:" $(grep '^run ended' <<<"$calibration")
  else
    K_circle=$(field K "$(run verify start --target circle --poses 16)")
    K_sphere=$(field K "$(run verify start --target sphere --poses 16)")
    rmse=$(field rmse "$(run verify start --target sawtooth --poses $((10 * rounds)))")
    echo "  verified on the circle: K = ${K_circle:--}; on the sphere: K = ${K_sphere:--};" \
      "sawtooth: spacings RMSE = ${rmse:--}"
  fi
  printf '%-5s %-12s %-7s %9s %9s %9s %9s %8s %9s %9s %9s\n' "$seed" "$setting" "$method" "${err_mm:--}" \
    "$( [[ -n $std_t ]] && norm "$std_t" || echo -)" "${err_deg:--}" \
    "$( [[ -n $std_r ]] && norm "$std_r" || echo -)" "$covered" "${K_circle:--}" "${K_sphere:--}" \
    "${rmse:--}" >>"$out/seeds.txt"
}

printf '%-5s %-12s %-7s %9s %9s %9s %9s %8s %9s %9s %9s\n' seed setting method err_mm std_mm err_deg std_deg \
  in_2std K_circle K_sphere saw_rmse >"$out/seeds.txt"
start=$(date +%s)
for seed in $(seq "$seeds"); do
  seed_start=$(date +%s)
  data=$out/seed$seed
  mkdir -p "$data"
  if [[ $arm == erring ]]; then
    printf '[noise]\nseed = %d\nrobot_mm = %s\n[sensor]\ngiven = "true"\n[robot_errors]\nideal = false\nseed = %d\n' \
      "$seed" "$robot_mm" "$seed" >"$data/world.toml"
    # On the erring arm the plain results state an honest uncertainty, the arm's kinematic error included,
    # that exceeds validate.max_std_mm (0.2 mm): the daemon refuses them, and VERIFY checks only an accepted
    # result. The comparison needs them verified all the same, so the limits are raised here (for every run
    # of the cell: the lines printed say which results the default limits would accept).
    printf '[validate]\nmax_std_mm = 1.0\nmax_std_deg = 1.0\n' >"$data/validate.toml"
    config=(--config "$data/validate.toml")
  else
    printf '[noise]\nseed = %d\nrobot_mm = %s\n[sensor]\ngiven = "true"\n[robot_errors]\nideal = true\n' \
      "$seed" "$robot_mm" >"$data/world.toml"
    config=()
  fi
  "$bin/handeyed" --sim --world "$data/world.toml" "${config[@]}" --data-dir "$data" --port "$port" \
    2>"$data/handeyed.log" &
  daemon=$!
  until "$bin/handeyectl" --port "$port" ping >/dev/null 2>&1; do
    kill -0 $daemon 2>/dev/null || { cat "$data/handeyed.log" >&2; exit 1; }
    sleep 0.2
  done
  for method in circle sphere; do calibrate_and_verify "$method" plain; done
  if [[ $arm == erring ]]; then
    echo "== seed $seed/$seeds: robot calibration over the two chessboards ($(($(date +%s) - start)) s)"
    robot=$(run robot start)
    echo "  reprojection RMS: $(field rms_px "$robot") px corrected, $(field rms_px_nominal "$robot") px" \
      "nominal; $(field identified "$robot") parameters identified; views $(field views "$robot")"
    printf '%-5s %-12s rms_px %s rms_px_nominal %s identified %s views %s\n' "$seed" robot \
      "$(field rms_px "$robot")" "$(field rms_px_nominal "$robot")" "$(field identified "$robot")" \
      "$(field views "$robot")" >>"$out/seeds.txt"
    # Without an accepted robot model the runs would map their poses as before: nothing new to compare.
    if grep -q '^run ended: state done' <<<"$robot"; then
      for method in circle sphere; do calibrate_and_verify "$method" "robot calib"; done
    else
      echo "  not accepted:" $(grep '^run ended' <<<"$robot") "; the calibrations through it skipped"
    fi
  fi
  kill "$daemon"
  wait "$daemon" 2>/dev/null || true
  daemon=
  echo "== seed $seed done in $(($(date +%s) - seed_start)) s"
  printf '%-5s %-12s %s s\n' "$seed" "wall time" "$(($(date +%s) - seed_start))" >>"$out/seeds.txt"
done
echo "== all runs done in $(($(date +%s) - start)) s; per seed ($out/seeds.txt):"
cat "$out/seeds.txt"
echo
echo "The report:"
echo
# Every run that has a result (a robot run's is listed apart; a run that ended without one is left out).
dirs=()
for d in "$out"/seed*/runs/*; do [[ -f $d/result.json ]] && dirs+=("$d"); done
# The truth's X and target poses are the same for every seed (only the noise and the arm's errors differ).
"$bin/handeye" report "${dirs[@]}" --truth "$out/seed1/sim-truth.json" --html "$out/report.html" |
  tee "$out/report.txt"
echo
echo "Written: $out/report.html (open it in a browser), $out/report.txt, $out/seeds.txt; the runs in $out/seed*/runs/"
