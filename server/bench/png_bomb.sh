#!/usr/bin/env bash
# The PNG header bomb against a release uplift-server with --jobs: peak resident memory before
# and after each of 3 submissions of a 61-byte PNG that declares 8192² RGBA at 16 bits,
# interlaced, with 4 bytes of image data (the job must fail at once, naming the bound, without
# allocating the 512 MiB the header asks for).
#
#   server/bench/png_bomb.sh [--no-build]
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
# shellcheck source=server/bench/server.sh
. "$ROOT/server/bench/server.sh"
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
[ "${1:-}" = "--no-build" ] || (cd "$ROOT" && cargo build --release -p uplift-server --quiet)
WORK=$(mktemp -d)
SERVER_PID=""
trap '[ -n "$SERVER_PID" ] && kill "$SERVER_PID" 2>/dev/null; rm -rf "$WORK"' EXIT
python3 - "$WORK/bomb.png" <<'PY'
import struct, sys, zlib
def chunk(kind, data):
    return struct.pack('>I', len(data)) + kind + data + struct.pack('>I', zlib.crc32(kind + data))
ihdr = struct.pack('>II', 8192, 8192) + bytes([16, 6, 0, 0, 1])
open(sys.argv[1], 'wb').write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', ihdr)
    + chunk(b'IDAT', bytes([0x78, 0x9c, 0x03, 0x00])) + chunk(b'IEND', b''))
PY
start_server "$TARGET/release/uplift-server" "$WORK/time" "$WORK/out" "$WORK/err" \
  --cache-dir "${UPLIFT_CACHE_DIR:-$TARGET/bench-cache}" --jobs --data-dir "$WORK/data"
mem() { awk '/^VmHWM|^VmRSS/ {printf "%s %d MB  ", $1, $2 / 1024}' "/proc/$SERVER_PID/status"; }
echo "$(date -u +%Y-%m-%dT%H:%M:%SZ), $(stat -c %s "$WORK/bomb.png")-byte bomb; ready: $(mem)"
for k in 1 2 3; do
  id=$(curl -s -X POST --data-binary @"$WORK/bomb.png" -H 'Content-Type: application/octet-stream' \
    "http://$ADDR/v1/jobs?name=bomb.png" | sed 's/.*"id":"\([^"]*\)".*/\1/')
  for _ in $(seq 100); do
    state=$(curl -s "http://$ADDR/v1/jobs/$id" | sed 's/.*"state":"\([^"]*\)".*/\1/')
    [ "$state" = failed ] || [ "$state" = done ] && break
    sleep 0.1
  done
  echo "bomb $k: $state; $(mem)"
done
