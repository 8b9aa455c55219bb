#!/usr/bin/env bash
# Runs scripts/demo or scripts/fault-drill on the shorter demo scenario against the build tree as
# it is ($DRIVESIM_BUILD_DIR) and checks what the script leaves: the run's recording, frames,
# sound, latency report and summary; for the drill also the take-over, the core's restart by the
# launcher and the hand-back on the console's Resume. The scripts fail by themselves when a step
# of the rig does not happen (each wait is bounded); nothing here asserts a time.
#   usage: rig_script_test.sh demo|fault-drill SOURCE_DIR
set -euo pipefail
script=$1
src=$2
[[ -n "${DRIVESIM_BUILD_DIR:-}" ]] || { echo "rig_script_test: DRIVESIM_BUILD_DIR is not set" >&2; exit 2; }
for p in drivesim drivesim-core drivesim-daq drivesim-rig-sim drivesim-cab drivesim-cab-emu drivesim-bridge \
         drivesim-recorder drivesim-visual drivesim-audio drivesim-console; do
  [[ -x "$DRIVESIM_BUILD_DIR/bin/$p" ]] || { echo "SKIP: $p is not built"; exit 77; }
done
command -v iox-roudi >/dev/null || { echo "SKIP: iox-roudi is not installed"; exit 77; }
out=$(mktemp -d /tmp/drivesim-rig-XXXXXX)
trap 'rm -rf "$out"' EXIT
cd "$src"
status=0
"scripts/$script" config/scenarios/demo.toml "$out/run" || status=$?
fail=0
bad() { echo "FAIL: $*"; fail=1; }
((status == 0)) || bad "scripts/$script exited $status"
for f in recording.mcap telemetry.csv summary.html audio.wav latency.hist latency.svg launch.log; do
  [[ -s "$out/run/$f" ]] || bad "no $f"
done
frames=$(find "$out/run/visual" -name 'frame_*.png' 2>/dev/null | wc -l)
((frames > 0)) || bad "no frames in visual/"
grep -q "all services stopped" "$out/run/launch.log" || bad "the launch did not stop cleanly"
if [[ "$script" == fault-drill ]]; then
  grep -q "took over (core heartbeat stalled" "$out/run/logs/daq.log" || bad "the DAQ did not take over"
  grep -q "holding the platform until the operator's resume" "$out/run/logs/daq.log" || bad "the DAQ did not hold for the new core"
  grep -q "handed back to the core" "$out/run/logs/daq.log" || bad "the DAQ did not hand back"
  grep -q "watchdog timeout" "$out/run/launch.log" || bad "the launcher's watchdog did not fire"
  grep -q "DAQ take-over: homing trace" "$out/run/summary.html" || bad "the summary has no homing trace"
else
  run_s=$(awk -F, 'NR == 1 { for (i = 1; i <= NF; ++i) c[$i] = i; next } $c["motion_state"] == 4 { n++ } END { print n / 1000 }' "$out/run/telemetry.csv")
  echo "platform in RUN for $run_s s of the run"
  awk -v r="$run_s" 'BEGIN { exit !(r > 0) }' || bad "the platform never followed the washout"
fi
((fail == 0)) && echo "PASS: scripts/$script"
exit "$fail"
