#!/usr/bin/env bash
# bench/dds_latency_bench.sh — state-topic latency from drivesim-bridge to a subscriber, through
# iceoryx shared memory (config/dds/loopback.xml) and through UDP on lo
# (config/dds/loopback-noshm.xml), beside Cyclone's own ddsperf ping/pong with the same files.
#   usage: bench/dds_latency_bench.sh [SECONDS (default 10)] [BUILD_DIR (default build)]
# Prints a Markdown table (docs/dds.md, "Figures"); the raw output stays in a temporary folder
# it names. Runs in a network namespace of its own when it may create one (then it also counts
# the UDP datagrams each run received: next to none when shared memory carries the samples).
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then
  sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'
  exit 0
fi
secs=${1:-10}
build=${2:-build}
bin=$(cd "$build/bin" && pwd)
root=$PWD
for p in "$bin/drivesim-bridge" "$bin/drivesim-core"; do
  [[ -x $p ]] || { echo "dds_latency_bench: $p not built (cmake --build $build --target drivesim-bridge drivesim-core)" >&2; exit 1; }
done
command -v ddsperf >/dev/null || { echo "dds_latency_bench: ddsperf not installed (Debian: cyclonedds-tools)" >&2; exit 1; }

# RouDi first (one per machine; ours only if none is running).
roudi_pid=""
ns=""
cleanup() {
  [[ -n "$ns" ]] && { for p in $(ip netns pids "$ns" 2>/dev/null); do kill -9 "$p" 2>/dev/null || true; done; ip netns del "$ns" 2>/dev/null || true; }
  [[ -n "$roudi_pid" ]] && { kill -TERM "$roudi_pid" 2>/dev/null || true; wait "$roudi_pid" 2>/dev/null || true; }
}
trap cleanup EXIT
out=$(mktemp -d /tmp/drivesim-dds-bench-XXXXXX)
if ! pgrep -x iox-roudi >/dev/null; then
  iox-roudi -c "$root/config/iceoryx/roudi.toml" -l warning >"$out/roudi.log" 2>&1 &
  roudi_pid=$!
  for _ in $(seq 1 100); do grep -q "RouDi is ready" "$out/roudi.log" 2>/dev/null && break; sleep 0.1; done
  grep -q "RouDi is ready" "$out/roudi.log" || { echo "dds_latency_bench: iox-roudi did not start ($out/roudi.log)" >&2; exit 1; }
fi

run=()
if ip netns add "drivesim-dds-bench-$$" 2>/dev/null; then
  ns="drivesim-dds-bench-$$"
  ip -n "$ns" link set lo up
  run=(ip netns exec "$ns")
fi
udp_in() { "${run[@]}" awk '/^Udp:/ && $2 ~ /^[0-9]/ {print $2}' /proc/net/snmp; }
domain=$((60 + $$ % 100))

# One run: the core live for $secs s, the bridge, two echo subscribers (VehicleState: write →
# take; Telemetry: the core's wake-up for the tick → take).
bridge_run() {
  local cfg=$1 tag=$2 inst="bench$$"
  "${run[@]}" "$bin/drivesim-bridge" --echo vehicle --latency --quiet-samples --idle-exit 2 \
    --dds-config "$cfg" --dds-domain "$domain" >"$out/$tag.vehicle" 2>"$out/$tag.vehicle.err" &
  local e1=$!
  "${run[@]}" "$bin/drivesim-bridge" --echo telemetry --latency --quiet-samples --idle-exit 2 \
    --dds-config "$cfg" --dds-domain "$domain" >"$out/$tag.telemetry" 2>"$out/$tag.telemetry.err" &
  local e2=$!
  "${run[@]}" "$bin/drivesim-bridge" --instance "$inst" --dds-config "$cfg" --dds-domain "$domain" \
    --wait 30 --wait-subscribers 2 >"$out/$tag.bridge" 2>&1 &
  local b=$!
  for _ in $(seq 1 300); do grep -q "subscribers matched" "$out/$tag.bridge" && break; sleep 0.1; done
  local u0; u0=$(udp_in)
  "${run[@]}" "$bin/drivesim-core" -q --config "$root/config/rig.toml" --instance "$inst" \
    --duration "$secs" >"$out/$tag.core" 2>&1
  wait $b $e1 $e2
  echo $(( $(udp_in) - u0 )) >"$out/$tag.udp"
}

# ddsperf ping at 1 kHz (256 B keyed samples, K256: the size of VehicleState) and pong, both
# with the file; ddsperf reports half the round trip per second: the median of its per-second
# 50% and 99% figures is taken.
ddsperf_run() {
  local cfg=$1 tag=$2
  local u0; u0=$(udp_in)
  "${run[@]}" env CYCLONEDDS_URI="file://$cfg" ddsperf -i "$domain" -D $((secs + 2)) -T K256 pong waitset \
    >"$out/$tag.pong" 2>&1 &
  local p=$!
  sleep 0.5
  "${run[@]}" env CYCLONEDDS_URI="file://$cfg" ddsperf -i "$domain" -D "$secs" -T K256 ping 1kHz waitset \
    >"$out/$tag.ping" 2>&1 || true
  wait $p || true
  echo $(( $(udp_in) - u0 )) >"$out/$tag.udp"
}

max_col() {  # largest of ddsperf's per-second "<label> <value>us" figures
  grep -o " $2 [0-9.]*us" "$1" | awk '{ sub("us", "", $2); if ($2 + 0 > m) m = $2 + 0 } END { print m + 0 }'
}
field() {  # field FILE PREFIX KEY: KEY=value from the line starting with PREFIX
  awk -v p="$2" -v k="$3" '$1 == p { for (i = 2; i <= NF; i++) { split($i, a, "="); if (a[1] == k) print a[2] } }' "$1"
}
median_col() {  # median of ddsperf's per-second "<label> <value>us" figures
  grep -o " $2 [0-9.]*us" "$1" | awk '{ sub("us", "", $2); print $2 }' | sort -g |
    awk '{ v[NR] = $1 } END { if (NR) print v[int((NR + 1) / 2)]; else print "n/a" }'
}

for c in loopback loopback-noshm; do
  bridge_run "$root/config/dds/$c.xml" "bridge-$c"
  ddsperf_run "$root/config/dds/$c.xml" "ddsperf-$c"
done

echo "DDS latency, $secs s at 1 kHz, $(nproc) CPUs, $(uname -r); raw output in $out"
echo
echo "| path | config | samples | p50 [µs] | p99 [µs] | max [µs] | UDP datagrams in |"
echo "|---|---|---|---|---|---|---|"
for c in loopback loopback-noshm; do
  f="$out/bridge-$c.vehicle"
  t="$out/bridge-$c.telemetry"
  udp=$([[ -n "$ns" ]] && cat "$out/bridge-$c.udp" || echo "n/a")
  echo "| bridge → echo, VehicleState write → take | $c.xml | $(field "$f" write_to_take_us n) | $(field "$f" write_to_take_us p50) | $(field "$f" write_to_take_us p99) | $(field "$f" write_to_take_us max) | $udp |"
  echo "| core tick wake-up → echo take (Telemetry: ring, bridge polling, DDS) | $c.xml | $(field "$t" tick_wake_to_take_us n) | $(field "$t" tick_wake_to_take_us p50) | $(field "$t" tick_wake_to_take_us p99) | $(field "$t" tick_wake_to_take_us max) | |"
done
for c in loopback loopback-noshm; do
  f="$out/ddsperf-$c.ping"
  udp=$([[ -n "$ns" ]] && cat "$out/ddsperf-$c.udp" || echo "n/a")
  n=$(grep -o " cnt [0-9]*" "$f" | awk '{ s += $2 } END { print s + 0 }')
  echo "| ddsperf ping/pong K256 1 kHz, ½ round trip (p50, p99: median of the per-second figures; max: largest) | $c.xml | $n | $(median_col "$f" "50%") | $(median_col "$f" "99%") | $(max_col "$f" max) | $udp |"
done
for c in loopback loopback-noshm; do
  grep -h "echo drivesim_VehicleState" "$out/bridge-$c.vehicle.err" | sed "s/^/$c: /"
done
