#!/bin/sh
# Runs a test program in a network namespace of its own: a loopback of its own (127.0.0.0/8, every port
# free) and no other interface, so what else runs on the machine (another simulated cell, another build's
# tests) cannot take its ports or answer its GigE Vision requests, and it cannot reach theirs. Where the
# machine does not allow it (unshare -n needs root), the program runs in the machine's namespace.
#
#   netns.sh --check            exit 0 if a namespace can be made here, 1 if not (CMake asks at configure)
#   netns.sh PROGRAM [ARG...]   PROGRAM in a namespace of its own if possible, else directly
#
# CMake gives it as the test programs' CROSSCOMPILING_EMULATOR: gtest_discover_tests runs both the
# listing (--gtest_list_tests) and every test through it.
set -u

can_unshare() {
  command -v ip >/dev/null && unshare -n true 2>/dev/null
}

if [ "${1-}" = "--check" ]; then
  can_unshare
  exit
fi
if can_unshare; then
  exec unshare -n sh -c 'ip link set lo up && exec "$@"' netns.sh "$@"
fi
echo "netns.sh: no network namespace here (unshare -n needs root); running in the machine's" >&2
exec "$@"
