#!/bin/bash
# The recordings the recorder's process tests kept, read with @mcap/core (the MCAP project's
# TypeScript reader, installed with `npm ci` from the committed lock file into the build tree).
# Exits 77 (skipped) when npm cannot reach the registry or node is missing.
#   independent_reader_test.sh JS_SOURCE_DIR JS_BUILD_DIR RECORDINGS_DIR
set -u
src=$1 build=$2 rec=$3
command -v node > /dev/null || { echo "SKIP: node is not installed"; exit 77; }
command -v npm > /dev/null || { echo "SKIP: npm is not installed"; exit 77; }
mkdir -p "$build"
cp "$src/package.json" "$src/package-lock.json" "$src/check_recording.mjs" "$build/"
if ! cmp -s "$src/package-lock.json" "$build/node_modules/.package-lock.json.installed" 2> /dev/null \
   || [ ! -d "$build/node_modules/@mcap/core" ]; then
  if ! (cd "$build" && timeout 300 npm ci --no-audit --no-fund --loglevel=error > npm.log 2>&1); then
    if ! (cd "$build" && timeout 30 npm ping > /dev/null 2>&1); then
      echo "SKIP: npm cannot reach the registry, so @mcap/core cannot be installed:"
      tail -5 "$build/npm.log"
      exit 77
    fi
    echo "npm ci failed although the registry answers:"
    cat "$build/npm.log"
    exit 1
  fi
  cp "$src/package-lock.json" "$build/node_modules/.package-lock.json.installed"
fi
echo "@mcap/core $(node -p "require('$build/node_modules/@mcap/core/package.json').version")," \
     "node $(node --version)"
rc=0
for name in live lapped killed; do
  f=$rec/$name.mcap
  if [ ! -f "$f" ]; then
    echo "FAIL: $f missing (the recorder process tests write it; ctest runs them first)"
    rc=1
    continue
  fi
  # shellcheck disable=SC2046
  out=$(cd "$build" && node check_recording.mjs "$f" $(cat "$rec/$name.expect"))
  st=$?
  echo "$name: $out"
  [ $st -eq 0 ] || rc=1
done
exit $rc
