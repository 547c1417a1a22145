#!/usr/bin/env python3
"""Fails when the files of one crate import each other in a circle.

For every workspace crate, each file under `src/` (but lib.rs and the
binaries) is a node; an edge A -> B is any `crate::…`, `super::…` or
`self::…` path in A, outside its `#[cfg(test)]` module, whose longest
module prefix is B (`use crate::{a, b}` counts as both; comments and doc
links do not). A cycle of two or
more files is printed and the exit status is 1. Used by `.ci/run`
(issue 21: "no file-level import cycle inside any crate").
"""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
PATH = re.compile(r"\b(crate|super|self)((?:::[a-z_][a-z0-9_]*)+)")


def crate_modules(src):
    """module path (a tuple: ('serve', 'api')) -> file; lib.rs, main.rs and
    binaries are roots, not nodes."""
    files = {}
    for f in sorted(src.rglob("*.rs")):
        rel = f.relative_to(src)
        if rel.parts[0] == "bin" or rel.parts == ("lib.rs",) or rel.parts == ("main.rs",):
            continue
        parts = rel.with_suffix("").parts
        if parts[-1] == "mod":
            parts = parts[:-1]
        files[parts] = f
    return files


GROUP = re.compile(r"\b(crate|super|self)((?:::[a-z_][a-z0-9_]*)*)::\{([^{}]*)\}")


def code(text):
    """The text before the file's `#[cfg(test)]` module, without comments
    (doc links are not imports), `use a::{b, c}` spread into one path each."""
    m = re.search(r"#\[cfg\(test\)\]\s*mod\s+\w+", text)
    text = text[: m.start()] if m else text
    text = re.sub(r"//[^\n]*", "", text)
    return GROUP.sub(
        lambda g: " ".join(f"{g[1]}{g[2]}::{p.strip()}" for p in g[3].split(",") if p.strip()),
        text,
    )


def edges(name, path, modules):
    """The modules file `name` refers to: the longest module prefix of each
    `crate::…`, `super::…` or `self::…` path."""
    is_dir = path.name == "mod.rs"
    out = set()
    for kind, rest in PATH.findall(code(path.read_text())):
        idents = tuple(rest.split("::")[1:])
        if kind == "crate":
            base = ()
        elif kind == "self":
            base = name if is_dir else name[:-1]
        else:
            base = name[:-1] if is_dir else name[:-2]
        full = base + idents
        for k in range(len(full), 0, -1):
            if full[:k] in modules:
                if full[:k] != name:
                    out.add(full[:k])
                break
    return out


def cycles(graph):
    found, state, stack = [], {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                found.append(stack[stack.index(m):] + [m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
    return found


def main():
    bad = 0
    crates = [p.parent for p in ROOT.glob("*/Cargo.toml") if (p.parent / "src").is_dir()]
    crates += [p.parent for p in ROOT.glob("fuzz/Cargo.toml")]
    for crate in sorted(crates):
        modules = crate_modules(crate / "src")
        graph = {name: edges(name, path, modules) for name, path in modules.items()}
        for c in cycles(graph):
            bad += 1
            print(f"{crate.name}: import cycle {' -> '.join('::'.join(m) for m in c)}")
    if bad:
        sys.exit(1)
    print(f"no file-level import cycle in {len(crates)} crates")


if __name__ == "__main__":
    main()
