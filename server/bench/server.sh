# Sourced by the bench scripts: starts `uplift-server` under /usr/bin/time -v on an ephemeral
# loopback port and waits until /readyz says ready.
#
#   start_server BIN TIMEFILE STDOUT STDERR [server args...]
#
# sets ADDR (host:port), SERVER_PID (the server, for signals and /proc) and TIME_PID (the
# /usr/bin/time wrapper, to `wait` for its report after the server exits); exits the script with
# the server's stderr when it does not start or get ready within 120 s.
start_server() {
  local bin=$1 timefile=$2 out=$3 err=$4
  shift 4
  /usr/bin/time -v -o "$timefile" "$bin" --listen 127.0.0.1:0 "$@" > "$out" 2> "$err" &
  TIME_PID=$!
  for _ in $(seq 100); do
    grep -q '^listening on ' "$out" 2>/dev/null && break
    sleep 0.1
  done
  ADDR=$(sed -n 's/^listening on //p' "$out")
  [ -n "$ADDR" ] || { echo "server did not start:"; cat "$err"; exit 1; }
  SERVER_PID=$(pgrep -P "$TIME_PID" | head -n 1)
  for _ in $(seq 1200); do
    curl -sf "http://$ADDR/readyz" >/dev/null 2>&1 && return 0
    kill -0 "$SERVER_PID" 2>/dev/null || { echo "server exited:"; cat "$err"; exit 1; }
    sleep 0.1
  done
  echo "server not ready after 120 s"
  exit 1
}
