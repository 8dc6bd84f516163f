#!/bin/bash
# The main job, end to end on this machine: handeyed with the simulated cell (robot controller, laser and
# GigE Vision camera on loopback), starting from a new sensor's nominal sensor.yaml, runs a sensor
# calibration over the chessboard, a full automatic hand-eye calibration over the circle target, a robot
# calibration over the cell's two chessboards, the hand-eye calibration again and a verification, driven
# over its PLC protocol by handeyectl, which prints each result and its error against the simulator's
# truth.
#   tools/demo.sh [DATA_DIR]        (default /tmp/handeyed-demo; needs a build: tools/setup.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=build/bin
data=${1:-/tmp/handeyed-demo}
port=${HANDEYED_DEMO_PORT:-5020}
for b in handeyed handeyectl; do
  [[ -x $bin/$b ]] || { echo "demo: $bin/$b is missing: run tools/setup.sh first" >&2; exit 1; }
done
rm -rf "$data"
mkdir -p "$data"
"$bin/handeyed" --sim --data-dir "$data" --port "$port" 2>"$data/handeyed.log" &
daemon=$!
trap 'kill $daemon 2>/dev/null; wait $daemon 2>/dev/null || true' EXIT
for _ in $(seq 100); do
  "$bin/handeyectl" --port "$port" ping >/dev/null 2>&1 && break
  kill -0 $daemon 2>/dev/null || { cat "$data/handeyed.log" >&2; exit 1; }
  sleep 0.2
done
echo "handeyed --sim is up on 127.0.0.1:$port (log: $data/handeyed.log)"
current_run() { "$bin/handeyectl" --port "$port" --json status | sed -n 's/.*"run":"\([^"]*\)".*/\1/p'; }
echo
echo "== 1. Sensor calibration (chessboard): camera, laser plane, and X by AX = XB"
"$bin/handeyectl" --port "$port" sensor start --wait --truth "$data/sim-truth.json"
sensor_run=$(current_run)
echo
echo "== 2. Hand-eye calibration (circle target) with the calibrated sensor"
# The simulated arm errs as real arms do (DESIGN.md 13): X's honest uncertainty exceeds what the default
# limits accept (exit 3: the run's result is shown, with why it was not accepted).
hand_eye() {
  local rc=0
  "$bin/handeyectl" --port "$port" calib start --wait --truth "$data/sim-truth.json" || rc=$?
  [[ $rc == 0 || $rc == 3 ]] || exit $rc
}
hand_eye
before_run=$(current_run)
echo
echo "== 3. Robot calibration (two chessboards): the arm's geometric errors, identified from the corners"
"$bin/handeyectl" --port "$port" robot start --wait
robot_run=$(current_run)
echo
echo "== 4. Hand-eye calibration again, the flange poses now from the corrected model"
hand_eye
run=$(current_run)
echo
echo "== 5. Verification: 16 new circle poses measured with that X"
"$bin/handeyectl" --port "$port" verify start --wait --truth "$data/sim-truth.json"
echo
echo "Recorded datasets: $data/runs/$sensor_run (the sensor run; again with: $bin/handeye sensor-calib $data/runs/$sensor_run)"
echo "                   $data/runs/$before_run (the hand-eye run before; again with: $bin/handeye solve $data/runs/$before_run)"
echo "                   $data/runs/$robot_run (the robot run; again with: $bin/handeye robot-calib $data/runs/$robot_run --robot $data/sim/robot.json)"
echo "                   $data/runs/$run (the hand-eye run after; again with: $bin/handeye solve $data/runs/$run --robot $data/runs/$run/active-robot.json)"
