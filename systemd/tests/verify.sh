#!/usr/bin/env bash
# systemd-analyze verify on the unit: syntax, known settings, ExecStart executable. Warnings fail too.
#   verify.sh SYSTEMD_ANALYZE UNIT
set -uo pipefail
analyze=$1 unit=$2
if [ -z "$analyze" ] || [ ! -x "$analyze" ]; then
  echo "SKIP: systemd-analyze not found (Debian: package systemd)"
  exit 77
fi
# Offline: no running systemd needed. Verify also loads the units named in After=/Wants=, which may be
# absent on a minimal machine; only lines about our unit count.
out=$("$analyze" verify --man=no "$unit" 2>&1)
rc=$?
echo "$out"
ours=$(grep -F "$(basename "$unit")" <<<"$out" || true)
if [ $rc -ne 0 ] || [ -n "$ours" ]; then
  echo "FAIL: systemd-analyze verify $unit (exit $rc)"
  exit 1
fi
echo "OK: systemd-analyze verify $unit"
