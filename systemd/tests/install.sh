#!/usr/bin/env bash
# cmake --install into a DESTDIR: every file where systemd and the unit expect it, the unit naming the
# installed binary and configuration, and a second install keeping an edited configuration.
#   install.sh CMAKE BUILD_DIR DESTDIR UNITDIR SYSUSERSDIR CONFIG_DIR BINDIR DOC_DIR PREFIX
# Directories may be relative to PREFIX, as in the install rules. Each run installs into a new directory
# DESTDIR.XXXXXX (mktemp -d), removed when it passes, holding BUILD_DIR/install_tree.lock throughout: an
# install writes the build tree's install_manifest.txt and systemd/installed/ (so does deb.sh's cpack),
# and two copies of the suite in one build tree at once must take turns there too.
set -euo pipefail
cmake=$1 build=$2 dest=$3 unitdir=$4 sysusersdir=$5 configdir=$6 bindir=$7 docdir=$8 prefix=$9
full() { case $1 in /*) echo "$1" ;; *) echo "$prefix/$1" ;; esac; }
unitdir=$(full "$unitdir") sysusersdir=$(full "$sysusersdir")

dest=$(mktemp -d "$dest.XXXXXX")
exec 9>"$build/install_tree.lock"
flock 9
DESTDIR=$dest "$cmake" --install "$build" >"$dest.log" 2>&1 || { cat "$dest.log"; exit 1; }

fail=0
# The staged tree holds exactly what the install manifest lists (paths without DESTDIR): nothing went
# outside DESTDIR.
if ! diff <(sort "$build/install_manifest.txt") <(cd "$dest" && find . -type f | sed 's/^\.//' | sort); then
  echo "FAIL: install_manifest.txt and the files under DESTDIR differ"; fail=1
fi
expect() {  # expect TEST PATH
  if test "$1" "$dest$2"; then echo "ok: $2"; else echo "FAIL: $2 (test $1)"; fail=1; fi
}
expect -x "$bindir/handeyed"
expect -x "$bindir/handeye"
expect -f "$unitdir/handeyed.service"
expect -f "$sysusersdir/handeyed.conf"
expect -f "$configdir/handeyed.toml"
expect -f "$docdir/epson/handeye_server.prg"
expect -f "$docdir/epson/INSTALL.md"

unit=$dest$unitdir/handeyed.service
if grep -q '@[A-Z_]*@' "$unit"; then echo "FAIL: unconfigured @VAR@ left in the unit"; fail=1; fi
# The unit's ExecStart names the installed binary and configuration (no build-tree or DESTDIR path).
exec_start=$(sed -n 's/^ExecStart=//p' "$unit")
echo "ExecStart=$exec_start"
read -r binary opt config <<<"$exec_start"
[ "$binary" = "$bindir/handeyed" ] && [ -x "$dest$binary" ] || { echo "FAIL: ExecStart binary $binary"; fail=1; }
[ "$opt" = "--config" ] && [ -f "$dest$config" ] || { echo "FAIL: ExecStart configuration $config"; fail=1; }
grep -qx 'u handeyed - "handeyed hand-eye calibration" /var/lib/handeyed' "$dest$sysusersdir/handeyed.conf" ||
  { echo "FAIL: sysusers line"; fail=1; }

# Installing again keeps an edited configuration and puts the shipped one beside it.
echo '# edited by the integrator' >>"$dest$configdir/handeyed.toml"
DESTDIR=$dest "$cmake" --install "$build" >"$dest.log" 2>&1 || { cat "$dest.log"; exit 1; }
if grep -q 'edited by the integrator' "$dest$configdir/handeyed.toml"; then
  echo "ok: a second install keeps the edited configuration"
else
  echo "FAIL: a second install overwrote the edited configuration"; fail=1
fi
expect -f "$configdir/handeyed.toml.default"

((fail)) || rm -rf "$dest" "$dest.log"
exit $fail
