#!/usr/bin/env bash
# bench/offline_speed.sh — the whole offline pipeline's real-time factor, per chassis model and
# integrator, for the vehicle alone and with the motion chain and the simulated hydraulic rig
# (one thread, and the motion halves on a second thread), on one scenario.
#   usage: bench/offline_speed.sh [RUNS (default 3)] [BUILD_DIR (default build)] [SCENARIO]
# Each row is the best of RUNS runs of `drivesim offline` (every tick a CSV row, as by default);
# the factor is simulated time over the whole job's wall time, the last rows written included.
# Prints a Markdown table (docs/performance.md) and the machine's load before it started (other
# work on the two cores lowers the figures). The outputs stay in a temporary folder it names.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then
  sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'
  exit 0
fi
runs=${1:-3}
build=${2:-build}
scenario=${3:-config/scenarios/iso3888-1-double-lane-change.toml}
[[ $runs =~ ^[1-9][0-9]*$ ]] || { echo "offline_speed: RUNS '$runs' is not a positive integer" >&2; exit 2; }
bin="$build/bin/drivesim"
[[ -x $bin ]] || { echo "offline_speed: $bin not built (cmake --build $build --target drivesim)" >&2; exit 1; }
[[ -f $scenario ]] || { echo "offline_speed: no scenario file $scenario" >&2; exit 2; }

out=$(mktemp -d /tmp/drivesim-offline-speed-XXXXXX)
root=$PWD
# A vehicle file with another integrator: a copy beside the original (its relative paths stay
# right), removed on exit.
cleanup() { rm -f config/vehicles/*.bench-*."$$".toml; }
trap cleanup EXIT
vehicle_with() {  # FILE INTEGRATOR → path
  local f=$1 integ=$2
  if grep -Eq "^integrator = \"$integ\"" "$f"; then echo "$f"; return; fi
  local copy="${f%.toml}.bench-$integ.$$.toml"
  sed -E "s/^integrator = \"[a-z0-9]+\"/integrator = \"$integ\"/" "$f" >"$copy"
  echo "$copy"
}

best() {  # ARGS… → best factor of $runs runs
  local b=0 f
  for _ in $(seq 1 "$runs"); do
    f=$("$bin" offline --scenario "$scenario" --out "$out/run" -q "$@" |
        sed -nE 's/.* ([0-9]+)× real time.*/\1/p')
    [[ -n $f ]] || { echo "offline_speed: no real-time factor from: $bin offline $*" >&2; exit 1; }
    (( f > b )) && b=$f
  done
  echo "$b"
}

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) CPUs; scenario $scenario; best of $runs"
echo
echo "| model | integrator | vehicle only | + motion, 1 thread | + motion, 2 threads |"
echo "|---|---|---|---|---|"
for spec in "acura_tsx.toml:-" "acura_tsx_lumped16.toml:rk4" "acura_tsx_lumped16.toml:ab3" \
            "acura_tsx_multibody14.toml:rk4" "acura_tsx_multibody14.toml:ab3"; do
  file="config/vehicles/${spec%%:*}"
  integ=${spec##*:}
  veh=$file
  [[ $integ != - ]] && veh=$(vehicle_with "$file" "$integ")
  model=$(grep -Eo '^model = "[a-z0-9_]+"' "$file" | cut -d'"' -f2 || true)
  [[ -n $model ]] || model=single_track
  a=$(best --vehicle "$veh" --no-motion)
  b=$(best --vehicle "$veh" --threads 1)
  c=$(best --vehicle "$veh" --threads 2)
  echo "| $model | ${integ/-/—} | ${a}× | ${b}× | ${c}× |"
done
echo
echo "outputs: $out (cd $root; rm -rf $out to clean up)"
