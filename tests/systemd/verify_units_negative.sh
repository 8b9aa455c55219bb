#!/usr/bin/env bash
# verify_units.sh must fail on each broken copy of the units: one mutation at a time, each with
# the message it must give. (So the lint is known to catch what it claims to.)
# usage: verify_units_negative.sh SOURCE_DIR BIN_DIR
set -uo pipefail
src=$1
bin=$2
here=$(dirname "$0")
if ! command -v systemd-analyze >/dev/null; then
  echo "SKIP: systemd-analyze not installed"
  exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail=0
# mutation: FILE (under the copy) # sed expression # text the failure must contain
mutations=(
  "systemd/drivesim-core@.service#s/^LimitRTPRIO=.*/LimitRTPRIO=50/#LimitRTPRIO=50 below thread.core.priority"
  "config/threads.toml#s/^priority = 80/priority = 90/#below thread.core.priority=90"
  "systemd/drivesim-cab@.service#s/^CPUAffinity=0$/CPUAffinity=0 1/#holds thread.core.cpu=1"
  "systemd/drivesim-core@.service#s/^CPUAffinity=.*/CPUAffinity=0/#does not hold thread.core.cpu=1"
  "systemd/drivesim-cab@.service#s|^DeviceAllow=char-ttyS rw|DeviceAllow=/dev/sda rw|#DeviceAllow=/dev/sda is not one"
  "systemd/drivesim-core@.service#/^NoNewPrivileges=yes/d#NoNewPrivileges=yes missing"
  "systemd/drivesim-daq@.service#s/^WatchdogSec=.*/WatchdogSek=1s/#WatchdogSek"
  "systemd/drivesim-daq@.service#s/^Type=notify/Type=simple/#Type=notify missing"
  "systemd/drivesim-visual@.service#s|^ExecStart=[^ ]*|ExecStart=/nonexistent/drivesim-visual|#drivesim-visual@test.service"
  "systemd/drivesim-sim.target#/^PropagatesStopTo=/s/ drivesim-cab@sim.service$//#PropagatesStopTo= differs from Wants="
  "systemd/drivesim-audio@.service#s/^\\[Unit\\]$/[Unit]\\nPartOf=drivesim.target/#PartOf= ties every instance"
  "systemd/drivesim-daq@sim.service.d/10-sim.conf#s/--rt-priority 70/--rt-priority 75/#--rt-priority 75 above LimitRTPRIO=70"
)
for m in "${mutations[@]}"; do
  IFS='#' read -r file expr want <<<"$m"
  rm -rf "$work/src"
  mkdir -p "$work/src/config"
  cp -r "$src/systemd" "$work/src/"
  cp "$src/config/threads.toml" "$work/src/config/"
  sed -i -e "$expr" "$work/src/$file"
  if cmp -s "$src/$file" "$work/src/$file"; then
    echo "FAIL: mutation '$expr' did not change $file"; fail=1; continue
  fi
  out=$(bash "$here/verify_units.sh" "$work/src" "$bin" 2>&1)
  rc=$?
  if [[ $rc -eq 0 ]]; then
    echo "FAIL: $file with '$expr' passed verify_units.sh"; fail=1
  elif ! grep -qF -- "$want" <<<"$out"; then
    echo "FAIL: $file with '$expr': no '$want' in:"; echo "$out" | grep FAIL; fail=1
  else
    echo "caught: $file '$expr' → $(grep -F -- "$want" <<<"$out" | head -1)"
  fi
done
exit $fail
