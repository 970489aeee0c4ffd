#!/bin/sh
# uplift-shard.sh: one pod of the Indexed Job runs `uplift texture` on its shard of a texture list.
#
# The list ($TEXTURE_LIST) holds one texture per line, relative to $INPUT_ROOT; blank lines and
# lines starting with # are skipped. Of the remaining lines, shard i of n takes those whose
# position p (0-based) has p mod n = i: round robin, so big and small directories mix. Outputs
# mirror the input tree under $OUTPUT_ROOT (a texture's outputs land in the directory named
# like its parent), so equal file names in different directories never collide.
#
# Environment:
#   JOB_COMPLETION_INDEX  this shard (0 ≤ i < SHARDS; set by Kubernetes for Indexed Jobs)
#   SHARDS                number of shards: the Job's .spec.completions
#   TEXTURE_LIST          the list (default /data/textures.txt)
#   INPUT_ROOT            where the listed paths start (default /data/in)
#   OUTPUT_ROOT           where outputs go (default /data/out)
#   TEXTURE_MODEL         model file for `uplift texture --model` (empty: the CLI's default)
#   TEXTURES_PER_CALL     textures handed to one `uplift texture` run (default 16: the model
#                         loads once per run, ~0.5 s)
#   UPLIFT                the command line binary (default: uplift on PATH)
#
# Restarts: every finished run leaves a marker under $OUTPUT_ROOT/.uplift-shards/, so a retried
# pod (a node lost, a pod evicted) skips what is done; a shard whose every run succeeded is
# marked done as a whole.
#
# Exit status: 0 all done; 2 bad input (a malformed list, or `uplift texture` said 2: an
# unreadable or unsupported texture; the Job's podFailurePolicy fails the index without
# retrying); 1 anything else (retried up to backoffLimitPerIndex). Every run of the shard is
# attempted before exiting, and a transient failure (1) wins over bad input (2) so that the
# index is retried.
set -eu

log() { printf 'uplift-shard[%s]: %s\n' "${JOB_COMPLETION_INDEX:-?}" "$*" >&2; }
die() { code=$1; shift; log "$*"; exit "$code"; }

index=${JOB_COMPLETION_INDEX:-}
shards=${SHARDS:-}
list=${TEXTURE_LIST:-/data/textures.txt}
in_root=${INPUT_ROOT:-/data/in}
out_root=${OUTPUT_ROOT:-/data/out}
model=${TEXTURE_MODEL:-}
per_call=${TEXTURES_PER_CALL:-16}
uplift=${UPLIFT:-uplift}

is_count() { case $1 in '' | *[!0-9]*) return 1 ;; *) return 0 ;; esac; }
is_count "$index" || die 2 "JOB_COMPLETION_INDEX must be a non-negative integer (got '$index')"
is_count "$shards" && [ "$shards" -gt 0 ] || die 2 "SHARDS must be a positive integer, the Job's completions (got '$shards')"
[ "$index" -lt "$shards" ] || die 2 "JOB_COMPLETION_INDEX $index is not below SHARDS $shards: keep SHARDS equal to completions"
is_count "$per_call" && [ "$per_call" -gt 0 ] || die 2 "TEXTURES_PER_CALL must be a positive integer (got '$per_call')"
[ -r "$list" ] || die 2 "cannot read the texture list $list"
[ -d "$in_root" ] || die 2 "INPUT_ROOT $in_root is not a directory"
if [ -n "$model" ] && [ ! -r "$model" ]; then die 2 "cannot read TEXTURE_MODEL $model"; fi

marks="$out_root/.uplift-shards/$shards-$index"
if [ -e "$marks/done" ]; then
  log "shard $index of $shards already done ($marks/done); nothing to do"
  exit 0
fi
mkdir -p "$marks"

work=$(mktemp -d "${TMPDIR:-/tmp}/uplift-shard.XXXXXX")
trap 'rm -rf "$work"' EXIT
trap 'exit 143' HUP INT TERM

# This shard's entries; any absolute path or .. component in them is bad input.
awk -v n="$shards" -v i="$index" '
  /^[[:space:]]*$/ || /^[[:space:]]*#/ { next }
  { if (k++ % n == i) { sub(/^\.\//, ""); print } }
' "$list" > "$work/entries"
if grep -n -E '^/|(^|/)\.\.(/|$)' "$work/entries" > "$work/bad"; then
  die 2 "texture list entries must be relative to INPUT_ROOT, without '..': $(head -n 3 "$work/bad" | tr '\n' ' ')"
fi
LC_ALL=C sort -u "$work/entries" > "$work/sorted"
total=$(wc -l < "$work/sorted" | tr -d ' ')
log "shard $index of $shards: $total textures from $list"

# Split into runs of at most $per_call textures sharing one parent directory: run-NNNNN lists
# the files, and line NNNNN of run-dirs names their directory.
awk -v w="$work" -v per="$per_call" '
  {
    d = $0
    if (sub(/\/[^\/]*$/, "", d) == 0) d = "."
    if (c == 0 || d != cur || n == per) {
      if (c > 0) close(f)
      c++
      f = sprintf("%s/run-%05d", w, c)
      print d > (w "/run-dirs")
      cur = d
      n = 0
    }
    print > f
    n++
  }
' "$work/sorted"

status=0
done_runs=0
skipped=0
failed=0
run=0
if [ -s "$work/run-dirs" ]; then
  while IFS= read -r dir; do
    run=$((run + 1))
    name=$(printf 'run-%05d' "$run")
    # A run is identified by its content, so a changed list never skips the wrong files.
    key=$(cksum < "$work/$name" | tr ' ' '-')
    if [ -e "$marks/$name.$key" ]; then
      skipped=$((skipped + 1))
      continue
    fi
    out="$out_root/$dir"
    mkdir -p "$out"
    set -- texture
    while IFS= read -r rel; do
      set -- "$@" "$in_root/$rel"
    done < "$work/$name"
    set -- "$@" --out "$out"
    if [ -n "$model" ]; then set -- "$@" --model "$model"; fi
    code=0
    "$uplift" "$@" < /dev/null || code=$?
    if [ "$code" -eq 0 ]; then
      : > "$marks/$name.$key"
      done_runs=$((done_runs + 1))
    else
      failed=$((failed + 1))
      log "run $name ($dir, $(wc -l < "$work/$name" | tr -d ' ') textures) failed with exit status $code"
      if [ "$code" -eq 2 ]; then
        [ "$status" -eq 1 ] || status=2
      else
        status=1
      fi
    fi
  done < "$work/run-dirs"
fi

log "shard $index of $shards: $run runs, $done_runs done now, $skipped done before, $failed failed"
if [ "$status" -eq 0 ]; then
  : > "$marks/done"
fi
exit "$status"
