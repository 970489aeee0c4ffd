#!/usr/bin/env bash
# Reruns the commands behind docs/results.md (and the figures of docs/reliability.md and
# docs/performance.md) with the current code, and writes each group's output, stamped with the
# date, the commit and the machine's load, into one directory per run.
#
#   docs/results.sh [--out DIR] [--pictures] [--list] [GROUP...]
#
# Without GROUP it runs the default groups (--list shows every group, what it measures and what it
# needs beyond the workspace). Outputs go to DIR (default <target>/results/<date>), one GROUP.txt
# each, with every command line before its output; models and generated textures go to DIR/work.
# The pictures in docs/ (chips.svg, speed-accuracy.*, mitsuba-*.png) are rewritten only with
# --pictures; otherwise the chart goes into DIR/chart. A group that fails is reported at the end
# and the others still run. Traffic stays on 127.0.0.1.
set -euo pipefail

cd "$(dirname "$0")/.."
ROOT=$(pwd)
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
export CARGO_TARGET_DIR=$TARGET
BIN=$TARGET/release
EX=$TARGET/release/examples
UPLIFT=$BIN/uplift
OUT=""
PICTURES=0
LIST=0
GROUPS_ASKED=()

# name | default (yes/no) | needs | what
GROUP_TABLE="\
munsell|yes|-|Munsell model: fit, size, load, reproduction, continuity, robustness; sigmoid 64³; unconstrained; --field direct
figures|yes|-|design figures: linear vs encoded coordinates, moment coefficients needed
library|yes|-|20,000-swatch library: direct and cached fields, CLI fit, loaded memory, paired speed ratio
chart|yes|-|speed against accuracy (chart example; plot_chips too with --pictures)
scene|yes|-|scene model against the full model (scene_bench)
gamuts|yes|-|base points outside the object-colour solid per gamut
speed|yes|-|criterion query bench, paired fetch_ratio, fetch_probe, C API overhead
textures|yes|~10 GB free disk|texture_bench at 4096²: compressions, 31 bands, --dry-run; 2048² --tiled
job-vs-cli|yes|python3, curl|server/bench/job_vs_cli.sh: the job API against uplift texture
answers|yes|-|fingerprints of the answers (answers example)
textures-large|no|~40 GB free disk, tens of minutes|texture_bench at 8192² and 16384²
load|no|wrk|server/bench/load.sh --duration 8 --soak 20
connections|no|python3, curl, ulimit -n above 8192|server memory around peaks of 4,000 idle connections
jobs-pg|no|DATABASE_URL (PostgreSQL)|jobs_pg_bench: claim latency, throughput, lease, kill rounds
python|no|the package installed (pip install ./python)|python/bench/texture.py
mitsuba|no|the package and mitsuba installed; LLVM ≥ 16|integrations/mitsuba/render_chart.py --width 1024 --spp 256; render_appearance.py --width 384 --spp 1024
fuzz|no|hours|the million-case fuzz run of docs/reliability.md"

while [ $# -gt 0 ]; do
  case "$1" in
    --out) OUT="$2"; shift 2 ;;
    --pictures) PICTURES=1; shift ;;
    --list) LIST=1; shift ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    -*) echo "unknown option $1 (see --help)" >&2; exit 2 ;;
    *) GROUPS_ASKED+=("$1"); shift ;;
  esac
done

if [ "$LIST" = 1 ]; then
  printf '%-15s %-8s %-45s %s\n' group default needs measures
  while IFS='|' read -r name def needs what; do
    printf '%-15s %-8s %-45s %s\n' "$name" "$def" "$needs" "$what"
  done <<< "$GROUP_TABLE"
  exit 0
fi

known() { grep -q "^$1|" <<< "$GROUP_TABLE"; }
if [ ${#GROUPS_ASKED[@]} -eq 0 ]; then
  while IFS='|' read -r name def _ _; do
    [ "$def" = yes ] && GROUPS_ASKED+=("$name")
  done <<< "$GROUP_TABLE"
fi
for g in "${GROUPS_ASKED[@]}"; do
  known "$g" || { echo "unknown group $g (see --list)" >&2; exit 2; }
done

OUT=${OUT:-$TARGET/results/$(date +%F)}
W=$OUT/work
mkdir -p "$OUT" "$W"
# The default model of the examples and bench scripts is fitted once into this cache.
export UPLIFT_CACHE_DIR=${UPLIFT_CACHE_DIR:-$TARGET/bench-cache}

# The stamp at the head of each group's file.
stamp() {
  local commit
  commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
  if ! git diff --quiet HEAD 2>/dev/null; then commit="$commit (with uncommitted changes)"; fi
  echo "# $1: $(date '+%F %T %z'), commit $commit"
  echo "# $(uname -srm), $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
}

# run LOG CMD...: appends the command line and its output (stdout and stderr) to LOG.
run() {
  local log=$1
  shift
  { printf '\n$'; printf ' %q' "$@"; printf '\n'; } >> "$log"
  "$@" >> "$log" 2>&1
}

# timed LOG CMD...: run, then the wall time and peak memory from /usr/bin/time -v.
timed() {
  local log=$1 t
  shift
  t=$(mktemp)
  run "$log" /usr/bin/time -v -o "$t" "$@"
  grep -E 'Elapsed \(wall clock\)|User time|System time|Maximum resident set size' "$t" >> "$log"
  rm -f "$t"
}

# loaded_rss LOG MODEL: VmRSS and VmHWM of `uplift query` once the model is loaded (it then
# waits for input on a pipe that stays open).
loaded_rss() {
  local log=$1 model=$2 fifo=$W/query.fifo pid
  rm -f "$fifo"
  mkfifo "$fifo"
  "$UPLIFT" query --model "$model" < "$fifo" > /dev/null &
  pid=$!
  exec 9> "$fifo"
  sleep 20
  echo "uplift query --model $model, after the load:" >> "$log"
  grep -E '^(VmRSS|VmHWM):' "/proc/$pid/status" >> "$log"
  exec 9>&-
  wait "$pid" || true
  rm -f "$fifo"
}

# model_load LOG MODEL: the server's `model loaded … ms` log line for MODEL.
model_load() {
  local log=$1 model=$2
  # shellcheck source=server/bench/server.sh
  . "$ROOT/server/bench/server.sh"
  start_server "$BIN/uplift-server" "$W/server.time" "$W/server.out" "$W/server.err" --model "$model"
  grep 'model loaded' "$W/server.err" >> "$log" || true
  kill -TERM "$SERVER_PID"
  wait "$TIME_PID" || true
}

build() {
  echo "building (release): uplift, uplift-server, the examples of uplift-eval and uplift-texture"
  cargo build --release --quiet -p uplift-cli -p uplift-server
  cargo build --release --quiet -p uplift-eval --examples
  cargo build --release --quiet -p uplift-texture --example texture_bench --example scene_bench
}

group_munsell() {
  local log=$1
  timed "$log" "$UPLIFT" fit --atlas munsell --out "$W/m.uplift" --report "$W/m.fit.json" --quiet
  run "$log" "$UPLIFT" inspect "$W/m.uplift"
  model_load "$log" "$W/m.uplift"
  run "$log" "$UPLIFT" eval --model "$W/m.uplift" --atlas munsell --lines 500
  run "$log" "$UPLIFT" eval --sigmoid 64 --atlas munsell --lines 500
  timed "$log" "$UPLIFT" fit --out "$W/u.uplift" --quiet
  run "$log" "$UPLIFT" eval --model "$W/u.uplift" --atlas munsell
  timed "$log" "$UPLIFT" fit --atlas munsell --field direct --out "$W/md.uplift" --quiet
  run "$log" "$UPLIFT" inspect "$W/md.uplift"
  run "$log" "$UPLIFT" eval --model "$W/md.uplift" --atlas munsell --lines 500
}

group_figures() {
  run "$1" "$EX/figures"
}

group_library() {
  local log=$1
  timed "$log" "$EX/library" 20000 auto "$W/lib20k.csv"
  timed "$log" "$EX/library" 20000 cached
  timed "$log" "$UPLIFT" fit --constraints "$W/lib20k.csv" --out "$W/lib20k.uplift" --quiet
  run "$log" ls -l "$W/lib20k.uplift"
  loaded_rss "$log" "$W/lib20k.uplift"
  timed "$log" "$UPLIFT" fit --constraints "$W/lib20k.csv" --field cached --out "$W/lib20k-cached.uplift" --quiet
  run "$log" ls -l "$W/lib20k-cached.uplift"
  loaded_rss "$log" "$W/lib20k-cached.uplift"
  run "$log" "$EX/fetch_ratio" 300 library
}

group_chart() {
  local log=$1
  if [ "$PICTURES" = 1 ]; then
    run "$log" "$EX/chart" --out docs
    run "$log" "$EX/plot_chips"
  else
    run "$log" "$EX/chart" --out "$OUT/chart"
  fi
}

group_scene() {
  run "$1" "$EX/scene_bench" "$W/wood.png"
}

group_gamuts() {
  local log=$1 g
  for g in srgb rec2020 acescg aces2065-1; do
    timed "$log" "$UPLIFT" fit --gamut "$g" --out "$W/gamut-$g.uplift" --quiet
    # The report's base figures (base_failures, base_unreachable, base_unreachable_worst).
    "$UPLIFT" inspect "$W/gamut-$g.uplift" | grep -E '"base_(vertices|failures|worst_distance|unreachable|unreachable_worst)"' \
      | sed "s/^/$g: /" >> "$log"
  done
}

group_speed() {
  local log=$1
  run "$log" cargo bench -p uplift-eval --bench query -- --measurement-time 3
  run "$log" cargo bench -p uplift-eval --bench query -- fetch.eval --measurement-time 3 --warm-up-time 1
  run "$log" "$EX/fetch_ratio"
  run "$log" "$EX/fetch_probe"
  run "$log" cargo bench -p uplift-capi --bench overhead -- --measurement-time 2 --warm-up-time 1
}

# texture_input SIZE NOISE: generates the bench's PNG once into W and prints its path.
texture_input() {
  local size=$1 noise=$2 png=$W/tex-$1-$2.png kept
  if [ ! -f "$png" ]; then
    "$EX/texture_bench" --size "$size" --noise "$noise" --no-exr --keep > "$W/gen.out" 2> "$W/gen.err"
    kept=$(sed -n 's/^kept //p' "$W/gen.err")
    mv "$kept/bench.png" "$png"
    rm -rf "$kept"
  fi
  echo "$png"
}

group_textures() {
  local log=$1 tex c
  tex=$(texture_input 4096 2.5)
  for c in zip piz zips none; do
    timed "$log" "$EX/texture_bench" --no-durable --input "$tex" --compression "$c"
  done
  timed "$log" "$EX/texture_bench" --no-durable --input "$tex" --wavelengths 400:700:10
  timed "$log" "$EX/texture_bench" --no-durable --input "$tex" --wavelengths 400:700:10 --compression piz
  timed "$log" "$EX/texture_bench" --no-durable --input "$tex" --dry-run
  # The whole process, model load included, as a user runs it.
  timed "$log" "$UPLIFT" texture "$tex" --out "$W/tex-out" --preview D65,FL11,A
  rm -rf "$W/tex-out"
  tex=$(texture_input 2048 2.5)
  timed "$log" "$EX/texture_bench" --no-durable --input "$tex" --compression piz
  timed "$log" "$EX/texture_bench" --no-durable --input "$tex" --compression piz --tiled
}

group_textures-large() {
  local log=$1 tex
  tex=$(texture_input 8192 2.5)
  timed "$log" "$EX/texture_bench" --no-durable --input "$tex"
  rm -f "$tex"
  tex=$(texture_input 16384 0.5)
  timed "$log" "$EX/texture_bench" --no-durable --input "$tex"
  rm -f "$tex"
}

group_job-vs-cli() {
  run "$1" server/bench/job_vs_cli.sh --no-build
}

group_answers() {
  run "$1" "$EX/answers"
}

group_load() {
  run "$1" server/bench/load.sh --no-build --duration 8 --soak 20
}

group_connections() {
  local log=$1
  # shellcheck source=server/bench/server.sh
  . "$ROOT/server/bench/server.sh"
  start_server "$BIN/uplift-server" "$W/conn.time" "$W/conn.out" "$W/conn.err"
  run "$log" python3 server/bench/conn_memory.py --pid "$SERVER_PID" --port "${ADDR##*:}" \
    --connections 4000 --rounds 5
  kill -TERM "$SERVER_PID"
  wait "$TIME_PID" || true
}

group_jobs-pg() {
  local log=$1
  [ -n "${DATABASE_URL:-}" ] || { echo "DATABASE_URL is not set" >> "$log"; return 1; }
  cargo build --quiet -p uplift-server -p uplift-cli
  run "$log" cargo run --quiet -p uplift-tests --example jobs_pg_bench
}

group_python() {
  python3 -c 'import uplift' 2> /dev/null || { echo "the uplift package is not installed (pip install ./python)" >> "$1"; return 1; }
  run "$1" python3 python/bench/texture.py "$W/m.uplift"
}

group_mitsuba() {
  local docs=$OUT/mitsuba
  [ "$PICTURES" = 1 ] && docs=docs
  python3 -c 'import mitsuba, uplift' 2> /dev/null || { echo "mitsuba or uplift is not installed" >> "$1"; return 1; }
  run "$1" python3 integrations/mitsuba/render_chart.py --width 1024 --spp 256 \
    --out "$OUT/mitsuba" --docs "$docs"
  run "$1" python3 integrations/mitsuba/render_appearance.py --width 384 --spp 1024 --cli "$UPLIFT" \
    --out "$OUT/mitsuba" --docs "$docs"
}

group_fuzz() {
  export PROPTEST_CASES=1000000
  run "$1" cargo test -p uplift-tests --test fuzz_parsers --test fuzz_service --test fuzz_images \
    -- --nocapture
}

build
# The Python bench uses the Munsell model of the munsell group when it ran; fit it otherwise.
case " ${GROUPS_ASKED[*]} " in
  *" python "*) [ -f "$W/m.uplift" ] || "$UPLIFT" fit --atlas munsell --out "$W/m.uplift" --quiet ;;
esac

FAILED=()
for g in "${GROUPS_ASKED[@]}"; do
  log=$OUT/$g.txt
  stamp "$g" > "$log"
  echo "$g → $log"
  set +e
  (set -e; "group_$g" "$log")
  status=$?
  set -e
  if [ "$status" -ne 0 ]; then
    echo "# $g failed (exit $status)" >> "$log"
    FAILED+=("$g")
  fi
done

echo "results in $OUT"
if [ ${#FAILED[@]} -gt 0 ]; then
  echo "failed: ${FAILED[*]} (see their files)" >&2
  exit 1
fi
