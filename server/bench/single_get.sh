#!/usr/bin/env bash
# Paired rounds of the single-colour GET under wrk, for two builds of uplift-server (or one).
#
#   server/bench/single_get.sh [--rounds N] [--duration S] [--connections C] BIN [BIN_B]
#
# Starts each binary once on 127.0.0.1 (ephemeral port; the default Munsell model from
# $UPLIFT_CACHE_DIR or <target>/bench-cache, fitted there on the first start), then runs
# N rounds (default 4); in each round every server gets one wrk run of S seconds (default 8)
# with C connections (default 64) on GET /v1/models/default/uplift?rgb=0.2,0.4,0.6&encoding=srgb,
# the order alternating from round to round. Only one server is loaded at a time. Prints each
# run (req/s, p50, p99, non-2xx) and, per binary, the median req/s and p99 over its runs; with two
# binaries also the median of the per-round ratios B/A. Traffic stays on loopback.
set -euo pipefail

ROUNDS=4
DURATION=8
CONNS=64
while [ $# -gt 0 ]; do
  case "$1" in
    --rounds) ROUNDS="$2"; shift 2 ;;
    --duration) DURATION="$2"; shift 2 ;;
    --connections) CONNS="$2"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    -*) echo "unknown argument $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
[ $# -ge 1 ] && [ $# -le 2 ] || { echo "give one or two server binaries" >&2; exit 2; }
command -v wrk >/dev/null || { echo "wrk is needed (Debian: apt-get install wrk)" >&2; exit 1; }

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
# shellcheck source=server/bench/server.sh
. "$ROOT/server/bench/server.sh"
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
CACHE=${UPLIFT_CACHE_DIR:-$TARGET/bench-cache}
WORK=$(mktemp -d)
PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  rm -rf "$WORK"
}
trap cleanup EXIT

BINS=("$@")
ADDRS=()
for i in "${!BINS[@]}"; do
  [ -x "${BINS[$i]}" ] || { echo "not an executable: ${BINS[$i]}" >&2; exit 1; }
  start_server "${BINS[$i]}" "$WORK/time$i" "$WORK/out$i" "$WORK/err$i" \
    --cache-dir "$CACHE" --max-concurrent 4096
  PIDS+=("$SERVER_PID")
  ADDRS+=("$ADDR")
done

echo "single-colour GET, $(date -u +%Y-%m-%dT%H:%M:%SZ), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "wrk -t2 -c$CONNS -d${DURATION}s, $ROUNDS rounds"
for i in "${!BINS[@]}"; do echo "  [$i] ${BINS[$i]}"; done

# One wrk run against server $1: appends "req/s p99_ms" to $WORK/runs$1.
run() {
  local i=$1
  wrk --latency -t2 -c"$CONNS" -d"${DURATION}s" \
    "http://${ADDRS[$i]}/v1/models/default/uplift?rgb=0.2,0.4,0.6&encoding=srgb" > "$WORK/wrk.txt" 2>&1 || true
  local rps p50 p99 non2xx
  rps=$(awk '/^Requests\/sec:/ {print $2}' "$WORK/wrk.txt")
  p50=$(awk '$1 == "50%" {print $2}' "$WORK/wrk.txt")
  p99=$(awk '$1 == "99%" {print $2}' "$WORK/wrk.txt")
  non2xx=$(awk '/Non-2xx/ {print $NF}' "$WORK/wrk.txt")
  printf '  round %d [%d] %10s req/s  p50 %8s  p99 %8s  non-2xx %s\n' "$r" "$i" "$rps" "$p50" "$p99" "${non2xx:-0}"
  # p99 in ms whatever unit wrk chose.
  local ms
  ms=$(echo "$p99" | awk '/us$/ {printf "%.3f", $0 / 1000; next} /ms$/ {printf "%.3f", $0 + 0; next} /s$/ {printf "%.3f", $0 * 1000}')
  echo "$rps $ms" >> "$WORK/runs$i"
}

for r in $(seq "$ROUNDS"); do
  if [ ${#BINS[@]} -eq 1 ] || [ $((r % 2)) -eq 1 ]; then order="0 1"; else order="1 0"; fi
  for i in $order; do
    [ "$i" -lt ${#BINS[@]} ] && run "$i"
  done
done

median() { sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
for i in "${!BINS[@]}"; do
  printf '[%d] median %s req/s, median p99 %s ms\n' "$i" \
    "$(cut -d' ' -f1 "$WORK/runs$i" | median)" "$(cut -d' ' -f2 "$WORK/runs$i" | median)"
done
if [ ${#BINS[@]} -eq 2 ]; then
  ratio=$(paste -d' ' "$WORK/runs0" "$WORK/runs1" | awk '{printf "%.3f\n", $3 / $1}' | median)
  echo "median per-round ratio [1]/[0]: $ratio"
fi
