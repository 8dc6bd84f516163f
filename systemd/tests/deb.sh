#!/usr/bin/env bash
# The Debian package as `cmake --build BUILD --target package` makes it (cpack on the build tree's
# CPackConfig.cmake, here into a directory of the test's), unpacked into a scratch root with dpkg -x:
# its control fields, conffiles and maintainer scripts, where its files are and their modes, postinst
# run on the scratch root (DPKG_ROOT, as dpkg --root runs it), the installed unit through
# systemd-analyze verify, and the installed handeyed --check-config on the installed configuration:
# refused as shipped (no sensor model), passed with SENSOR beside it.
#   deb.sh CPACK BUILD_DIR WORK_DIR SYSTEMD_ANALYZE SENSOR
# Each run works in a new directory WORK_DIR.XXXXXX (mktemp -d), removed when it passes; cpack installs the
# build tree (its install_manifest.txt, systemd/installed/) holding BUILD_DIR/install_tree.lock, as
# install.sh does: two copies of the suite in one build tree at once take turns there, not only the tests
# of one ctest (RESOURCE_LOCK).
set -uo pipefail
cpack=$1 build=$2 work=$3 analyze=$4 sensor=$5
if ! command -v dpkg-shlibdeps >/dev/null; then
  echo "SKIP: dpkg-shlibdeps not found (Debian: package dpkg-dev); cpack refuses to make the package without it"
  exit 77
fi
if [ -z "$analyze" ] || [ ! -x "$analyze" ]; then
  echo "SKIP: systemd-analyze not found (Debian: package systemd)"
  exit 77
fi

work=$(mktemp -d "$work.XXXXXX") || exit 1
if ! flock "$build/install_tree.lock" "$cpack" --config "$build/CPackConfig.cmake" -B "$work/package" \
  >"$work/cpack.log" 2>&1; then
  cat "$work/cpack.log"
  echo "FAIL: cpack"
  exit 1
fi
debs=("$work"/package/handeyed_*.deb)
deb=${debs[0]}
[ -f "$deb" ] || { cat "$work/cpack.log"; echo "FAIL: no handeyed_*.deb made"; exit 1; }
echo "package: $(basename "$deb")"

fail=0
check() {  # check WHAT COMMAND...
  local what=$1
  shift
  if "$@"; then echo "ok: $what"; else echo "FAIL: $what"; fail=1; fi
}

# Control: the libraries from dpkg-shlibdeps and systemd; the conffile; the maintainer scripts.
depends=$(dpkg-deb -f "$deb" Depends)
echo "Depends: $depends"
for dep in systemd libsystemd0 libopencv-core libmodbus libaravis libcivetweb libarchive; do
  check "Depends names $dep" grep -qE "(^|, )${dep}" <<<"$depends"
done
dpkg-deb -e "$deb" "$work/control"
check "conffiles is the configuration" diff <(echo /etc/handeyed/handeyed.toml) "$work/control/conffiles"
for script in postinst prerm postrm; do
  check "$script is executable" test -x "$work/control/$script"
  check "$script is valid sh" sh -n "$work/control/$script"
done

# Files and modes as the package has them (dpkg -x does not keep owners).
listing=$(dpkg-deb -c "$deb")
mode_of() { awk -v p="./${1#/}" '$6 == p { print $1, $2 }' <<<"$listing"; }
for program in handeyed handeye handeyectl; do
  check "/usr/bin/$program root 0755" test "$(mode_of /usr/bin/$program)" = "-rwxr-xr-x root/root"
done
check "the configuration 0640 root (the group comes with postinst)" \
  test "$(mode_of /etc/handeyed/handeyed.toml)" = "-rw-r----- root/root"
check "no file outside /usr and /etc" test -z "$(awk '$6 != "./" && $6 !~ "^\\./(usr|etc)/" { print $6 }' <<<"$listing")"

root=$work/root
dpkg-deb -x "$deb" "$root"
for file in /usr/lib/systemd/system/handeyed.service /usr/lib/sysusers.d/handeyed.conf \
  /usr/share/handeyed/epson/handeye_server.prg /usr/share/handeyed/epson/INSTALL.md; do
  check "$file" test -f "$root$file"
done

# The unit names what the package installed.
unit=$root/usr/lib/systemd/system/handeyed.service
check "ExecStart runs the installed handeyed on the installed configuration" \
  grep -qx 'ExecStart=/usr/bin/handeyed --config /etc/handeyed/handeyed.toml' "$unit"
check "Documentation is installed" grep -qx 'Documentation=file:///usr/share/handeyed/epson/INSTALL.md' "$unit"
# systemd-analyze verify wants ExecStart= on this machine (--root would want the root to hold systemd's
# own units too): as verify.sh checks the build tree's unit, check a copy naming the scratch root's binary.
mkdir -p "$work/verify"
sed "s|^ExecStart=/usr/bin/|ExecStart=$root/usr/bin/|" "$unit" >"$work/verify/handeyed.service"
check "systemd-analyze verify" bash "$(dirname "$0")/verify.sh" "$analyze" "$work/verify/handeyed.service"

# postinst on the scratch root: the user and group in the root's /etc, the configuration root:handeyed
# 0640. chown needs root (or fakeroot, which the stat must then run under too).
config=$root/etc/handeyed/handeyed.toml
as_root=()
[ "$(id -u)" -eq 0 ] || as_root=(fakeroot)
if [ "$(id -u)" -eq 0 ] || command -v fakeroot >/dev/null; then
  owner=$(DPKG_ROOT=$root "${as_root[@]}" sh -c '"$1" configure "" && stat -c "%u:%g %a" "$2"' sh \
    "$work/control/postinst" "$config")
  check "postinst configure" test $? -eq 0
  gid=$(awk -F: '$1 == "handeyed" { print $3 }' "$root/etc/group")
  check "postinst made the user handeyed" grep -q '^handeyed:x:[0-9]*:'"$gid"':.*:/var/lib/handeyed:' "$root/etc/passwd"
  check "the configuration is root:handeyed 0640 ($owner)" test -n "$gid" -a "$owner" = "0:$gid 640"
else
  echo "skipped: postinst (chown needs root or fakeroot)"
fi

# As shipped the configuration names a sensor.yaml that only the integrator can supply: the installed
# daemon refuses it, naming the key. With one beside it, the installed daemon passes it.
handeyed=$root/usr/bin/handeyed
out=$("$handeyed" --check-config --config "$config" 2>&1)
rc=$?
echo "$out"
check "as shipped, --check-config refuses the missing sensor.file" test $rc -eq 1 -a -n "$(grep -F sensor.file <<<"$out")"
cp "$sensor" "$root/etc/handeyed/sensor.yaml"
out=$("$handeyed" --check-config --config "$config" 2>&1)
rc=$?
echo "$out"
check "with sensor.yaml, --check-config passes the installed configuration" test $rc -eq 0

((fail)) || rm -rf "$work"
exit $fail
