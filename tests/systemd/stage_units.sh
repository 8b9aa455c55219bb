# Sourced by verify_units.sh and security_units.sh: copies systemd/ into $tmp with the installed
# paths pointed at the build's binaries and the source tree's config (systemd-analyze verify
# checks that every ExecStart= program exists), and instantiates each template as @test and
# @sim (the sim instance's drop-ins come along). A program not built here (drivesim-console,
# not written yet; iox-roudi without Debian's iceoryx) is pointed at a placeholder executable
# and said so, so its unit is still checked for everything else.
stage_units() {
  local src bin tmp=$3
  src=$(realpath "$1")
  bin=$(realpath "$2")  # ExecStart= needs absolute paths
  local placeholder=$tmp/.placeholder-program
  printf '#!/bin/sh\nexit 0\n' >"$placeholder"
  chmod +x "$placeholder"
  local f name
  for f in "$src"/systemd/*.service "$src"/systemd/*.target; do
    name=$(basename "$f")
    sed -e "s|/usr/local/bin/|$bin/|g" -e "s|/usr/local/share/drivesim/config/|$src/config/|g" "$f" >"$tmp/$name"
  done
  local d
  for d in "$src"/systemd/*.service.d; do
    [[ -d "$d" ]] || continue
    mkdir -p "$tmp/$(basename "$d")"
    for f in "$d"/*.conf; do
      sed -e "s|/usr/local/bin/|$bin/|g" -e "s|/usr/local/share/drivesim/config/|$src/config/|g" "$f" \
        >"$tmp/$(basename "$d")/$(basename "$f")"
    done
  done
  # Programs that are not there: a placeholder, said so.
  local prog
  for f in "$tmp"/*.service "$tmp"/*.service.d/*.conf; do
    for prog in $(sed -n 's/^ExecStart=[-@:+!]*\([^ ]*\).*/\1/p' "$f"); do
      # Only the programs known to be missing here; any other missing program fails verify.
      if [[ ! -x "$prog" && ( "$(basename "$prog")" == drivesim-console || "$(basename "$prog")" == iox-roudi ) ]]; then
        echo "NOTE: $(basename "$f"): $prog is not built here; ExecStart= checked against a placeholder"
        sed -i "s|^ExecStart=$prog|ExecStart=$placeholder|" "$f"
      fi
    done
  done
  for f in "$tmp"/*@.service; do
    cp "$f" "${f/@.service/@test.service}"
    cp "$f" "${f/@.service/@sim.service}"
  done
}
