#!/usr/bin/env python3
"""Import cycles between the modules of each crate, at every depth.

Every `.rs` file is a module (`a/b.rs` and `a/b/mod.rs` are `a::b`). A module's imports are the
paths it names that start with `crate::` or `super::` (in `use` lines, nested `{...}` groups
included, and inline paths), resolved to the longest module path they name; comments and
`#[cfg(test)] mod ... { ... }` blocks at the end of a file, and the files of modules declared
`#[cfg(test)] mod NAME;`, are left out (test code may read any module). Inside each module M, the script builds the graph of M's child modules: child A
imports child B when some module under A imports some module under B. (A module reading its
parent's items, or its own children's, is layering, not a cycle.)

It prints, per crate, the number of modules, import edges and cycles (strongly connected
components of more than one node, in any module's graph), lists the cycles, and exits 1 if
there is any.

    python3 tools/module_cycles.py            # from the repository root
    python3 tools/module_cycles.py --edges    # and the imports inside each cycle
"""
import os
import re
import sys

CRATES = {
    "mudpen": "src",
    "mudpen-core": "crates/mudpen-core/src",
    "mudpen-io": "crates/mudpen-io/src",
    "mudpen-py": "crates/mudpen-py/src",
}
SELF = "<self>"


def module_of(root, path):
    rel = os.path.relpath(path, root)[:-3].split(os.sep)
    if rel[-1] == "mod":
        rel = rel[:-1]
    if rel in (["lib"], ["main"]):
        return ()
    return tuple(rel)


def strip(text):
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    # string literals (paths in messages are not imports)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    m = re.search(r"#\[cfg\(test\)\]\s*(pub(\([^)]*\))?\s+)?mod\s+\w+\s*\{", text)
    if m:
        text = text[: m.start()]
    return text


def expand(text, i):
    """Parses a use tree starting at text[i]: returns (paths, end)."""
    paths = []
    seg = []
    while i < len(text):
        m = re.match(r"\s*([A-Za-z_][A-Za-z0-9_]*|\*)\s*", text[i:])
        if not m:
            break
        seg.append(m.group(1))
        i += m.end()
        if text.startswith("::", i):
            i += 2
            if text[i:].lstrip().startswith("{"):
                i = text.index("{", i) + 1
                while True:
                    sub, i = expand(text, i)
                    paths += [seg + s for s in sub]
                    j = len(text[i:]) - len(text[i:].lstrip())
                    i += j
                    if i < len(text) and text[i] == ",":
                        i += 1
                        if text[i:].lstrip().startswith("}"):
                            i = text.index("}", i) + 1
                            return paths, i
                        continue
                    if i < len(text) and text[i] == "}":
                        return paths, i + 1
                    return paths, i
            continue
        break
    if seg:
        paths.append(seg)
    return paths, i


def imports(mod, text):
    out = []
    for m in re.finditer(r"\b(crate|super)::", text):
        if m.start() > 0 and text[m.start() - 1] in ":_" or (
            m.start() > 0 and text[m.start() - 1].isalnum()
        ):
            continue
        base = [] if m.group(1) == "crate" else list(mod[:-1])
        i = m.end()
        while text.startswith("super::", i):
            base = base[:-1]
            i += len("super::")
        if text[i:].lstrip().startswith("{"):
            i = text.index("{", i)
            paths, _ = expand("x::" + text[i:], 0)
            paths = [p[1:] for p in paths]
        else:
            paths, _ = expand(text, i)
        for p in paths:
            segs = []
            for s in p:
                if s in ("self", "*"):
                    break
                if s == "super":
                    segs = segs[:-1]
                    continue
                segs.append(s)
            out.append(tuple(base + segs))
    return out


def resolve(path, mods):
    for k in range(len(path), -1, -1):
        if tuple(path[:k]) in mods:
            return tuple(path[:k])
    return ()


def graphs(root):
    files = {}
    for d, _, fs in os.walk(root):
        for f in fs:
            if f.endswith(".rs"):
                p = os.path.join(d, f)
                files[module_of(root, p)] = p
    mods = set(files)
    tests = set()
    for mod, p in files.items():
        raw = open(p, encoding="utf-8").read()
        for name in re.findall(r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;", raw):
            tests.add(mod + (name,))
    edges = {}  # parent -> {a -> {b}}
    count = 0
    for mod, p in files.items():
        if any(mod[: len(tm)] == tm for tm in tests):
            continue
        text = strip(open(p, encoding="utf-8").read())
        for path in imports(mod, text):
            t = resolve(path, mods)
            if t == mod:
                continue
            k = 0
            while k < min(len(mod), len(t)) and mod[k] == t[k]:
                k += 1
            parent = mod[:k]
            a = mod[k] if k < len(mod) else SELF
            b = t[k] if k < len(t) else SELF
            if SELF in (a, b):
                continue
            s = edges.setdefault(parent, {}).setdefault(a, set())
            if b not in s:
                s.add(b)
                count += 1
    return mods, edges, count


def sccs(edges):
    nodes = set(edges) | {b for bs in edges.values() for b in bs}
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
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
            out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return [c for c in out if len(c) > 1]


def main():
    show = "--edges" in sys.argv[1:]
    bad = 0
    for name, root in CRATES.items():
        if not os.path.isdir(root):
            continue
        mods, edges, count = graphs(root)
        cycles, lines = [], []
        for parent in sorted(edges):
            for c in sccs(edges[parent]):
                cycles.append(c)
                where = "::".join(parent) or "crate"
                lines.append(f"  in {where}: {{{', '.join(c)}}}")
                if show:
                    for a in c:
                        for b in sorted(edges[parent].get(a, ())):
                            if b in c:
                                lines.append(f"    {a} -> {b}")
        print(f"{name}: {len(mods)} modules, {count} import edges, {len(cycles)} cycles")
        for line in lines:
            print(line)
        bad += len(cycles)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
