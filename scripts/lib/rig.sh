# scripts/lib/rig.sh — the whole simulated rig under `drivesim launch`, shared by scripts/demo and
# scripts/fault-drill. Sourced, not run. The caller sets: root (the checkout), bin (build/bin),
# out / out_abs (the output folder), instance, scenario_abs, duration (the scenario's [s]).
#
#   rig_write_configs   this run's DAQ files (bus sockets in the output folder) and launch file
#   rig_start           iox-roudi if none runs, then `drivesim launch`; waits for the core
#   rig_console_port    the console's port, once it listens
#   rig_screenshot F    the console page as a PNG (Chromium, headless), if Chromium is there
#   rig_stop            stops the launch (every service in reverse order) and the RouDi it started
#   rig_reports         MCAP → CSV, latency report, plots, the offline run, cueing, summary.html

rig_roudi_started=0
rig_launch_pid=
rig_started_ns=0

rig_log() { echo "$(basename "$0"): $*"; }

rig_write_configs() {
  # The simulated CAN bus between drivesim-daq and drivesim-rig-sim: two datagram sockets in
  # the output folder. The DAQ's heartbeat timeout is relaxed from the rig's 10 ms for a
  # workstation that also renders the view (docs/daq.md).
  local f
  for f in sim rig_sim; do
    sed -e "s|^platform *= *\"\.\./|platform = \"$root/config/|" \
        -e "s|/tmp/drivesim.daq.can|$out_abs/daq.can|" -e "s|/tmp/drivesim.rig-sim.can|$out_abs/rig-sim.can|" \
        -e 's|^heartbeat_timeout_ms = 10$|heartbeat_timeout_ms = 25|' \
        "$root/config/daq/$f.toml" >"$out_abs/daq-$f.toml"
  done
  local frames_s
  frames_s=$(awk -v d="$duration" 'BEGIN { printf "%.0f", d + 4 }')
  # The launch file: config/launch/sim.toml's services with this run's files, plus the DDS
  # bridge, the MCAP recorder, the driver's view, the sound and the console.
  cat >"$out_abs/launch.toml" <<EOF
# Written by $(basename "$0") for this run (config/launch/sim.toml is the general one).
[launch]
instance = "$instance"
stop_timeout_s = 5

[service.core]
command = ["drivesim-core", "--config", "$root/config/rig.toml", "--instance", "$instance",
           "--rig", "daq", "--feedback-timeout-ms", "40", "--scenario", "$scenario_abs",
           "--histogram-out", "$out_abs/latency.hist"]
type = "notify"
watchdog_s = 2.0
ready_timeout_s = 20
restart = "on-failure"
restart_delay_s = 1
start_limit_burst = 5
start_limit_interval_s = 60

[service.rig-sim]
command = ["drivesim-rig-sim", "--config", "$out_abs/daq-rig_sim.toml", "--rt-priority", "60", "--quiet"]
restart = "on-failure"

[service.daq]
command = ["drivesim-daq", "--config", "$out_abs/daq-sim.toml", "--instance", "$instance",
           "--wait", "30", "--stay", "--clear-faults", "--rt-priority", "70",
           "--trace", "$out_abs/daq-trace.csv", "--quiet"]
requires = ["core"]
after = ["rig-sim"]
restart = "always"
restart_delay_s = 1
start_limit_burst = 10
start_limit_interval_s = 60

[service.bridge]
command = ["drivesim-bridge", "--instance", "$instance", "--wait", "30",
           "--dds-config", "$root/config/dds/loopback.xml"]
requires = ["core"]
restart = "always"
restart_delay_s = 1
start_limit_burst = 10
start_limit_interval_s = 60

[service.recorder]
command = ["drivesim-recorder", "--instance", "$instance", "--out", "$out_abs", "--wait", "30",
           "--scenario", "$scenario_abs", "--config", "$root/config/rig.toml",
           "--participant", "virtual driver", "--notes", "$(basename "$0") run", "--quiet"]
requires = ["core"]
restart = "no"

[service.cab-emu]
command = ["drivesim-cab-emu", "--instance", "$instance", "--link", "$out_abs/cab.pty", "--quiet",
           "$root/config/cab/seed_cab.toml", "$scenario_abs"]
after = ["core"]
restart = "no"

[service.cab]
command = ["drivesim-cab", "--instance", "$instance", "--wait", "30", "--port", "$out_abs/cab.pty",
           "--backend", "termios", "--quiet", "$root/config/cab/seed_cab.toml"]
requires = ["core"]
after = ["cab-emu"]
restart = "always"
restart_delay_s = 1
start_limit_burst = 10
start_limit_interval_s = 60

[service.visual]
command = ["nice", "-n", "10", "$bin_abs/drivesim-visual", "--live", "--instance", "$instance",
           "--wait", "30", "--scenario", "$scenario_abs", "--size", "480x360", "--fps", "10",
           "--duration", "$frames_s", "--out", "$out_abs/visual", "-q"]
requires = ["core"]
restart = "no"

[service.audio]
command = ["drivesim-audio", "--live", "--instance", "$instance", "--wait", "30",
           "--out", "$out_abs/audio.wav", "--quiet"]
requires = ["core"]
restart = "no"

[service.console]
command = ["drivesim-console", "--instance", "$instance", "--listen", "127.0.0.1:0",
           "--runs", "$out_abs/console-runs"]
after = ["core"]
restart = "on-failure"
EOF
}

rig_start() {
  if ! pgrep -x iox-roudi >/dev/null 2>&1; then
    iox-roudi -c "$root/config/iceoryx/roudi.toml" >"$out_abs/roudi.log" 2>&1 &
    rig_roudi_started=$!
    for _ in $(seq 100); do [[ -e /tmp/roudi ]] && break; sleep 0.05; done
  fi
  "$bin/drivesim" launch --log-dir "$out_abs/logs" "$out_abs/launch.toml" >"$out_abs/launch.log" 2>&1 &
  rig_launch_pid=$!
  local _
  for _ in $(seq 300); do
    "$bin/drivesim" status --instance "$instance" >/dev/null 2>&1 && break
    kill -0 "$rig_launch_pid" 2>/dev/null || { echo "$(basename "$0"): drivesim launch ended:" >&2; cat "$out_abs/launch.log" >&2; return 1; }
    sleep 0.1
  done
  "$bin/drivesim" status --instance "$instance" >/dev/null 2>&1 ||
    { echo "$(basename "$0"): the core did not come up:" >&2; cat "$out_abs/launch.log" >&2; return 1; }
  rig_started_ns=$(date +%s%N)
}

# Seconds since the core came up.
rig_elapsed() { awk -v a="$rig_started_ns" -v b="$(date +%s%N)" 'BEGIN { printf "%.1f", (b - a) / 1e9 }'; }

rig_console_port() {
  local _ port
  for _ in $(seq 100); do
    port=$(sed -n 's|.*http://127\.0\.0\.1:\([0-9]*\).*|\1|p' "$out_abs/logs/console.log" 2>/dev/null | head -n1)
    [[ -n "$port" ]] && { echo "$port"; return 0; }
    sleep 0.1
  done
  return 1
}

# POST a console command ({"cmd": "resume"} …) over plain bash TCP: no curl needed.
rig_console_command() {
  local port=$1 body=$2 reply
  exec 3<>"/dev/tcp/127.0.0.1/$port" || return 1
  printf 'POST /api/command HTTP/1.1\r\nHost: 127.0.0.1:%s\r\nContent-Type: application/json\r\nContent-Length: %d\r\nConnection: close\r\n\r\n%s' \
    "$port" "${#body}" "$body" >&3
  reply=$(cat <&3)
  exec 3<&-
  printf '%s\n' "$reply" | tail -n1
}

rig_screenshot() {
  local file=$1 port
  command -v chromium >/dev/null || { rig_log "no chromium: no console screenshot"; return 0; }
  port=$(rig_console_port) || { rig_log "the console did not come up: no screenshot"; return 0; }
  local profile
  profile=$(mktemp -d)
  timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --window-size=1400,1100 --virtual-time-budget=4000 \
    --screenshot="$file" "http://127.0.0.1:$port/" >/dev/null 2>&1 || true
  rm -rf "$profile"
  [[ -s "$file" ]] && rig_log "console screenshot: $file"
}

rig_stop() {
  if [[ -n "$rig_launch_pid" ]] && kill -0 "$rig_launch_pid" 2>/dev/null; then
    kill -TERM "$rig_launch_pid" 2>/dev/null || true
    wait "$rig_launch_pid" 2>/dev/null || true
  fi
  rig_launch_pid=
  if ((rig_roudi_started)); then
    kill -TERM "$rig_roudi_started" 2>/dev/null || true
    wait "$rig_roudi_started" 2>/dev/null || true
    rig_roudi_started=0
  fi
  rm -f "/dev/shm/drivesim.$instance.core" "/dev/shm/drivesim.$instance.daq" \
        "/dev/shm/drivesim.$instance.operator"
}

rig_reports() {
  local title=$1
  [[ -s "$out_abs/recording.mcap" ]] || { echo "$(basename "$0"): no recording.mcap" >&2; return 1; }
  "$bin/drivesim" export "$out_abs" --csv | sed 's/^/  /'
  if [[ -s "$out_abs/latency.hist" ]]; then
    "$bin/drivesim" latency-report "$out_abs/latency.hist" --svg "$out_abs/latency.svg" \
      >"$out_abs/latency-report.txt"
    sed -n '/^# Total/,$p' "$out_abs/latency-report.txt"
  fi
  "$bin/drivesim" plot "$out_abs/telemetry.csv" --out "$out_abs/telemetry.svg" --title "$title" >/dev/null
  # The same scenario offline: stepped time, deterministic, faster than real time, the rig
  # starting parked, so the cueing report covers the whole manoeuvre.
  "$bin/drivesim" offline --config "$root/config/rig.toml" --scenario "$scenario_abs" \
    --out "$out_abs/offline" -q | tee "$out_abs/offline.txt" | sed 's/^/  /'
  "$bin/drivesim" cueing-report "$out_abs/offline" >"$out_abs/offline/cueing.txt"
  "$bin/drivesim" summary "$out_abs/offline" --scenario "$scenario_abs" -q \
    --title "Offline run: $(basename "$scenario_abs" .toml)"
  "$bin/drivesim" summary "$out_abs" --scenario "$scenario_abs" --rig "$root/config/rig.toml" \
    --title "$title" -q
}
