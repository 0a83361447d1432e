#!/usr/bin/env python3
"""Checks that the house holds (docs/architecture.md): no circle among the modules of any crate,
and no crate depending on one above it.

Modules: every `crate::a::b` path in a crate's `src/` (in `use` lines and in code), and every
`super::…` path resolved against the file's module, is an edge from the file's module to the module
it names, taken at the depth of the crate's top-level modules and, inside a module directory, of
its direct children (`geocom::exchange` -> `geocom::blocking`, `link::error` -> `link::exchange`). Test
modules (`#[cfg(test)]` to the end of the file) and doc comments are left out: a test may use
anything. Crates: `cargo metadata`'s normal dependencies between workspace members, against the
layers below.

    python3 scripts/check-layers.py            # prints the module graph's circles and exits 1 if any
    python3 scripts/check-layers.py --graph    # also prints every edge
"""

import json
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# The layers, lowest first: a crate may depend on crates of its own layer's lower neighbours and
# below, never above. hil-tests and the CLI are the top; the simulators sit beside the CLI's
# needs, above the library crates, and no library crate may depend on them.
LAYERS = [
    {"tsloc-time", "tsloc-solver"},
    {"tsloc-station", "tsloc-robot"},
    {"tsloc", "tsloc-ros2"},
    {"tsloc-sim"},
    {"tsloc-experiment"},
    {"tsloc-cli"},
    {"hil-tests"},
]


def layer_of(name):
    for i, layer in enumerate(LAYERS):
        if name in layer:
            return i
    return None


def code_lines(path):
    """The file's lines without comments and without its test module."""
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            stripped = line.strip()
            if stripped.startswith("#[cfg(test)]"):
                break
            if stripped.startswith("//"):
                continue
            out.append(line.split("//")[0])
    return out


def module_of(src, path):
    """`a::b` for src/a/b.rs or src/a/b/mod.rs; `` for lib.rs/main.rs."""
    rel = os.path.relpath(path, src)[:-3]
    parts = rel.split(os.sep)
    if parts[-1] == "mod":
        parts = parts[:-1]
    if parts in (["lib"], ["main"]):
        return ""
    return "::".join(parts)


def node(module, target):
    """The graph node of `target` as seen from `module`: siblings inside one directory are told
    apart, everything else is taken at the top level."""
    top_m, top_t = module.split("::")[0], target.split("::")[0]
    if top_m == top_t and "::" in target and "::" in module:
        return "::".join(target.split("::")[:2]), "::".join(module.split("::")[:2])
    return top_t, top_m


USE_GROUP = re.compile(r"crate::\{([^}]*)\}")
PATH = re.compile(r"crate::((?:[a-z_][a-z0-9_]*)(?:::[a-z_][a-z0-9_]*)*)")
SUPER_GROUP = re.compile(r"\b((?:super::)+)\{([^}]*)\}")
SUPER_PATH = re.compile(r"\b((?:super::)+)((?:[a-z_][a-z0-9_]*)(?:::[a-z_][a-z0-9_]*)*)")


def resolve_super(module, supers, path):
    """`super::…::path` written in `module`, as a path from the crate root (`None` above it)."""
    up = supers.count("super::")
    parts = module.split("::")
    if up > len(parts):
        return None
    return "::".join(parts[: len(parts) - up] + [path]).strip(":")


def crate_edges(src):
    edges = set()
    for dirpath, _, files in os.walk(src):
        for name in files:
            if not name.endswith(".rs"):
                continue
            path = os.path.join(dirpath, name)
            module = module_of(src, path)
            if not module:
                continue
            text = "".join(code_lines(path))
            targets = set(PATH.findall(text))
            for group in USE_GROUP.findall(text):
                for item in group.split(","):
                    item = item.strip().split("::")[0]
                    if re.fullmatch(r"[a-z_][a-z0-9_]*", item):
                        targets.add(item)
            for supers, path in SUPER_PATH.findall(text):
                target = resolve_super(module, supers, path)
                if target:
                    targets.add(target)
            for supers, group in SUPER_GROUP.findall(text):
                for item in group.split(","):
                    item = item.strip().split("::")[0]
                    if re.fullmatch(r"[a-z_][a-z0-9_]*", item) and item != "self":
                        target = resolve_super(module, supers, item)
                        if target:
                            targets.add(target)
            for target in targets:
                to, frm = node(module, target)
                if to and to != frm:
                    edges.add((frm, to))
    return edges


def circles(edges):
    graph = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    index, low, stack, on, found = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def main():
    show = "--graph" in sys.argv
    meta = json.loads(subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"],
        cwd=ROOT, check=True, capture_output=True, text=True).stdout)
    members = {p["name"]: p for p in meta["packages"]}
    bad = 0
    for name, package in sorted(members.items()):
        src = os.path.join(os.path.dirname(package["manifest_path"]), "src")
        if not os.path.isdir(src):
            continue
        edges = crate_edges(src)
        if show:
            for a, b in sorted(edges):
                print(f"{name}: {a} -> {b}")
        for component in circles(edges):
            print(f"{name}: circle among {', '.join(component)}")
            bad += 1
        mine = layer_of(name)
        for dep in package["dependencies"]:
            if dep["name"] not in members or dep.get("kind") not in (None, "normal"):
                continue
            theirs = layer_of(dep["name"])
            if mine is not None and theirs is not None and theirs > mine:
                print(f"{name} depends on {dep['name']}, a layer above it")
                bad += 1
    print(f"{bad} circle(s) or upward dependencies" if bad else "no circle, no upward dependency")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
