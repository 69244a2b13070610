#!/usr/bin/env python3
"""Prints which top-level module of the library imports which (`crate::X` outside test
modules) and the import circles among them: the measured side of docs/architecture.md.

Usage: python3 tools/imports.py [src]
"""

import collections
import os
import re
import sys


def graph(src):
    deps = collections.defaultdict(set)
    for root, _, files in os.walk(src):
        for name in files:
            if not name.endswith(".rs"):
                continue
            rel = os.path.relpath(os.path.join(root, name), src)
            top = rel.split(os.sep)[0].removesuffix(".rs")
            # A module's tests in a file of their own (`#[cfg(test)] mod tests;`) are not the
            # library either.
            if top in ("cli", "main", "lib") or name == "tests.rs":
                continue
            text = open(os.path.join(root, name)).read()
            # A file's test module (its last item by the house's layout) is not the library.
            found = re.search(r"#\[cfg\(test\)\]\s*(#\[[^\]]*\]\s*)*mod \w+", text)
            text = text if found is None else text[:found.start()]
            code = "\n".join(line.split("//")[0] for line in text.splitlines())
            for used in re.findall(r"crate::([a-z_0-9]+)", code):
                if used != top:
                    deps[top].add(used)
    return deps


def circles(deps):
    """Each pair of modules that reach each other, once."""
    def reach(a):
        seen, stack = set(), [a]
        while stack:
            for b in deps.get(stack.pop(), ()):
                if b not in seen:
                    seen.add(b)
                    stack.append(b)
        return seen
    reached = {m: reach(m) for m in deps}
    return sorted({tuple(sorted((a, b))) for a in deps for b in reached[a]
                   if a != b and a in reached.get(b, ())})


def main():
    deps = graph(sys.argv[1] if len(sys.argv) > 1 else "src")
    for m in sorted(deps):
        print(f"{m} -> {' '.join(sorted(deps[m]))}")
    found = circles(deps)
    print(f"\n{len(found)} pairs of modules in a circle:")
    for a, b in found:
        print(f"  {a} <-> {b}")


if __name__ == "__main__":
    main()
