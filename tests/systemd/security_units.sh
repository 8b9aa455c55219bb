#!/usr/bin/env bash
# Reports `systemd-analyze security --offline=true` for every service unit (figures for
# docs/systemd.md) and fails if one's overall exposure exceeds LIMIT (default 2.0: "OK"; the
# hardening docs/systemd.md lists keeps each between 1 and 2).
# usage: security_units.sh SOURCE_DIR BIN_DIR [LIMIT]
set -euo pipefail
src=$1
bin=$2
limit=${3:-2.0}
if ! command -v systemd-analyze >/dev/null; then
  echo "SKIP: systemd-analyze not installed"
  exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# shellcheck source=stage_units.sh
source "$(dirname "$0")/stage_units.sh"
stage_units "$src" "$bin" "$tmp" >/dev/null
fail=0
printf '%-34s %s\n' unit exposure
for u in "$tmp"/*.service; do
  name=$(basename "$u")
  [[ "$name" == *@.service || "$name" == *@sim.service ]] && continue
  if ! out=$(cd "$tmp" && systemd-analyze security --offline=true --no-pager "./$name" 2>&1); then
    echo "FAIL: $name: systemd-analyze security:"; echo "$out"; fail=1; continue
  fi
  level=$(sed -n 's/.*Overall exposure level for .*: \([0-9.]*\) .*/\1/p' <<<"$out")
  verdict=$(sed -n 's/.*Overall exposure level for .*: [0-9.]* \([A-Z]*\).*/\1/p' <<<"$out")
  printf '%-34s %s %s\n' "${name/@test/@}" "$level" "$verdict"
  if [[ -z "$level" ]]; then echo "FAIL: $name: no exposure level in the output"; fail=1
  elif awk -v a="$level" -v b="$limit" 'BEGIN{exit !(a>b)}'; then
    echo "FAIL: $name: exposure $level above $limit:"; grep '✗' <<<"$out" | head -20; fail=1
  fi
done
exit $fail
