#!/usr/bin/env bash
# Copies the page's one npm dependency, uPlot (the plots), from the locked package into the
# assets the server embeds (server/assets/vendor/). `web/vendor.sh --check` copies nothing and
# fails unless the committed files are byte-identical to what `npm ci` installs from
# web/package-lock.json (CI runs it in the browser stage), so the embedded copy is provably the
# locked package's.
set -euo pipefail
cd "$(dirname "$0")"
files=(dist/uPlot.esm.js dist/uPlot.min.css LICENSE)
npm ci --ignore-scripts --no-audit --no-fund --loglevel=error > /dev/null
status=0
for f in "${files[@]}"; do
  from="node_modules/uplot/$f" to="../server/assets/vendor/$(basename "$f")"
  if [ "${1:-}" = "--check" ]; then
    cmp -s "$from" "$to" || { echo "$to differs from $from of the locked uplot package" >&2; status=1; }
  else
    cp "$from" "$to"
  fi
done
exit "$status"
