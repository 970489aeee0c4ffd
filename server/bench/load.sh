#!/usr/bin/env bash
# Load test of uplift-server on loopback with wrk, bounded in time.
#
#   server/bench/load.sh [--duration S] [--soak S] [--model FILE] [--no-build] [--out FILE]
#
# Builds the release server (unless --no-build), starts it on 127.0.0.1 (ephemeral port) under
# /usr/bin/time -v, waits until /readyz says ready (the default model is fitted once into
# $UPLIFT_CACHE_DIR or <target>/bench-cache and reused), then runs, each for --duration seconds
# (default 10):
#   1. single-colour GET          /v1/models/default/uplift?rgb=…   (64 connections)
#   2. JSON batch POST            1,000 colours → JSON               (8 connections)
#   3. binary batch POST          10,000 texture-like colours → f32   (4 connections)
#   4. binary batch POST          10,000 uniformly random colours     (4 connections; worst case)
# and a soak of --soak seconds (default 60; 0 skips it) running single-colour GETs and binary
# batches together while sampling the server's resident memory from /proc every 5 s.
# Prints requests/s, latency percentiles, spectra/s, non-2xx counts, RSS samples and peak RSS.
# Traffic goes only to 127.0.0.1; every wrk run stops by itself.
set -euo pipefail

DURATION=10
SOAK=60
MODEL=""
BUILD=1
OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) DURATION="$2"; shift 2 ;;
    --soak) SOAK="$2"; shift 2 ;;
    --model) MODEL="$2"; shift 2 ;;
    --no-build) BUILD=0; shift ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
# shellcheck source=server/bench/server.sh
. "$ROOT/server/bench/server.sh"
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
BIN="$TARGET/release/uplift-server"
CACHE=${UPLIFT_CACHE_DIR:-$TARGET/bench-cache}

if [ "$BUILD" = 1 ]; then
  (cd "$ROOT" && CARGO_TARGET_DIR="$TARGET" cargo build --release -p uplift-server --quiet)
fi
[ -x "$BIN" ] || { echo "no $BIN; build with cargo build --release -p uplift-server" >&2; exit 1; }
if ! command -v wrk >/dev/null; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get install -y wrk >/dev/null 2>&1 || { apt-get update >/dev/null && apt-get install -y wrk >/dev/null; }
  fi
  command -v wrk >/dev/null || { echo "wrk is needed (Debian: apt-get install wrk)" >&2; exit 1; }
fi

WORK=$(mktemp -d)
SERVER_PID=""
TIME_PID=""
cleanup() {
  if [ -n "$SERVER_PID" ] && kill -0 "$SERVER_PID" 2>/dev/null; then kill -TERM "$SERVER_PID" 2>/dev/null || true; fi
  rm -rf "$WORK"
}
trap cleanup EXIT

report() { echo "$*" | tee -a "$WORK/report.txt"; }

# --- Bodies (deterministic, generated with awk) ---------------------------------------------
awk 'BEGIN { srand(1); printf "{\"encoding\":\"srgb\",\"rgb\":["
  for (i = 0; i < 1000; i++) printf "%s[%.4f,%.4f,%.4f]", (i ? "," : ""), rand(), rand(), rand()
  printf "]}" }' > "$WORK/json1k.json"
awk 'BEGIN { srand(2); printf "{\"encoding\":\"srgb\",\"rgb\":["
  n = 0
  for (y = 0; y < 100; y++) for (x = 0; x < 100; x++) {
    r = 0.5 + 0.4 * sin(x / 17.0) * cos(y / 23.0) + (rand() - 0.5) * 0.02
    g = 0.4 + 0.3 * sin((x + y) / 31.0) + (rand() - 0.5) * 0.02
    b = 0.3 + 0.25 * cos(x / 13.0 - y / 29.0) + (rand() - 0.5) * 0.02
    r = r < 0 ? 0 : (r > 1 ? 1 : r); g = g < 0 ? 0 : (g > 1 ? 1 : g); b = b < 0 ? 0 : (b > 1 ? 1 : b)
    printf "%s[%.4f,%.4f,%.4f]", (n++ ? "," : ""), r, g, b
  }
  printf "]}" }' > "$WORK/texture10k.json"
awk 'BEGIN { srand(3); printf "{\"encoding\":\"srgb\",\"rgb\":["
  for (i = 0; i < 10000; i++) printf "%s[%.4f,%.4f,%.4f]", (i ? "," : ""), rand(), rand(), rand()
  printf "]}" }' > "$WORK/random10k.json"
cat > "$WORK/post.lua" <<'EOF'
local f = assert(io.open(os.getenv("BODY"), "rb"))
wrk.method = "POST"
wrk.body = f:read("*a")
f:close()
wrk.headers["Content-Type"] = "application/json"
wrk.headers["Accept"] = os.getenv("ACCEPT") or "application/json"
EOF

# --- Server ----------------------------------------------------------------------------------
ARGS=(--cache-dir "$CACHE" --max-concurrent 4096)
[ -n "$MODEL" ] && ARGS+=(--model "$MODEL")
start_server "$BIN" "$WORK/time.txt" "$WORK/stdout" "$WORK/stderr" "${ARGS[@]}"
BASE="http://$ADDR"
MODEL_ID=$(curl -s "$BASE/readyz" | sed 's/.*"models":\["\([^"]*\)".*/\1/')
INFO=$(curl -s "$BASE/v1/models/$MODEL_ID" | head -c 400 | sed 's/,"depth_histogram.*//')

rss_kb() { awk '/^VmRSS/ {print $2}' "/proc/$SERVER_PID/status" 2>/dev/null || echo 0; }

report "uplift-server load test, $(date -u +%Y-%m-%dT%H:%M:%SZ), $(nproc) cores, $DURATION s per scenario"
report "model: $INFO"
report "server RSS when ready: $(( $(rss_kb) / 1024 )) MiB"
report ""

# Runs wrk and prints one summary line; $1 title, $2 colours per request, rest: wrk arguments.
scenario() {
  local title="$1" colours="$2"; shift 2
  wrk --latency "$@" > "$WORK/wrk.txt" 2>&1 || true
  local rps p50 p90 p99 non2xx errors
  rps=$(awk '/^Requests\/sec:/ {print $2}' "$WORK/wrk.txt")
  p50=$(awk '$1 == "50%" {print $2}' "$WORK/wrk.txt")
  p90=$(awk '$1 == "90%" {print $2}' "$WORK/wrk.txt")
  p99=$(awk '$1 == "99%" {print $2}' "$WORK/wrk.txt")
  non2xx=$(awk '/Non-2xx/ {print $NF}' "$WORK/wrk.txt")
  errors=$(awk '/Socket errors/ {print $0}' "$WORK/wrk.txt")
  local spectra
  spectra=$(awk -v r="$rps" -v c="$colours" 'BEGIN { printf "%.0f", r * c }')
  report "$(printf '%-44s %10s req/s  p50 %8s  p90 %8s  p99 %8s  %12s spectra/s  non-2xx %s %s' \
    "$title" "$rps" "$p50" "$p90" "$p99" "$spectra" "${non2xx:-0}" "$errors")"
}

D="${DURATION}s"
scenario "single colour GET (64 conns)" 1 -t2 -c64 -d"$D" "$BASE/v1/models/$MODEL_ID/uplift?rgb=0.2,0.4,0.6&encoding=srgb"
BODY="$WORK/json1k.json" ACCEPT=application/json \
  scenario "JSON batch, 1000 colours (8 conns)" 1000 -t2 -c8 -d"$D" -s "$WORK/post.lua" "$BASE/v1/models/$MODEL_ID/uplift"
BODY="$WORK/texture10k.json" ACCEPT=application/octet-stream \
  scenario "binary batch, 10k texture colours (4 conns)" 10000 -t2 -c4 -d"$D" -s "$WORK/post.lua" "$BASE/v1/models/$MODEL_ID/uplift"
BODY="$WORK/random10k.json" ACCEPT=application/octet-stream \
  scenario "binary batch, 10k random colours (4 conns)" 10000 -t2 -c4 -d"$D" -s "$WORK/post.lua" "$BASE/v1/models/$MODEL_ID/uplift"

if [ "$SOAK" -gt 0 ]; then
  report ""
  report "soak: ${SOAK} s of single-colour GETs (32 conns) with binary batches (2 conns); RSS every 5 s:"
  wrk -t1 -c32 -d"${SOAK}s" "$BASE/v1/models/$MODEL_ID/uplift?rgb=0.7,0.1,0.3" > "$WORK/soak1.txt" 2>&1 &
  W1=$!
  BODY="$WORK/texture10k.json" ACCEPT=application/octet-stream \
    wrk -t1 -c2 -d"${SOAK}s" -s "$WORK/post.lua" "$BASE/v1/models/$MODEL_ID/uplift" > "$WORK/soak2.txt" 2>&1 &
  W2=$!
  SAMPLES=""
  HEALTH=""
  for _ in $(seq $(( SOAK / 5 ))); do
    sleep 5
    SAMPLES="$SAMPLES $(( $(rss_kb) / 1024 ))"
    HEALTH="$HEALTH $(curl -s -o /dev/null -w '%{time_total}' "$BASE/healthz")"
  done
  wait "$W1" "$W2" || true
  report "  RSS MiB:$SAMPLES"
  report "  $(echo "$SAMPLES" | awk '{ min = $1; max = $1; for (i = 2; i <= NF; i++) { if ($i < min) min = $i; if ($i > max) max = $i } printf "min %d, max %d, first %d, last %d MiB", min, max, $1, $NF }')"
  report "  /healthz under load, slowest of $(( SOAK / 5 )): $(echo "$HEALTH" | awk '{ m = 0; for (i = 1; i <= NF; i++) if ($i > m) m = $i; printf "%.1f ms", m * 1000 }')"
  report "  GETs: $(awk '/^Requests\/sec:/ {print $2}' "$WORK/soak1.txt") req/s; binary batches: $(awk '/^Requests\/sec:/ {print $2}' "$WORK/soak2.txt") req/s; non-2xx: $(cat "$WORK/soak1.txt" "$WORK/soak2.txt" | awk '/Non-2xx/ {s += $NF} END {print s + 0}')"
fi

# A graceful stop; /usr/bin/time reports the peak RSS.
kill -TERM "$SERVER_PID"
wait "$TIME_PID" || true
SERVER_PID=""
report ""
report "peak RSS (/usr/bin/time -v): $(awk -F': ' '/Maximum resident set size/ {printf "%.0f MiB", $2 / 1024}' "$WORK/time.txt")"
report "server exit status: $(awk -F': ' '/Exit status/ {print $2}' "$WORK/time.txt")"
[ -n "$OUT" ] && cp "$WORK/report.txt" "$OUT"
exit 0
