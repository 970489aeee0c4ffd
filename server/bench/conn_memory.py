#!/usr/bin/env python3
"""Server memory around a peak of idle connections (loopback only, bounded in count and time).

    python3 server/bench/conn_memory.py --pid PID --port PORT [--connections 4000] [--rounds 3]
        [--settle 5]

Each round opens --connections idle TCP connections to 127.0.0.1:PORT (they send nothing; the
server's --max-connections decides how many it serves at once, the rest wait in the backlog),
holds them 3 s, samples the server's resident memory (VmRSS of PID), closes them all, waits
--settle seconds for the server to drop them, and samples again. Prints RSS before, at the peak and after each
round, so retention (memory kept by the allocator after the peak) and growth across rounds
(a leak) can be told apart.
"""

import argparse
import resource
import socket
import time


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pid", type=int, required=True)
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--connections", type=int, default=4000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--settle", type=float, default=5.0, help="seconds after closing")
    a = ap.parse_args()
    if a.connections > 20000:
        raise SystemExit("at most 20,000 connections")
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    want = a.connections + 64
    if soft < want:
        resource.setrlimit(resource.RLIMIT_NOFILE, (min(want, hard), hard))
    print(f"before: {rss_mb(a.pid):.1f} MB")
    for r in range(1, a.rounds + 1):
        socks = []
        for _ in range(a.connections):
            s = socket.socket()
            s.settimeout(5)
            s.connect(("127.0.0.1", a.port))
            socks.append(s)
        time.sleep(3)
        peak = rss_mb(a.pid)
        for s in socks:
            s.close()
        time.sleep(a.settle)
        after = rss_mb(a.pid)
        print(f"round {r}: {a.connections} idle connections, peak {peak:.1f} MB, after closing {after:.1f} MB")


if __name__ == "__main__":
    main()
