#!/usr/bin/env bash
# The shipped configuration through handeyed --check-config, beside a valid sensor.yaml (SENSOR: which
# the integrator supplies on a real cell).
#   config.sh default HANDEYED CONFIG DIR SENSOR   exits 0 and says OK
#   config.sh typo HANDEYED CONFIG DIR SENSOR      a misspelt key: exits 1 naming file:line and the key
#   config.sh every_key HANDEYED CONFIG DIR SENSOR "SOURCES"
#                                           every key the sources read (daemon/config.cpp, the
#                                           driver registry daemon/devices.cpp) is in the file, and with
#                                           every commented default uncommented the file still passes
# Each run works in a new directory DIR.XXXXXX (mktemp -d), removed when it passes: two copies of the
# suite in one build tree at once do not share it.
set -euo pipefail
mode=$1 handeyed=$2 config=$3 dir=$4 sensor=$5 source=${6:-}
dir=$(mktemp -d "$dir.XXXXXX")
trap '[ $? -ne 0 ] || rm -rf "$dir"' EXIT
cp "$config" "$dir/handeyed.toml"
cp "$sensor" "$dir/sensor.yaml"
cp "$(dirname "$0")/robot.json" "$dir/robot.json"  # the controller's model robot.model names, when set
# What mqtt.password_file and mqtt.ca_file name, when set: the password only its owner may read, and a CA
# file (--check-config only reads it).
printf 'secret\n' >"$dir/mqtt-password" && chmod 600 "$dir/mqtt-password"
printf -- '-----BEGIN CERTIFICATE-----\n' >"$dir/plant-ca.pem"

case $mode in
  default)
    set +e
    out=$("$handeyed" --check-config --config "$dir/handeyed.toml" 2>&1)
    rc=$?
    set -e
    echo "$out"
    grep -qF ': OK (robot epson 192.168.0.1:5000, camera aravis 192.168.1.20, laser modbus 192.168.0.50:502' <<<"$out" ||
      { echo "FAIL: not the shipped values"; exit 1; }
    # Without the sensor model the daemon must not start: the message names sensor.file.
    rm "$dir/sensor.yaml"
    set +e
    out=$("$handeyed" --check-config --config "$dir/handeyed.toml" 2>&1)
    rc=$?
    set -e
    echo "$out"
    [ $rc -eq 1 ] && grep -q 'sensor.file' <<<"$out" || { echo "FAIL: a missing sensor.yaml passed"; exit 1; }
    ;;
  typo)
    # robot.host -> robot.hots, on the line where it is.
    line=$(grep -n '^host = "192.168.0.1"' "$dir/handeyed.toml" | cut -d: -f1)
    [ -n "$line" ] || { echo "FAIL: robot.host not found in $config"; exit 1; }
    sed -i "${line}s/^host/hots/" "$dir/handeyed.toml"
    set +e
    out=$("$handeyed" --check-config --config "$dir/handeyed.toml" 2>&1)
    rc=$?
    set -e
    echo "$out"
    [ $rc -eq 1 ] || { echo "FAIL: exited $rc, expected 1"; exit 1; }
    grep -qF "$dir/handeyed.toml:$line:" <<<"$out" && grep -qF 'robot.hots' <<<"$out" ||
      { echo "FAIL: the message does not name $dir/handeyed.toml:$line and robot.hots"; exit 1; }
    ;;
  every_key)
    missing=0
    for key in $(grep -ho '"[a-z]*\.[a-z_]*"' $source | tr -d '"' | sort -u); do
      section=${key%%.*} name=${key#*.}
      # The key, set or commented out, inside its [section].
      if ! awk -v s="[$section]" -v k="$name" '
          /^\[/ { in_s = ($0 == s) }
          in_s && $0 ~ "^#?" k " = " { found = 1 }
          END { exit !found }' "$dir/handeyed.toml"; then
        echo "FAIL: $key (read by $source) is not in $config"; missing=1
      fi
    done
    [ $missing -eq 0 ] || exit 1
    sed -i -E 's/^#([a-z_]+ = )/\1/' "$dir/handeyed.toml"
    set +e
    out=$("$handeyed" --check-config --config "$dir/handeyed.toml" 2>&1)
    rc=$?
    set -e
    echo "$out"
    [ $rc -eq 0 ] || { echo "FAIL: with the commented defaults set, --check-config exited $rc"; exit 1; }
    ;;
  chessboard)
    # A board whose orientation a view cannot tell, and one with a fractional corner count: each named.
    for corners in '[10, 8]' '[11, 8.5]'; do
      sed -i -E "s/^#?inner_corners = .*/inner_corners = $corners/" "$dir/handeyed.toml"
      line=$(grep -n '^inner_corners' "$dir/handeyed.toml" | cut -d: -f1)
      set +e
      out=$("$handeyed" --check-config --config "$dir/handeyed.toml" 2>&1)
      rc=$?
      set -e
      echo "$out"
      [ $rc -eq 1 ] && grep -q "handeyed.toml:$line:.*chessboard" <<<"$out" ||
        { echo "FAIL: inner_corners = $corners passed, or its line $line is not named"; exit 1; }
    done
    ;;
  *) echo "usage: config.sh default|typo|every_key|chessboard HANDEYED CONFIG DIR SENSOR [SOURCES]" >&2; exit 2 ;;
esac
echo "OK"
