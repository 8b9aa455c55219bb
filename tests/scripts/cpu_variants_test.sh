#!/usr/bin/env bash
# A run on a CPU without AVX2 gives the same results as one with it, to rounding: `drivesim
# offline` on ISO 3888-1 (the whole pipeline with motion, every tick a CSV row) for each full
# vehicle model, once as the CPU chooses (the AVX2 variants, rt/cpu_features.hpp) and once with
# DRIVESIM_NO_AVX2=1 (the baseline x86-64 ones). The vehicle and actuator steps' variants give
# the same bits (their unit tests); the tyre's 4-lane libmvec calls may differ from the 2-lane
# ones in the last bit (docs/vehicle/tire.md), so every column must agree within 1e-6 of its
# largest magnitude (measured: within 5e-9). Skips (77) on a CPU without AVX2.
#   usage: cpu_variants_test.sh DRIVESIM_BINARY SOURCE_DIR
set -euo pipefail
bin=$1
src=$2
if ! grep -qw avx2 /proc/cpuinfo; then
  echo "cpu_variants_test: this CPU has no AVX2, so only the baseline variants run: nothing to compare"
  exit 77
fi
out=$(mktemp -d /tmp/drivesim-cpu-variants-XXXXXX)
trap 'rm -rf "$out"' EXIT
scenario=$src/config/scenarios/iso3888-1-double-lane-change.toml
status=0
for vehicle in acura_tsx_lumped16 acura_tsx_multibody14; do
  for v in avx2 sse2; do
    off=0
    [[ $v == sse2 ]] && off=1
    DRIVESIM_NO_AVX2=$off "$bin" offline --scenario "$scenario" \
      --vehicle "$src/config/vehicles/$vehicle.toml" --out "$out/$vehicle.$v" -q >/dev/null
  done
  a=$out/$vehicle.avx2/telemetry.csv
  b=$out/$vehicle.sse2/telemetry.csv
  if ! awk -F, -v name="$vehicle" '
      FNR == NR { row[FNR] = $0; next }          # the first file, kept by line
      FNR == 1 { n = split($0, head, ","); next } # the header
      {
        split(row[FNR], x, ",")
        for (i = 1; i <= n; ++i) {
          d = x[i] - $i; if (d < 0) d = -d
          m = x[i] < 0 ? -x[i] : x[i]
          if (m > big[i]) big[i] = m
          if (d > worst[i]) worst[i] = d
        }
        ++rows
      }
      END {
        if (rows < 1000) { printf "%s: only %d rows\n", name, rows; exit 1 }
        bad = 0; top = 0
        for (i = 1; i <= n; ++i) {
          r = big[i] > 0 ? worst[i] / big[i] : worst[i]
          if (r > top) { top = r; col = head[i] }
          if (worst[i] > 1e-6 * big[i] + 1e-12) {
            printf "%s: column %s differs by %g (largest magnitude %g)\n", name, head[i], worst[i], big[i]
            bad = 1
          }
        }
        printf "%s: %d rows, AVX2 and baseline variants agree; largest difference %.3g of its column (%s)\n", name, rows, top, col
        exit bad
      }' "$a" "$b"; then
    status=1
  fi
done
exit $status
