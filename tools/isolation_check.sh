#!/usr/bin/env bash
# The tests ignore what else runs on the machine: with a simulated cell (handeyed --sim) holding
# 127.0.0.1:3956 (its camera's GVCP port) and 127.0.0.1:5020 (its PLC port) in the machine's network
# namespace, the whole suite must pass, since each test that binds ports runs in a namespace of its own
# (tests/support/netns.sh). Run after a build, from anywhere:
#
#   tools/isolation_check.sh [--private] [--preset NAME] [CTEST_ARG...]
#
# --private runs the whole check in a network namespace of its own, standing in for the machine's: the
# same proof, without taking 127.0.0.1:3956 from other users of a shared machine for the suite's
# duration. The cell is started only, never sent a command (so its camera client never runs GigE Vision
# discovery). Exit status: ctest's.
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ "${1-}" == "--private" ]]; then
  shift
  exec unshare -n bash -c 'ip link set lo up && exec "$0" "$@"' "$0" "$@"
fi
preset=default
if [[ "${1-}" == "--preset" ]]; then
  preset=$2
  shift 2
fi
build=build
[[ "$preset" == default ]] || build="build-$preset"
handeyed="$build/bin/handeyed"
[[ -x "$handeyed" ]] || { echo "isolation_check: no $handeyed; build first (cmake --build --preset $preset)" >&2; exit 2; }

netns=$(readlink /proc/self/ns/net)
data=$(mktemp -d)
"$handeyed" --sim --data-dir "$data" >"$data/handeyed.log" 2>&1 &
cell=$!
stop_cell() {
  kill "$cell" 2>/dev/null && wait "$cell" 2>/dev/null
  rm -rf "$data"
}
trap stop_cell EXIT

cell_state="ours (pid $cell)"
for ((i = 0; ; i++)); do
  grep -q "listening on" "$data/handeyed.log" && break
  if ! kill -0 "$cell" 2>/dev/null; then
    # Another cell there already holds the ports: the condition of the check holds all the same.
    if grep -q "is in use" "$data/handeyed.log"; then
      cell_state="another program's (ours refused: $(grep -o '[A-Z]* [0-9.:]* is in use' "$data/handeyed.log"))"
      break
    fi
    echo "isolation_check: handeyed --sim did not start:" >&2
    cat "$data/handeyed.log" >&2
    exit 2
  fi
  ((i < 600)) || { echo "isolation_check: handeyed --sim not listening after 60 s" >&2; exit 2; }
  sleep 0.1
done
echo "isolation_check: a simulated cell in namespace $netns, $cell_state, holds:"
ss -Hulnp 'sport = :3956' | awk '{print "  UDP", $4}' | sort -u
ss -Htlnp 'sport = :5020' | awk '{print "  TCP", $4}' | sort -u

start=$(date +%s)
set +e
ctest --preset "$preset" "$@" 2>&1 | tee "$data/ctest.log"
rc=${PIPESTATUS[0]}
set -e
seconds=$(($(date +%s) - start))

summary=$(grep -E "tests passed, [0-9]+ tests failed out of" "$data/ctest.log" || echo "no ctest summary")
echo "isolation_check: beside the cell: $summary (${seconds} s, load $(cut -d' ' -f1-3 /proc/loadavg))"
if [[ "$cell_state" == ours* ]] && ! kill -0 "$cell" 2>/dev/null; then
  echo "isolation_check: the cell stopped during the run: the check is void" >&2
  exit 2
fi
exit "$rc"
