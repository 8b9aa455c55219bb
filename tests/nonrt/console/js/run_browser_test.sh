#!/usr/bin/env bash
# The console's browser test: Debian's Chromium driven by playwright-core (npm ci'd into the build
# tree, DIR). Exits 77 (skipped) with the reason when node, playwright-core or Chromium is missing.
#   usage: run_browser_test.sh DIR   (env: DRIVESIM_BIN_DIR, DRIVESIM_SCREENSHOT_DIR)
set -euo pipefail
dir=$1
command -v node >/dev/null || { echo "SKIP: node is not installed"; exit 77; }
[[ -f "$dir/node_modules/playwright-core/package.json" ]] ||
  { echo "SKIP: playwright-core is not in $dir/node_modules (npm ci could not reach the registry at build time)"; exit 77; }
if [[ ! -x /usr/bin/chromium ]]; then
  if [[ $(id -u) -eq 0 ]]; then
    echo "installing Debian's chromium (apt-get)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null 2>&1 ||
      { apt-get update -qq >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null 2>&1; } ||
      { echo "SKIP: /usr/bin/chromium is missing and apt-get could not install it"; exit 77; }
  else
    echo "SKIP: /usr/bin/chromium is missing (apt-get install chromium, as root)"; exit 77
  fi
fi
exec node "$dir/browser_test.mjs"
