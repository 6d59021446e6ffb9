#!/usr/bin/env python3
"""Import cycles between the top-level modules of each crate.

A module's imports are every `crate::NAME` path in its files (`use crate::...` lines, and
`crate::a::b` paths written inline), test code included; NAME is the top-level module. The
script prints each crate's module graph cycles (strongly connected components of more than one
module) and exits 1 if there is any.

    python3 tools/module_cycles.py            # from the repository root
"""
import os
import re
import sys

CRATES = {"mudpen": "src", "mudpen-core": "crates/mudpen-core/src"}


def top_module(root, path):
    rel = os.path.relpath(path, root)
    first = rel.split(os.sep)[0]
    return first[:-3] if first.endswith(".rs") else first


def graph(root):
    mods = set()
    edges = {}
    for d, _, files in os.walk(root):
        for f in files:
            if not f.endswith(".rs"):
                continue
            p = os.path.join(d, f)
            m = top_module(root, p)
            if m in ("lib", "main"):
                continue
            mods.add(m)
            text = open(p, encoding="utf-8").read()
            # drop comments (doc examples name the crate by its name, not `crate::`)
            text = re.sub(r"//[^\n]*", "", text)
            for target in re.findall(r"\bcrate::([a-z_][a-z0-9_]*)", text):
                if target != m:
                    edges.setdefault(m, set()).add(target)
            # `use crate::{a, b::c}` groups
            for group in re.findall(r"\bcrate::\{([^}]*)\}", text):
                for target in re.findall(r"(?:^|,)\s*([a-z_][a-z0-9_]*)", group):
                    if target != m:
                        edges.setdefault(m, set()).add(target)
    return mods, {m: {t for t in ts if t in mods} for m, ts in edges.items()}


def sccs(nodes, edges):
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
    bad = 0
    for crate, root in CRATES.items():
        nodes, edges = graph(root)
        cycles = sccs(nodes, edges)
        n_edges = sum(len(t) for t in edges.values())
        print(f"{crate}: {len(nodes)} modules, {n_edges} import edges, {len(cycles)} cycles")
        for c in cycles:
            print("  cycle:", " <-> ".join(c))
        bad += len(cycles)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
