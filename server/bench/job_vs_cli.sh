#!/usr/bin/env bash
# The texture job API against the local CLI on the same texture, in one run (loopback only).
#
#   server/bench/job_vs_cli.sh [--size N] [--noise A] [--no-build]
#
# Builds the release `uplift`, `uplift-server` and the `texture_bench` example (unless
# --no-build), generates a N² 8-bit PNG (default 4096², --noise 2.5: photographic noise) with
# `texture_bench --keep`, then times, each under /usr/bin/time -v:
#   1. local:  uplift texture IN --out DIR --preview D65,FL11,A
#   2. remote: uplift remote texture submit IN --outputs exr,previews --previews D65,FL11,A
#              --wait --out DIR, against `uplift-server --jobs` on 127.0.0.1 (ephemeral port;
#              upload, queue, run, download)
# and prints both wall times, the server's peak RSS, the ratio remote / local, and whether the
# two spectral EXRs are byte-identical. The default model is fitted once into
# $UPLIFT_CACHE_DIR or <target>/bench-cache and reused by both.
set -euo pipefail

SIZE=4096
NOISE=2.5
BUILD=1
while [ $# -gt 0 ]; do
  case "$1" in
    --size) SIZE="$2"; shift 2 ;;
    --noise) NOISE="$2"; shift 2 ;;
    --no-build) BUILD=0; shift ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
# shellcheck source=server/bench/server.sh
. "$ROOT/server/bench/server.sh"
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
export UPLIFT_CACHE_DIR=${UPLIFT_CACHE_DIR:-$TARGET/bench-cache}
if [ "$BUILD" = 1 ]; then
  # Two builds: with `--example`, cargo builds only that example of the packages named.
  (cd "$ROOT" && CARGO_TARGET_DIR="$TARGET" cargo build --release --quiet -p uplift-cli -p uplift-server &&
    CARGO_TARGET_DIR="$TARGET" cargo build --release --quiet -p uplift-texture --example texture_bench)
fi
CLI="$TARGET/release/uplift"
SERVER="$TARGET/release/uplift-server"
GEN="$TARGET/release/examples/texture_bench"
for b in "$CLI" "$SERVER" "$GEN"; do [ -x "$b" ] || { echo "no $b" >&2; exit 1; }; done

WORK=$(mktemp -d)
SERVER_PID=""
cleanup() {
  if [ -n "$SERVER_PID" ] && kill -0 "$SERVER_PID" 2>/dev/null; then kill -TERM "$SERVER_PID" 2>/dev/null || true; fi
  [ -n "${KEPT:-}" ] && rm -rf "$KEPT"
  rm -rf "$WORK"
}
trap cleanup EXIT

# The input (texture_bench also fits or loads the cached default model).
"$GEN" --size "$SIZE" --noise "$NOISE" --no-exr --keep > "$WORK/gen.txt" 2> "$WORK/gen.err"
KEPT=$(sed -n 's/^kept //p' "$WORK/gen.err")
IN="$KEPT/bench.png"
[ -f "$IN" ] || { echo "no generated input:"; cat "$WORK/gen.err"; exit 1; }
grep '^input' "$WORK/gen.err" || true
wall() { sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$1" | awk -F: '{ s = 0; for (i = 1; i <= NF; i++) s = s * 60 + $i; print s }'; }
rss() { sed -n 's/.*Maximum resident set size (kbytes): //p' "$1" | awk '{ printf "%.0f", $1 / 1024 }'; }

# 1. Local.
/usr/bin/time -v -o "$WORK/local.time" "$CLI" texture "$IN" --out "$WORK/local" --preview D65,FL11,A \
  > "$WORK/local.out" 2> "$WORK/local.err" || { cat "$WORK/local.err"; exit 1; }
echo "local  uplift texture: $(wall "$WORK/local.time") s wall, peak RSS $(rss "$WORK/local.time") MB"

# 2. Through the job API.
start_server "$SERVER" "$WORK/server.time" "$WORK/server.out" "$WORK/server.err" \
  --jobs --data-dir "$WORK/data" --max-upload-bytes 2147483648
# Its stderr lines ("job … queued", "wrote …") are stamped with the seconds since the start.
stamp() { python3 -u -c 'import sys, time
t = time.monotonic()
for line in sys.stdin: print(f"{time.monotonic() - t:6.2f} s  {line}", end="", flush=True)'; }
/usr/bin/time -v -o "$WORK/remote.time" "$CLI" remote --url "http://$ADDR" --quiet texture submit "$IN" \
  --outputs exr,previews --previews D65,FL11,A --wait --out "$WORK/remote" \
  > "$WORK/remote.out" 2> >(stamp > "$WORK/remote.err") || { sleep 0.2; cat "$WORK/remote.err"; tail -20 "$WORK/server.err"; exit 1; }
kill -TERM "$SERVER_PID"
wait "$TIME_PID" 2>/dev/null || true
SERVER_PID=""
sed 's/^/  client: /' "$WORK/remote.err"
echo "remote job (upload, run, download): $(wall "$WORK/remote.time") s wall, server peak RSS $(rss "$WORK/server.time") MB"
python3 - "$WORK/remote.out" "$(wall "$WORK/remote.time")" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
t, total = s["timings"], float(sys.argv[2])
run = (t["finished_ms"] - t["started_ms"]) / 1000
print(f"  job: queued {(t['started_ms'] - t['created_ms']) / 1000:.2f} s, ran {run:.2f} s "
      f"({', '.join(f'{k} {v:.2f}' for k, v in t['stages'].items() if isinstance(v, (int, float)))}); "
      f"upload + download + polling {total - (t['finished_ms'] - t['created_ms']) / 1000:.2f} s")
PY
cat "$WORK/local.out" "$WORK/local.err" | tail -n 3 | sed 's/^/  local: /'
awk -v a="$(wall "$WORK/remote.time")" -v b="$(wall "$WORK/local.time")" 'BEGIN { printf "ratio remote / local: %.2f\n", a / b }'
if cmp -s "$WORK/local/bench.spectral.exr" "$WORK/remote/bench.spectral.exr"; then
  echo "spectral EXRs byte-identical"
else
  echo "spectral EXRs differ"
fi
