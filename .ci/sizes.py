#!/usr/bin/env python3
"""The workspace's size limits (the restructuring issue's acceptance criteria), no exceptions:

1. No crate holds more than 20 % of the workspace's Rust lines. A crate's lines are the lines
   of every `.rs` file under its directory — src/, tests/, examples/, benches/, build.rs, all
   of it; a file under a nested crate's directory counts for that crate only. The workspace's
   Rust lines are the sum over its crates. Exactly 20.0 % passes.
2. No non-test source file has more than 600 lines. A non-test source file is a `.rs` file
   under a crate's `src/` directory that is not named `tests.rs` and has no directory named
   `tests` between `src/` and itself (examples/, benches/ and the crate's tests/ are outside
   src/ anyway). Its lines are all of its lines, an inline `#[cfg(test)] mod tests { }`
   included; exactly 600 passes.
3. No tracked file is larger than 2 MiB (a build product, such as the Python extension that
   `maturin develop` writes into python/uplift/, is ignored, never committed). The largest
   tracked files today are figures of under 1 MiB.

    .ci/sizes.py

Crates are the workspace's packages, found as .ci/imports.py finds them (`cargo metadata
--no-deps`, or a walk for Cargo.toml files with a [package]). Files are those git sees in the
working tree (tracked, or new and not ignored; without git, a walk that skips target/ and
hidden directories). Lines are counted as `wc -l` would, plus a last line without a newline.

Prints the crates with their lines and share, largest first, then the offenders. Exit status
1 if there is any offender, 0 otherwise.
"""
import os
import subprocess
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from imports import ROOT, workspace_crates  # noqa: E402

CRATE_SHARE_LIMIT = 0.20
FILE_LINE_LIMIT = 600
TRACKED_BYTES_LIMIT = 2 * 1024 * 1024


def large_tracked_files(root):
    """(bytes, path) of every tracked file above the limit (none without git)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--cached"], cwd=root,
                             capture_output=True, check=True).stdout.decode()
    except (OSError, subprocess.CalledProcessError):
        return []
    big = []
    for f in filter(None, out.split("\0")):
        path = os.path.join(root, f)
        if os.path.isfile(path) and os.path.getsize(path) > TRACKED_BYTES_LIMIT:
            big.append((os.path.getsize(path), f))
    return sorted(big, reverse=True)


def rust_files(root):
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard", "--", "*.rs"],
            cwd=root, capture_output=True, check=True).stdout.decode()
        files = [os.path.join(root, f) for f in out.split("\0") if f]
        return sorted(f for f in files if os.path.isfile(f))  # not deleted in the work tree
    except (OSError, subprocess.CalledProcessError):
        files = []
        for d, dirs, fs in os.walk(root):
            dirs[:] = [x for x in dirs if x != "target" and not x.startswith(".")]
            files += [os.path.join(d, f) for f in fs if f.endswith(".rs")]
        return sorted(files)


def count_lines(path):
    with open(path, "rb") as fh:
        data = fh.read()
    return data.count(b"\n") + (1 if data and not data.endswith(b"\n") else 0)


def is_non_test_source(crate_dir, path):
    src = os.path.join(crate_dir, "src")
    r = os.path.relpath(path, src)
    if r.startswith(".." + os.sep):
        return False
    parts = r.split(os.sep)
    return parts[-1] != "tests.rs" and "tests" not in parts[:-1]


def main():
    crates = workspace_crates()
    dirs = sorted((os.path.realpath(d), name) for name, d, _ in crates)
    lines = {name: 0 for _, name in dirs}
    nfiles = {name: 0 for _, name in dirs}
    where = {name: d for d, name in dirs}
    big_files = []
    for f in rust_files(ROOT):
        real = os.path.realpath(f)
        owner = None
        for d, name in dirs:  # the deepest crate directory holding the file
            if real.startswith(d + os.sep) and (owner is None or len(d) > len(where[owner])):
                owner = name
        if owner is None:
            continue
        n = count_lines(real)
        lines[owner] += n
        nfiles[owner] += 1
        if n > FILE_LINE_LIMIT and is_non_test_source(where[owner], real):
            big_files.append((n, os.path.relpath(real, ROOT), owner))
    total = sum(lines.values())
    print(f"{'crate':24} {'dir':12} {'files':>5} {'lines':>7} {'share':>7}")
    big_crates = []
    for name in sorted(lines, key=lambda c: (-lines[c], c)):
        share = lines[name] / total if total else 0.0
        over = share > CRATE_SHARE_LIMIT
        if over:
            big_crates.append((share, name))
        print(f"{name:24} {os.path.relpath(where[name], ROOT):12} {nfiles[name]:5} "
              f"{lines[name]:7} {100 * share:6.1f}%" + ("  > 20 %" if over else ""))
    print(f"{'workspace':24} {'':12} {sum(nfiles.values()):5} {total:7} {100.0 if total else 0:6.1f}%")
    print()
    for share, name in big_crates:
        print(f"OFFENDER crate {name} ({os.path.relpath(where[name], ROOT)}): "
              f"{lines[name]} of {total} lines = {100 * share:.1f} % > {100 * CRATE_SHARE_LIMIT:.0f} %")
    for n, path, owner in sorted(big_files, reverse=True):
        print(f"OFFENDER file {path} ({owner}): {n} lines > {FILE_LINE_LIMIT}")
    big_tracked = large_tracked_files(ROOT)
    for n, path in big_tracked:
        print(f"OFFENDER tracked file {path}: {n} bytes > {TRACKED_BYTES_LIMIT}")
    if big_crates or big_files or big_tracked:
        print(f"sizes: {len(big_crates)} crate(s) above {100 * CRATE_SHARE_LIMIT:.0f} % of the "
              f"workspace's Rust lines, {len(big_files)} non-test source file(s) above "
              f"{FILE_LINE_LIMIT} lines, {len(big_tracked)} tracked file(s) above "
              f"{TRACKED_BYTES_LIMIT} bytes")
        return 1
    print(f"sizes: every crate within {100 * CRATE_SHARE_LIMIT:.0f} %, every non-test source "
          f"file within {FILE_LINE_LIMIT} lines, every tracked file within "
          f"{TRACKED_BYTES_LIMIT} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
