#!/usr/bin/env bash
# Lints every unit in systemd/ with systemd-analyze verify (any output, warning or error, fails:
# with ExecStart pointed at the build's binaries, since verify checks that they exist), and
# checks that the units mirror the thread table (config/threads.toml), carry the hardening and
# the notify/watchdog settings docs/systemd.md describes, and open only the devices they need.
# usage: verify_units.sh SOURCE_DIR [BIN_DIR]   (BIN_DIR default: $DRIVESIM_BIN_DIR)
set -euo pipefail
src=$1
bin=${2:-${DRIVESIM_BIN_DIR:?}}
if ! command -v systemd-analyze >/dev/null; then
  echo "SKIP: systemd-analyze not installed"
  exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# shellcheck source=stage_units.sh
source "$(dirname "$0")/stage_units.sh"
stage_units "$src" "$bin" "$tmp"
fail=0
bad() { echo "FAIL: $*"; fail=1; }

# 1. systemd-analyze verify, every unit and each template's instances; no output at all.
for u in "$tmp"/*.service "$tmp"/*.target; do
  name=$(basename "$u")
  [[ "$name" == *@.service ]] && continue
  if ! out=$(cd "$tmp" && systemd-analyze verify --man=no "./$name" 2>&1); then
    bad "$name: systemd-analyze verify:"; echo "$out"
  elif [[ -n "$out" ]]; then
    bad "$name: systemd-analyze verify warns:"; echo "$out"
  else
    echo "verified $name"
  fi
done

# 2. The thread table: every [thread.NAME] with its priority and cpu.
threads=$src/config/threads.toml
declare -A prio cpu
cur=""
while IFS= read -r line; do
  line=${line%%#*}
  if [[ "$line" =~ ^\[thread\.([A-Za-z0-9_-]+)\] ]]; then cur=${BASH_REMATCH[1]}; continue; fi
  [[ "$line" =~ ^\[ ]] && cur=""
  [[ -z "$cur" ]] && continue
  [[ "$line" =~ ^priority[[:space:]]*=[[:space:]]*([0-9]+) ]] && prio[$cur]=${BASH_REMATCH[1]}
  [[ "$line" =~ ^cpu[[:space:]]*=[[:space:]]*(-?[0-9]+) ]] && cpu[$cur]=${BASH_REMATCH[1]}
done <"$threads"
[[ -n "${prio[core]:-}" ]] || bad "$threads: no [thread.core] priority"
echo "thread table: ${!prio[*]} (core: priority ${prio[core]:-?}, cpu ${cpu[core]:-?})"

key() { sed -n "s/^$2=//p" "$1" | tail -1; }
has_cpu() { local c; for c in $1; do [[ "$c" == "$2" ]] && return 0; done; return 1; }

for unit in "$src"/systemd/*.service; do
  name=$(basename "$unit")
  svc=${name%.service}; svc=${svc%@}; svc=${svc#drivesim-}
  aff=$(key "$unit" CPUAffinity)
  rtprio=$(key "$unit" LimitRTPRIO)
  [[ -n "$aff" ]] || bad "$name: no CPUAffinity="
  # The thread table's own threads: the unit lets the thread have its priority, lock memory,
  # and run on its CPU.
  if [[ -n "${prio[$svc]:-}" ]]; then
    if [[ -z "$rtprio" || "$rtprio" -lt "${prio[$svc]}" ]]; then
      bad "$name: LimitRTPRIO=${rtprio:-unset} below thread.$svc.priority=${prio[$svc]}"
    fi
    [[ "$(key "$unit" LimitMEMLOCK)" == infinity ]] || bad "$name: LimitMEMLOCK=infinity missing (thread.$svc locks memory)"
    if [[ "${cpu[$svc]:--1}" -ge 0 ]] && ! has_cpu "$aff" "${cpu[$svc]}"; then
      bad "$name: CPUAffinity=$aff does not hold thread.$svc.cpu=${cpu[$svc]}"
    fi
  fi
  # Every other unit keeps off the CPUs the thread table gives to real-time threads.
  for t in "${!cpu[@]}"; do
    [[ "$t" == "$svc" || "${cpu[$t]}" -lt 0 ]] && continue
    if has_cpu "$aff" "${cpu[$t]}"; then bad "$name: CPUAffinity=$aff holds thread.$t.cpu=${cpu[$t]}"; fi
  done
  # A unit that runs a program SCHED_FIFO (--rt-priority N, in the unit or a drop-in): the
  # limit allows N, memory can be locked, N stays below the core's, and equals the thread
  # table's when the table has the thread.
  for f in "$unit" "$src/systemd/${name%.service}"*.d/*.conf; do
    [[ -f "$f" ]] || continue
    n=$(sed -n 's/^ExecStart=.*--rt-priority \([0-9]*\).*/\1/p' "$f" | tail -1)
    [[ -z "$n" ]] && continue
    [[ -n "$rtprio" && "$rtprio" -ge "$n" ]] || bad "$(basename "$f"): --rt-priority $n above LimitRTPRIO=${rtprio:-unset}"
    [[ "$(key "$unit" LimitMEMLOCK)" == infinity ]] || bad "$name: --rt-priority needs LimitMEMLOCK=infinity"
    [[ "$n" -lt "${prio[core]:-0}" ]] || bad "$(basename "$f"): --rt-priority $n not below thread.core.priority=${prio[core]:-?}"
    if [[ -n "${prio[$svc]:-}" && "$n" != "${prio[$svc]}" ]]; then
      bad "$(basename "$f"): --rt-priority $n is not thread.$svc.priority=${prio[$svc]}"
    fi
    [[ -z "${prio[$svc]:-}" ]] && echo "note: $name runs --rt-priority $n; the thread table has no [thread.$svc]"
  done

  # 3. Hardening: drivesim's own user, no new privileges, a read-only system, closed devices.
  if [[ "$name" == drivesim-* || "$name" == iox-roudi.service ]]; then
    [[ "$(key "$unit" User)" == drivesim ]] || bad "$name: User=drivesim missing"
    for kv in NoNewPrivileges=yes ProtectSystem=strict ProtectHome=yes PrivateTmp=yes DevicePolicy=closed \
              CapabilityBoundingSet= RestrictNamespaces=yes SystemCallFilter=@system-service; do
      grep -qx "$kv" "$unit" || bad "$name: $kv missing"
    done
  fi
  # Devices: serial for the cab link, the pty for its emulator; CAN needs none (a netdev); the
  # core's cpu_dma_latency, the visual's GPU and the audio's sound card. Nothing else.
  case "$svc" in
    core) allowed="/dev/cpu_dma_latency" ;;
    cab) allowed="char-ttyUSB char-ttyACM char-ttyS char-pts" ;;
    cab-emu) allowed="/dev/ptmx char-pts" ;;
    visual) allowed="char-drm" ;;
    audio) allowed="char-alsa" ;;
    *) allowed="" ;;
  esac
  for f in "$unit" "$src/systemd/${name%.service}"*.d/*.conf; do
    [[ -f "$f" ]] || continue
    while read -r dev _; do
      has_cpu "$allowed" "$dev" || bad "$(basename "$f"): DeviceAllow=$dev is not one $name needs"
    done < <(sed -n 's/^DeviceAllow=//p' "$f")
  done
  if [[ "$svc" == daq ]]; then
    grep -q '^RestrictAddressFamilies=.*AF_CAN' "$unit" || bad "$name: AF_CAN not allowed (the CAN bus)"
    grep -q '^PrivateNetwork=yes' "$unit" && bad "$name: PrivateNetwork=yes hides the host's can0"
  fi
  # 4. The notify/watchdog protocol where the program speaks it.
  if [[ "$svc" == core || "$svc" == daq ]]; then
    [[ "$(key "$unit" Type)" == notify ]] || bad "$name: Type=notify missing"
    [[ -n "$(key "$unit" WatchdogSec)" ]] || bad "$name: WatchdogSec= missing"
    [[ "$(key "$unit" NotifyAccess)" == main ]] || bad "$name: NotifyAccess=main missing"
  fi
  echo "checked $name"
done
# 5. Targets: what a target starts (Wants=) it also stops (PropagatesStopTo=), but RouDi, which
# both targets share; and no template ties its instances to a target (PartOf=).
for t in "$src"/systemd/*.target; do
  name=$(basename "$t")
  wants=$(sed -n 's/^Wants=//p' "$t" | tr ' ' '\n' | grep -v '^iox-roudi.service$' | sort)
  stops=$(sed -n 's/^PropagatesStopTo=//p' "$t" | tr ' ' '\n' | sort)
  [[ -n "$wants" ]] || bad "$name: wants nothing"
  if [[ "$wants" != "$stops" ]]; then
    bad "$name: PropagatesStopTo= differs from Wants=: $(diff <(echo "$wants") <(echo "$stops") | grep '^[<>]' | tr '\n' ' ')"
  fi
  echo "checked $name"
done
for unit in "$src"/systemd/*@.service; do
  grep -q '^PartOf=' "$unit" && bad "$(basename "$unit"): PartOf= ties every instance to a target"
done
exit $fail
