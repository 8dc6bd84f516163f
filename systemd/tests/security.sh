#!/usr/bin/env bash
# systemd-analyze security on the unit file (offline): the overall exposure must stay at most MAX
# (0 = fully sandboxed, 10 = not at all; systemd calls up to 3.9 "OK").
#   security.sh SYSTEMD_ANALYZE UNIT MAX
set -uo pipefail
analyze=$1 unit=$2 max=$3
if [ -z "$analyze" ] || [ ! -x "$analyze" ]; then
  echo "SKIP: systemd-analyze not found (Debian: package systemd)"
  exit 77
fi
out=$("$analyze" security --offline=true --no-pager "$unit" 2>&1)
rc=$?
# The settings that still cost exposure, and the total.
grep -F "✗" <<<"$out"
line=$(grep -F "Overall exposure level" <<<"$out")
echo "$line"
score=$(sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p' <<<"$line")
if [ $rc -ne 0 ] || [ -z "$score" ]; then
  echo "$out"
  echo "FAIL: systemd-analyze security exited $rc or printed no score"
  exit 1
fi
if ! awk -v s="$score" -v m="$max" 'BEGIN { exit !(s <= m) }'; then
  echo "FAIL: exposure $score is above $max: a sandboxing setting was dropped or weakened"
  exit 1
fi
echo "OK: exposure $score <= $max"
