#!/bin/sh
# The proof that a test in a network namespace of its own (netns.sh) is isolated from what runs where
# CTest runs: in a namespace standing in for the machine's, a simulated cell (handeyed --sim) holds
# 127.0.0.1:3956 (GVCP) and its PLC port; there a test program with a simulated camera
#   - fails when run directly (it would share the cell's port; the probe of sim/sim_ports refuses), and
#   - passes through netns.sh.
# tools/isolation_check.sh does the same with the whole suite and the machine's own namespace.
#
#   isolation_test.sh NETNS_SH HANDEYED TEST_PROGRAM GTEST_FILTER WORK_DIR
#
# Each run works in a new directory WORK_DIR.XXXXXX (mktemp -d), kept when it fails: two copies of the
# suite in one build tree at once do not remove each other's cell log.
#
# Exits 77 (skipped) where network namespaces cannot be made.
set -u

if [ "${1-}" != "--inside" ]; then
  sh "$1" --check || { echo "no network namespaces here (unshare -n needs root): skipped"; exit 77; }
  exec unshare -n sh "$0" --inside "$@"
fi
shift
netns=$1 handeyed=$2 program=$3 filter=$4 work=$5

ip link set lo up || exit 1
work=$(mktemp -d "$work.XXXXXX") || exit 1
"$handeyed" --sim --data-dir "$work/data" >"$work/handeyed.log" 2>&1 &
cell=$!
trap 'kill $cell 2>/dev/null; wait $cell 2>/dev/null' EXIT
i=0
until grep -q "listening on" "$work/handeyed.log"; do
  i=$((i + 1))
  if [ $i -gt 1200 ] || ! kill -0 $cell 2>/dev/null; then
    echo "FAIL: the cell (handeyed --sim) did not start:"
    cat "$work/handeyed.log"
    exit 1
  fi
  sleep 0.1
done
echo "cell: $(grep -o 'listening on [^,]*' "$work/handeyed.log"), its camera on 127.0.0.1:3956"

if "$program" --gtest_filter="$filter" >"$work/direct.log" 2>&1; then
  echo "FAIL: $filter passed beside the cell in the same namespace: this check proves nothing"
  exit 1
fi
if ! grep -q "127.0.0.1:3956" "$work/direct.log"; then
  echo "FAIL: $filter failed beside the cell, but not for its port:"
  cat "$work/direct.log"
  exit 1
fi
echo "directly, beside the cell: fails ($(grep -o 'UDP 127.0.0.1:3956 is in use' "$work/direct.log" | head -1))"

if ! sh "$netns" "$program" --gtest_filter="$filter" >"$work/netns.log" 2>&1; then
  echo "FAIL: $filter through netns.sh, beside the cell:"
  cat "$work/netns.log"
  exit 1
fi
echo "through netns.sh, beside the cell: passes"
kill -0 $cell 2>/dev/null || { echo "FAIL: the cell stopped meanwhile"; exit 1; }
rm -rf "$work"
