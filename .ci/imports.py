#!/usr/bin/env python3
"""File-level module dependencies of every crate in the workspace: fails on any import cycle
and, in the server, on an import that points up its layers.

    .ci/imports.py [-v]

Crates are the workspace's packages (`cargo metadata --no-deps`; when cargo cannot answer,
every Cargo.toml with a [package] under the root). Each library or binary target is one module
tree, read from its root file (`src/lib.rs`, `src/main.rs`, `src/bin/*.rs`, or wherever the
manifest puts it) by following its `mod name;` declarations, as rustc does (`name.rs` or
`name/mod.rs`, `#[path]` honoured). Integration tests, examples, benches and build scripts are
not module trees of the crate and are not read.

Left out: comments and string literals; every item under a test-only attribute (`#[cfg(test)]`,
`#[cfg(all(test, ...))]`), from the attribute to the end of that item (for a module, its
matching closing brace, so code after an inline test module still counts); a module declared
test-only (`#[cfg(test)] mod tests;`) is not loaded, nor anything under it; a file whose first
inner attribute is `#![cfg(test)]`.

An edge from file A to file B is any path in A that resolves to a module defined in B:

- `crate::x::y::Item` (and `$crate::` in macros): the longest prefix naming a module;
- `self::...` and `super::...` (also `super::super::`), from the module the path is written
  in (inline modules count: `super::` inside `mod sparse { }` of a.rs names a.rs itself);
- `child::...`, a path starting with the name of a child module of the module it is written
  in (edition 2018 paths: `pub use child::Item;` in a parent depends on the child);
- the same inside use trees (`use crate::{a::X, b::{self, Y}}`) and globs (`use super::*`).

So a child using `super::Thing` defined (or re-exported) in its parent's own file depends on
the parent, and a parent re-exporting from a child depends on the child: both together are a
cycle. That is deliberate — types shared by a parent and its children go in a leaf module.
A path to an item of the file itself is not an edge; declaring `mod child;` is not an edge.

The server's layer rule (config <- domain <- http <- app: a module of one of those layers
must not use a module of a higher one) is checked in every module tree that has at least two
of the top-level modules `domain`, `http`, `app`.

Prints one verdict line per crate (with `-v`, also every edge with its first use), then each
cycle with its files and the line of each edge. Exit status 1 on any cycle or upward layer
edge, 0 otherwise.
"""
import json
import os
import re
import subprocess
import sys
from collections import defaultdict, deque

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOURCE_KINDS = {"lib", "rlib", "dylib", "cdylib", "staticlib", "proc-macro", "bin"}
LAYERS = {"config": 0, "domain": 1, "http": 2, "app": 3}


# ---------------------------------------------------------------- workspace

def workspace_crates(root=ROOT):
    """The workspace's packages: [(name, dir, [(target name, kinds, root file)])], targets
    of the library and binary kinds only, sorted by directory."""
    try:
        out = subprocess.run(
            ["cargo", "metadata", "--no-deps", "--format-version", "1", "--offline"],
            cwd=root, capture_output=True, text=True, check=True).stdout
        meta = json.loads(out)
        members = set(meta["workspace_members"])
        crates = []
        for p in meta["packages"]:
            if p["id"] not in members:
                continue
            targets = [(t["name"], t["kind"], t["src_path"]) for t in p["targets"]
                       if set(t["kind"]) & SOURCE_KINDS]
            crates.append((p["name"], os.path.dirname(p["manifest_path"]), targets))
        return sorted(crates, key=lambda c: c[1])
    except (OSError, subprocess.CalledProcessError, ValueError, KeyError) as e:
        detail = (getattr(e, "stderr", "") or str(e)).strip().splitlines() or [type(e).__name__]
        print(f"cargo metadata failed ({detail[-1]}); walking for Cargo.toml files instead",
              file=sys.stderr)
        return walked_crates(root)


def walked_crates(root):
    crates = []
    for d, dirs, files in os.walk(root):
        dirs[:] = sorted(x for x in dirs if x != "target" and not x.startswith("."))
        if "Cargo.toml" not in files:
            continue
        text = open(os.path.join(d, "Cargo.toml"), encoding="utf-8").read()
        m = re.search(r'^\[package\][^\[]*?^name\s*=\s*"([^"]+)"', text, re.M | re.S)
        if not m:
            continue
        name = m.group(1)
        targets = []
        src = os.path.join(d, "src")
        if os.path.isfile(os.path.join(src, "lib.rs")):
            targets.append((name.replace("-", "_"), ["lib"], os.path.join(src, "lib.rs")))
        if os.path.isfile(os.path.join(src, "main.rs")):
            targets.append((name, ["bin"], os.path.join(src, "main.rs")))
        bindir = os.path.join(src, "bin")
        if os.path.isdir(bindir):
            for f in sorted(os.listdir(bindir)):
                p = os.path.join(bindir, f)
                if f.endswith(".rs"):
                    targets.append((f[:-3], ["bin"], p))
                elif os.path.isfile(os.path.join(p, "main.rs")):
                    targets.append((f, ["bin"], os.path.join(p, "main.rs")))
        crates.append((name, d, targets))
    return sorted(crates, key=lambda c: c[1])


def rel(path):
    return os.path.relpath(path, ROOT)


# ---------------------------------------------------------------- lexing

IDENT = re.compile(r"\$?[A-Za-z_]\w*\Z")
TOKEN = re.compile(r'"[^"]*"|\$?[A-Za-z_]\w*|::|\S')
RAW_STRING = re.compile(r'[bc]?r(#*)"')


def blank(s):
    return re.sub(r"[^\n]", " ", s)


def strip(src):
    """The source with comments blanked, string literals reduced to `"` + blanks + `"` and
    character literals blanked, every offset and line kept."""
    out = []
    i, n = 0, len(src)
    while i < n:
        c = src[i]
        if c == "/" and src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(blank(src[i:j]))
            i = j
            continue
        if c == "/" and src.startswith("/*", i):
            depth, j = 0, i
            while j < n:
                if src.startswith("/*", j):
                    depth += 1
                    j += 2
                elif src.startswith("*/", j):
                    depth -= 1
                    j += 2
                    if depth == 0:
                        break
                else:
                    j += 1
            out.append(blank(src[i:j]))
            i = j
            continue
        word_start = i == 0 or not (src[i - 1].isalnum() or src[i - 1] == "_")
        if c in "rbc" and word_start:
            m = RAW_STRING.match(src, i)
            if m:
                close = '"' + m.group(1)
                j = src.find(close, m.end())
                j = n if j < 0 else j + len(close)
                out.append('"' + blank(src[i + 1:j - 1]) + '"')
                i = j
                continue
            if c in "bc" and src.startswith('"', i + 1):
                out.append(" ")
                i += 1
                continue
        if c == '"':
            j = i + 1
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            j = min(j + 1, n)
            out.append('"' + blank(src[i + 1:j - 1]) + '"')
            i = j
            continue
        if c == "'":
            if src.startswith("\\", i + 1):
                j = src.find("'", i + 3)
                j = n if j < 0 else j + 1
                out.append(blank(src[i:j]))
                i = j
                continue
            if i + 2 < n and src[i + 2] == "'":
                out.append("   ")
                i += 3
                continue
        out.append(c)
        i += 1
    return "".join(out)


# ---------------------------------------------------------------- one file

def cfg_test_only(body):
    """True when the attribute body (tokens inside `#[...]`) is a cfg true only under test."""
    if len(body) < 3 or body[0] != "cfg" or body[1] != "(":
        return False

    def pred(i):
        name = body[i]
        i += 1
        if i < len(body) and body[i] == "=":
            return False, i + 2
        if i < len(body) and body[i] == "(":
            i += 1
            vals = []
            while i < len(body) and body[i] != ")":
                v, i = pred(i)
                vals.append(v)
                if i < len(body) and body[i] == ",":
                    i += 1
            i += 1
            if name == "all":
                return any(vals), i
            if name == "any":
                return bool(vals) and all(vals), i
            return False, i
        return name == "test", i

    try:
        return pred(2)[0]
    except IndexError:
        return False


def skip_visibility(toks, j):
    if j < len(toks) and toks[j] == "pub":
        j += 1
        if j < len(toks) and toks[j] == "(":
            while j < len(toks) and toks[j] != ")":
                j += 1
            j += 1
    return j


def item_end(toks, j):
    """Index just past the item starting at toks[j] (after its attributes)."""
    k = skip_visibility(toks, j)
    kw = toks[k] if k < len(toks) else ""
    nxt = toks[k + 1] if k + 1 < len(toks) else ""
    semicolon_only = (kw in ("use", "type", "static", "let")
                      or (kw == "const" and nxt not in ("fn", "unsafe", "async", "extern"))
                      or (kw == "extern" and nxt == "crate"))
    depth = 0
    while k < len(toks):
        t = toks[k]
        if t in "([{" and len(t) == 1:
            depth += 1
        elif t in ")]}" and len(t) == 1:
            depth -= 1
            if depth < 0:
                return k
            if t == "}" and depth == 0 and not semicolon_only:
                return k + 1
        elif t == ";" and depth == 0:
            return k + 1
        k += 1
    return k


class Scan:
    """One file: its kept tokens (with line and inline-module scope), its `mod name;`
    declarations and inline modules, and the test-only modules left out."""

    def __init__(self, path):
        self.path = path
        src = open(path, encoding="utf-8").read()
        s = strip(src)
        starts = [m.start() for m in re.finditer("\n", s)]
        matches = list(TOKEN.finditer(s))
        toks = [m.group() for m in matches]
        lines = []
        li = 0
        for m in matches:
            while li < len(starts) and starts[li] < m.start():
                li += 1
            lines.append(li + 1)
        self.tokens = []  # (token, line, scope)
        self.decls = []  # (scope, name, path attribute or None, line)
        self.inline = []  # scopes of inline modules
        self.test_mods = []  # (scope, name)
        self.file_test = False
        stack = []  # inline module name, or None for any other brace
        pending_test = False
        pending_path = None
        i, n = 0, len(toks)

        def scope():
            return tuple(x for x in stack if x is not None)

        while i < n:
            t = toks[i]
            if t == "#" and i + 1 < n and toks[i + 1] in ("[", "!"):
                inner = toks[i + 1] == "!"
                k = i + 2 if inner else i + 1
                if k < n and toks[k] == "[":
                    depth, e = 0, k
                    while e < n:
                        if toks[e] == "[":
                            depth += 1
                        elif toks[e] == "]":
                            depth -= 1
                            if depth == 0:
                                break
                        e += 1
                    body = toks[k + 1:e]
                    if cfg_test_only(body):
                        if inner and not stack:
                            self.file_test = True
                        elif not inner:
                            pending_test = True
                    if not inner and len(body) >= 3 and body[0] == "path" and body[1] == "=":
                        lit = matches[k + 3].start()
                        pending_path = src[lit + 1:src.index('"', lit + 1)]
                    i = e + 1
                    continue
            if pending_test:
                j = skip_visibility(toks, i)
                if j + 1 < n and toks[j] == "mod":
                    self.test_mods.append((scope(), toks[j + 1]))
                i = item_end(toks, i)
                pending_test = False
                pending_path = None
                continue
            if (t == "mod" and i + 2 < n and IDENT.match(toks[i + 1])
                    and toks[i + 2] in (";", "{") and None not in stack):
                name = toks[i + 1]
                if toks[i + 2] == ";":
                    self.decls.append((scope(), name, pending_path, lines[i]))
                else:
                    stack.append(name)
                    self.inline.append(scope())
                pending_path = None
                i += 3
                continue
            here = scope()
            if t == "{":
                stack.append(None)
            elif t == "}":
                if stack:
                    stack.pop()
            if t in (";", "{", "}"):
                pending_path = None
            self.tokens.append((t, lines[i], here))
            i += 1

    def paths(self):
        """Every path that may name a module of this crate: (segments, line, scope)."""
        toks = [t for t, _, _ in self.tokens] + ["", "", ""]
        found = []

        def tree(i, prefix):
            if toks[i] == "{":
                out = []
                i += 1
                while toks[i] not in ("}", ""):
                    before = i
                    r, i = tree(i, prefix)
                    out += r
                    if toks[i] == ",":
                        i += 1
                    elif i == before:
                        i += 1
                return out, i + 1
            if toks[i] == "*":
                return [prefix + ["*"]], i + 1
            segs = list(prefix)
            while IDENT.match(toks[i] or " "):
                segs.append(toks[i])
                i += 1
                if toks[i] == "::" and toks[i + 1] in ("{", "*"):
                    return tree(i + 1, segs)
                if toks[i] == "::" and IDENT.match(toks[i + 1] or " "):
                    i += 1
                    continue
                break
            if toks[i] == "as" and IDENT.match(toks[i + 1] or " "):
                i += 2
            return ([segs] if segs else []), i

        i = 0
        n = len(self.tokens)
        while i < n:
            t = toks[i]
            prev = toks[i - 1] if i else ""
            start = (IDENT.match(t) and toks[i + 1] == "::" and prev not in ("::", ".")
                     and not (prev == "in" and i >= 2 and toks[i - 2] == "("))
            if start:
                segs, j = tree(i, [])
            elif t == "use" and toks[i + 1] == "{":
                segs, j = tree(i + 1, [])
            else:
                i += 1
                continue
            _, line, sc = self.tokens[i]
            for s in segs:
                found.append((s, line, sc))
            i = max(j, i + 1)
        return found


# ---------------------------------------------------------------- one module tree

class Tree:
    def __init__(self, root_file):
        self.modules = {}  # module path -> file
        self.file_mod = {}  # file -> its module path
        self.scans = {}
        self.missing = []  # (file, line, name)
        self.test_only = []  # (file, module name)
        queue = deque([((), os.path.realpath(root_file), True)])
        while queue:
            mp, f, mod_rs = queue.popleft()
            if f in self.scans:
                self.modules.setdefault(mp, f)
                continue
            sc = Scan(f)
            if sc.file_test:
                continue
            self.scans[f] = sc
            self.modules[mp] = f
            self.file_mod[f] = mp
            for inl in sc.inline:
                self.modules[mp + inl] = f
            for s, name in sc.test_mods:
                self.test_only.append((f, "::".join(mp + s + (name,)) or name))
            here = os.path.dirname(f)
            child_dir = here if mod_rs else os.path.join(here, os.path.basename(f)[:-3])
            for s, name, path_attr, line in sc.decls:
                if path_attr:
                    base = os.path.join(child_dir, *s) if s else here
                    cands = [os.path.join(base, path_attr)]
                else:
                    d = os.path.join(child_dir, *s)
                    cands = [os.path.join(d, name + ".rs"), os.path.join(d, name, "mod.rs")]
                found = next((c for c in cands if os.path.isfile(c)), None)
                if found is None:
                    self.missing.append((f, line, name))
                    continue
                found = os.path.realpath(found)
                child_mod_rs = bool(path_attr) or os.path.basename(found) == "mod.rs"
                queue.append((mp + s + (name,), found, child_mod_rs))
        self.edges = defaultdict(dict)  # file -> {file: [(line, path text)]}
        for f, sc in self.scans.items():
            me = self.file_mod[f]
            for segs, line, s in sc.paths():
                target = self.resolve(segs, me + s)
                if target is None:
                    continue
                g = self.modules[target]
                if g != f:
                    text = "::".join(segs[:-1] if segs[-1] == "self" else segs)
                    self.edges[f].setdefault(g, []).append((line, text))

    def resolve(self, segs, cur):
        first, rest = segs[0], segs[1:]
        if first in ("crate", "$crate"):
            base = []
        elif first == "self":
            base = list(cur)
        elif first == "super":
            if not cur:
                return None
            base = list(cur[:-1])
        elif cur + (first,) in self.modules:
            base = list(cur) + [first]
        else:
            return None
        for s in rest:
            if s == "self":
                continue
            if s == "super":
                if base:
                    base.pop()
                continue
            if s == "*":
                break
            base.append(s)
        for k in range(len(base), -1, -1):
            if tuple(base[:k]) in self.modules:
                return tuple(base[:k])
        return None

    def name(self, f):
        return "::".join(self.file_mod[f]) or "crate"

    def cycles(self):
        """Strongly connected components of more than one file, each with the shortest cycle
        through each of its edges (deduplicated)."""
        nodes = sorted(self.scans)
        index, low, on, stack, comps = {}, {}, set(), [], []
        counter = [0]
        sys.setrecursionlimit(max(10000, 4 * len(nodes)))

        def visit(v):
            index[v] = low[v] = counter[0]
            counter[0] += 1
            stack.append(v)
            on.add(v)
            for w in sorted(self.edges.get(v, {})):
                if w not in index:
                    visit(w)
                    low[v] = min(low[v], low[w])
                elif w in on:
                    low[v] = min(low[v], index[w])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    comps.append(sorted(comp))

        for v in nodes:
            if v not in index:
                visit(v)
        result = []
        for comp in sorted(comps):
            inside = set(comp)
            seen, cycles = set(), []
            for u in comp:
                for v in sorted(self.edges.get(u, {})):
                    if v not in inside:
                        continue
                    # shortest path v -> u inside the component
                    prev = {v: None}
                    q = deque([v])
                    while q and u not in prev:
                        x = q.popleft()
                        for y in sorted(self.edges.get(x, {})):
                            if y in inside and y not in prev:
                                prev[y] = x
                                q.append(y)
                    chain, x = [u], u
                    while x != v:
                        x = prev[x]
                        chain.append(x)
                    cyc = [u] + list(reversed(chain))[:-1]
                    k = cyc.index(min(cyc))
                    canon = tuple(cyc[k:] + cyc[:k])
                    if canon not in seen:
                        seen.add(canon)
                        cycles.append(list(canon))
            cycles.sort(key=lambda c: (len(c), c))
            result.append((comp, cycles))
        return result

    def layer_violations(self):
        tops = {m[0] for m in self.modules if len(m) == 1}
        if len(tops & {"domain", "http", "app"}) < 2:
            return None
        bad = []
        for f, outs in self.edges.items():
            a = self.file_mod[f][:1]
            for g, uses in outs.items():
                b = self.file_mod[g][:1]
                if a and b and a[0] in LAYERS and b[0] in LAYERS and LAYERS[b[0]] > LAYERS[a[0]]:
                    bad.append((f, g, uses[0]))
        return sorted(bad)


# ---------------------------------------------------------------- report

def main(argv):
    verbose = "-v" in argv[1:]
    failed = False
    crates = workspace_crates()
    for name, cdir, targets in crates:
        parts, problems = [], []
        for tname, kinds, root_file in targets:
            kind = "lib" if "bin" not in kinds else f"bin {tname}"
            tree = Tree(root_file)
            nedges = sum(len(o) for o in tree.edges.values())
            cycles = tree.cycles()
            layers = tree.layer_violations()
            parts.append(f"{kind}: {len(tree.scans)} files, {nedges} edges"
                         + (f", {len(cycles)} cycle group(s)" if cycles else ""))
            if verbose:
                print(f"{name} [{kind}] ({rel(root_file)})")
                for f in sorted(tree.scans, key=tree.name):
                    outs = tree.edges.get(f, {})
                    if not outs:
                        print(f"  {tree.name(f):34} -> -")
                    for g in sorted(outs, key=tree.name):
                        line, text = outs[g][0]
                        print(f"  {tree.name(f):34} -> {tree.name(g):30} "
                              f"({len(outs[g])} use(s); first {rel(f)}:{line} {text})")
                for f, m in tree.test_only:
                    print(f"  (test-only, left out: {m} in {rel(f)})")
            for f, line, m in tree.missing:
                problems.append(f"  warning: {rel(f)}:{line}: `mod {m};` has no file")
            for comp, cycs in cycles:
                problems.append(f"  CYCLE in {name} [{kind}] among {len(comp)} files: "
                                + ", ".join(rel(f) for f in comp))
                for cyc in cycs[:40]:
                    problems.append("    " + " -> ".join(tree.name(f) for f in cyc + cyc[:1]))
                    for a, b in zip(cyc, cyc[1:] + cyc[:1]):
                        line, text = tree.edges[a][b][0]
                        more = len(tree.edges[a][b]) - 1
                        problems.append(f"      {rel(a)}:{line} {text}"
                                        + (f" (+{more} more)" if more else ""))
                if len(cycs) > 40:
                    problems.append(f"    ... and {len(cycs) - 40} more cycles in this group")
                failed = True
            if layers:
                failed = True
                for f, g, (line, text) in layers:
                    problems.append(f"  UPWARD LAYER EDGE in {name} [{kind}]: {tree.name(f)} -> "
                                    f"{tree.name(g)} ({rel(f)}:{line} {text})")
            elif layers is not None:
                parts[-1] += ", layers config <- domain <- http <- app kept"
        bad = any(p.lstrip().startswith(("CYCLE", "UPWARD")) for p in problems)
        verdict = "FAIL" if bad else "ok"
        print(f"{verdict:4} {name} ({rel(cdir)}): " + ("; ".join(parts) or "no library or binary"))
        for p in problems:
            print(p)
    print("imports:", "cycles or upward layer edges found" if failed else "no cycles")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
