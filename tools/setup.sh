#!/usr/bin/env bash
# Set-up for a fresh Debian 12 machine: installs the packages handeyed needs (apt-get; quick when all are
# present), then configures and builds into build/ (binaries in build/bin/).
#
#   tools/setup.sh           install + build the product (handeyed, handeye, handeyectl): what the demo needs
#   tools/setup.sh --test    install + build everything, run every test, then the same tests under ASan + UBSan
#                            (build-asan/), then the parsers' fuzzers (build-fuzz/, clang)
set -euo pipefail
cd "$(dirname "$0")/.."

# What the product builds and runs with (the demo included).
packages=(
  cmake ninja-build g++ pkg-config ccache systemd
  libeigen3-dev libceres-dev libfmt-dev libspdlog-dev libcli11-dev nlohmann-json3-dev libtomlplusplus-dev
  libopencv-dev libasio-dev libmodbus-dev libgpiod-dev libsystemd-dev libaravis-dev libusb-1.0-0-dev
  libcivetweb-dev  # the operator console's HTTP server
  libarchive-dev   # its download of a run directory as a tar
  libmosquitto-dev # MQTT to the plant's broker
)
# What only the tests need.
test_packages=(
  libgtest-dev libgmock-dev libbenchmark-dev clang-format iproute2 util-linux
  mbpoll    # an independent Modbus master against the daemon's register map
  curl      # an independent HTTP client against the daemon's JSON API
  mosquitto mosquitto-clients  # a real broker for mqtt_test, and mosquitto_sub to read what arrives
  python3-prometheus-client  # its parser checks GET /metrics
  chromium  # report_test renders handeye report's HTML headless
  dpkg-dev  # systemd_deb: dpkg-shlibdeps fills the package's Depends
  clang-16 libclang-rt-16-dev  # the parsers' libFuzzer fuzzers (clang 14 cannot build std::expected)
)

run_tests=0
for arg in "$@"; do
  case "$arg" in
    --test) run_tests=1 ;;
    *) echo "usage: tools/setup.sh [--test]" >&2; exit 2 ;;
  esac
done
((run_tests)) && packages+=("${test_packages[@]}")

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

jobs=$(nproc)
if ! ((run_tests)); then
  cmake --preset default -DHANDEYE_TESTS=OFF >/dev/null
  cmake --build --preset default -j "$jobs" --target handeyed handeye handeyectl
  exit 0
fi
cmake --preset default -DHANDEYE_TESTS=ON >/dev/null
cmake --build --preset default -j "$jobs"
ctest --preset default -j "$jobs"
cmake --preset asan >/dev/null
cmake --build --preset asan -j "$jobs"
ctest --preset asan -j "$jobs"
# The parsers' fuzzers (tests/fuzz): built alone, each run for HANDEYE_FUZZ_SECONDS over its seed corpus.
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j "$jobs"
ctest --preset fuzz -j 2
