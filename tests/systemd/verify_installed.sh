#!/usr/bin/env bash
# The installed units: runs systemd/'s install rules into a temporary prefix (the build's
# programs linked in as PREFIX/bin), then `systemd-analyze verify` on what was installed (the
# prefix substituted into every path; any output fails) and checks nothing still names
# /usr/local/ and every file of systemd/ arrived.
# usage: verify_installed.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
src=$1
build=$2
if ! command -v systemd-analyze >/dev/null; then
  echo "SKIP: systemd-analyze not installed"
  exit 77
fi
pfx=$(mktemp -d)
trap 'rm -rf "$pfx"' EXIT
cmake -DCMAKE_INSTALL_PREFIX="$pfx" -P "$build/systemd/cmake_install.cmake" >/dev/null
mkdir -p "$pfx/bin"
for p in "$build"/bin/drivesim-*; do ln -s "$p" "$pfx/bin/"; done
placeholder=$pfx/.placeholder
printf '#!/bin/sh\nexit 0\n' >"$placeholder"; chmod +x "$placeholder"
[[ -x "$pfx/bin/drivesim-console" ]] || { ln -s "$placeholder" "$pfx/bin/drivesim-console"; echo "NOTE: drivesim-console not built: a placeholder"; }
fail=0
units=$pfx/lib/systemd/system
for f in "$src"/systemd/*.service "$src"/systemd/*.target "$src"/systemd/*.service.d/*.conf; do
  rel=${f#"$src/systemd/"}
  [[ -f "$units/$rel" ]] || { echo "FAIL: $rel not installed"; fail=1; }
done
for f in lib/sysusers.d/drivesim.conf lib/udev/rules.d/60-drivesim.rules lib/systemd/network/80-drivesim-can.network; do
  [[ -f "$pfx/$f" ]] || { echo "FAIL: $f not installed"; fail=1; }
done
if grep -rn '/usr/local/' "$pfx/lib"; then echo "FAIL: installed files still name /usr/local/"; fail=1; fi
grep -q "^ExecStart=$pfx/bin/drivesim-core " "$units/drivesim-core@.service" || { echo "FAIL: core's ExecStart not under the prefix"; fail=1; }
cd "$units"
for u in *@.service; do cp "$u" "${u/@.service/@test.service}"; cp "$u" "${u/@.service/@sim.service}"; done
for u in *@test.service *@sim.service iox-roudi.service *.target; do
  if ! out=$(systemd-analyze verify --man=no "./$u" 2>&1) || [[ -n "$out" ]]; then
    echo "FAIL: installed $u:"; echo "$out"; fail=1
  else
    echo "verified installed $u"
  fi
done
exit $fail
