#!/usr/bin/env bash
# Runs deploy/k8s/batch/uplift-shard.sh (the Indexed Job's wrapper) under /bin/sh against a
# stand-in `uplift` that records every call, and checks the sharding: every listed texture is
# processed exactly once over all shards, outputs mirror the input tree, reruns skip finished
# work, a transient failure is retried alone, bad input exits 2, a malformed list exits 2.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
script="$here/../k8s/batch/uplift-shard.sh"
shell=${SHARD_SHELL:-/bin/sh}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

fail() { echo "test-shard: FAIL: $*" >&2; exit 1; }

# The stand-in: `uplift texture IN... --out DIR [--model M]`; one line per call in $FAKE_LOG
# (inputs separated by |), an output file per input, exit 2 on an input called bad.png, exit 1
# once per input that has a $FAKE_FLAKY/<basename> file.
mkdir -p "$work/bin"
cat > "$work/bin/uplift" <<'EOF'
#!/usr/bin/env bash
set -euo pipefail
[ "${1:-}" = texture ] || { echo "fake uplift: expected 'texture', got '${1:-}'" >&2; exit 64; }
shift
ins=() out= model=
while [ $# -gt 0 ]; do
  case $1 in
    --out) out=$2; shift 2 ;;
    --model) model=$2; shift 2 ;;
    --*) echo "fake uplift: unknown option $1" >&2; exit 64 ;;
    *) ins+=("$1"); shift ;;
  esac
done
[ -n "$out" ] && [ -d "$out" ] || { echo "fake uplift: --out missing or not a directory" >&2; exit 64; }
[ ${#ins[@]} -gt 0 ] || { echo "fake uplift: no inputs" >&2; exit 64; }
line="out=$out model=$model in="
for f in "${ins[@]}"; do
  [ -f "$f" ] || { echo "fake uplift: no such input $f" >&2; exit 2; }
  line+="$f|"
done
for f in "${ins[@]}"; do
  b=$(basename "$f")
  if [ "$b" = bad.png ]; then echo "fake uplift: $f: unsupported" >&2; exit 2; fi
  if [ -n "${FAKE_FLAKY:-}" ] && [ -e "$FAKE_FLAKY/$b" ]; then rm -f "$FAKE_FLAKY/$b"; echo "fake uplift: transient failure" >&2; exit 1; fi
done
for f in "${ins[@]}"; do : > "$out/$(basename "$f").exr"; done
printf '%s\n' "$line" >> "$FAKE_LOG"
EOF
chmod +x "$work/bin/uplift"

in="$work/in"
files=(top.png a/x.png a/y.png a/w.png a/v.png b/x.png "c d/e f.png" a/deep/z.exr b/u.tif b/t.jpg)
for f in "${files[@]}"; do mkdir -p "$in/$(dirname "$f")"; : > "$in/$f"; done
: > "$work/model.uplift"
{
  echo "# textures for the test batch"
  echo
  for f in "${files[@]}"; do echo "./$f"; done
  echo "   "
} > "$work/list.txt"

# run_shard OUT INDEX SHARDS [LIST]: runs one shard, prints its exit status.
run_shard() {
  local code=0
  env -i PATH="$work/bin:/usr/bin:/bin" HOME="$work" TMPDIR="$work" FAKE_LOG="${LOG:-$work/log}" \
    FAKE_FLAKY="${FAKE_FLAKY:-}" JOB_COMPLETION_INDEX="$2" SHARDS="$3" TEXTURE_LIST="${4:-$work/list.txt}" \
    INPUT_ROOT="$in" OUTPUT_ROOT="$1" TEXTURE_MODEL="$work/model.uplift" TEXTURES_PER_CALL=2 \
    "$shell" "$script" 2>> "$work/stderr" || code=$?
  echo "$code"
}

# 1. Three shards: each exits 0; together they process every texture exactly once.
: > "$work/log"
for i in 0 1 2; do
  code=$(run_shard "$work/out1" "$i" 3)
  [ "$code" = 0 ] || fail "shard $i of 3 exited $code: $(tail -n 5 "$work/stderr")"
done
tr '|' '\n' < <(sed 's/.* in=//' "$work/log") | sed '/^$/d' | sed "s|^$in/||" | LC_ALL=C sort > "$work/seen"
printf '%s\n' "${files[@]}" | LC_ALL=C sort > "$work/want"
diff -u "$work/want" "$work/seen" > "$work/diff" || fail "textures processed differ from the list: $(cat "$work/diff")"
# check_calls LOG OUT: at most 2 textures per call (TEXTURES_PER_CALL), all from one directory,
# written to that directory's mirror under OUT, always with the model; an output per texture.
check_calls() {
  local line out model ins n f rel dir
  while IFS= read -r line; do
    out=${line%% model=*}; out=${out#out=}
    model=${line#* model=}; model=${model%% in=*}
    [ "$model" = "$work/model.uplift" ] || fail "call without the model: $line"
    ins=${line#* in=}
    n=$(tr -cd '|' <<< "$ins" | wc -c)
    [ "$n" -le 2 ] || fail "call with $n textures (TEXTURES_PER_CALL=2): $line"
    IFS='|' read -r -a arr <<< "$ins"
    for f in "${arr[@]}"; do
      [ -n "$f" ] || continue
      rel=${f#"$in/"}; dir=$(dirname "$rel")
      [ "$(cd "$out" && pwd)" = "$(mkdir -p "$2/$dir" && cd "$2/$dir" && pwd)" ] \
        || fail "$rel written to $out, not the mirror of its directory"
    done
  done < "$1"
  for f in "${files[@]}"; do
    [ -f "$2/$(dirname "$f")/$(basename "$f").exr" ] || fail "no output for $f under $2"
  done
}
check_calls "$work/log" "$work/out1"
calls=$(wc -l < "$work/log")

# 1b. One shard: runs split by directory and by TEXTURES_PER_CALL (top 1, a 4 → 2, a/deep 1,
#     b 3 → 2, "c d" 1: 7 calls).
: > "$work/log1"
code=$(LOG="$work/log1" run_shard "$work/out1b" 0 1)
[ "$code" = 0 ] || fail "the single shard exited $code"
[ "$(wc -l < "$work/log1")" = 7 ] || fail "the single shard made $(wc -l < "$work/log1") calls, not 7"
check_calls "$work/log1" "$work/out1b"

# 2. A finished shard run again does nothing.
code=$(run_shard "$work/out1" 1 3)
[ "$code" = 0 ] || fail "rerun of a finished shard exited $code"
[ "$(wc -l < "$work/log")" = "$calls" ] || fail "rerun of a finished shard called uplift again"

# 3. A transient failure (exit 1) fails the shard with 1 after trying every run; the retry runs
#    only the failed run.
mkdir -p "$work/flaky"
: > "$work/flaky/y.png"
: > "$work/log"
code=$(FAKE_FLAKY="$work/flaky" run_shard "$work/out3" 0 1)
[ "$code" = 1 ] || fail "a transient failure gave exit $code, not 1"
first=$(wc -l < "$work/log")
[ "$first" -ge 1 ] || fail "the other runs did not go on after a failed one"
code=$(FAKE_FLAKY="$work/flaky" run_shard "$work/out3" 0 1)
[ "$code" = 0 ] || fail "the retry after a transient failure exited $code"
[ "$(wc -l < "$work/log")" = $((first + 1)) ] || fail "the retry ran more than the failed run"
[ -e "$work/out3/.uplift-shards/1-0/done" ] || fail "no done marker after the retry"

# 4. Bad input (exit 2 from uplift) gives exit 2; the other shards are unaffected.
cp "$work/list.txt" "$work/list-bad.txt"
: > "$in/b/bad.png"
echo "b/bad.png" >> "$work/list-bad.txt"
codes=""
for i in 0 1; do codes+="$(run_shard "$work/out4" "$i" 2 "$work/list-bad.txt") "; done
case "$codes" in
  "0 2 " | "2 0 ") ;;
  *) fail "with one bad texture, shards exited '$codes', expected one 2 and one 0" ;;
esac

# 4b. Bad input and a transient failure in one shard: exit 1, so that the index is retried.
: > "$work/flaky/x.png"
code=$(FAKE_FLAKY="$work/flaky" run_shard "$work/out4b" 0 1 "$work/list-bad.txt")
[ "$code" = 1 ] || fail "bad input plus a transient failure gave exit $code, not 1"

# 5. Malformed lists and environments: exit 2 without calling uplift.
: > "$work/log"
printf 'a/x.png\n../../etc/passwd\n' > "$work/list-up.txt"
[ "$(run_shard "$work/out5" 0 1 "$work/list-up.txt")" = 2 ] || fail "a '..' entry was not rejected with 2"
printf '/etc/passwd\n' > "$work/list-abs.txt"
[ "$(run_shard "$work/out5" 0 1 "$work/list-abs.txt")" = 2 ] || fail "an absolute entry was not rejected with 2"
[ "$(run_shard "$work/out5" 3 3)" = 2 ] || fail "JOB_COMPLETION_INDEX = SHARDS was not rejected with 2"
[ "$(run_shard "$work/out5" 0 x)" = 2 ] || fail "a non-numeric SHARDS was not rejected with 2"
[ "$(run_shard "$work/out5" 0 1 "$work/missing.txt")" = 2 ] || fail "a missing list was not rejected with 2"
[ ! -s "$work/log" ] || fail "uplift was called for a malformed list"

# 6. More shards than textures: the empty shards succeed.
[ "$(run_shard "$work/out6" 15 16)" = 0 ] || fail "an empty shard did not succeed"

echo "test-shard: ok (${#files[@]} textures over 3 shards in $calls calls, rerun skipped, transient retry, bad input 2, malformed lists 2, empty shard 0; shell $shell)"
