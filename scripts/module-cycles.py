#!/usr/bin/env python3
"""Module circles in the workspace's crates (issue 18): which sibling modules use each other.

For every library crate under crates/ (and tests/src), the module tree is read from the files
(lib.rs, foo.rs, foo/mod.rs, foo/bar.rs). Every path a module names through `use` or inline
(`crate::a::b`, `super::a`, `self::a`, and `a::b` where `a` was imported) is resolved to the
module that defines the item, following `pub use` re-exports. A use of module D by module M
becomes an edge between the two children of their lowest common ancestor that contain M and D
(a module using its own ancestor or descendant is not a circle: it contains it or is in it).
A circle is a strongly connected set of two or more such modules. Test modules
(`#[cfg(test)] mod tests`) are left out: they import their parent by design.

Crate circles cannot exist (cargo refuses them). Exit 1 if any module circle is found, listing
each with the uses that make it; 0 otherwise. Standard library only, so CI runs it as is:

    python3 scripts/module-cycles.py            # every crate
    python3 scripts/module-cycles.py --verbose  # also the edges per crate
    python3 scripts/module-cycles.py OTHER_CHECKOUT
"""
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ITEM = re.compile(
    r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:unsafe\s+)?(?:async\s+)?"
    r"(struct|enum|fn|const|static|trait|type|union|macro_rules!)\s+(\w+)",
    re.M,
)
USE = re.compile(r"^\s*(pub(?:\([^)]*\))?\s+)?use\s+([^;]+);", re.M)
INLINE = re.compile(r"\b(crate|super|self)((?:::\w+)+)")


def strip(text):
    """The code without comments, string literals and test modules."""
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    m = re.search(r"^#\[cfg\(test\)\]\s*\n\s*mod\s+\w+\s*\{", text, re.M)
    return text[: m.start()] if m else text


def expand(tree):
    """`a::{b, c::{d, self}}` -> [a::b, a::c::d, a::c]; `x as y` -> (x path, y name)."""
    tree = re.sub(r"\s+", "", tree)
    m = re.match(r"^(.*?)\{(.*)\}$", tree)
    if not m:
        return [(tree.split("::"), None)]
    prefix = [p for p in m.group(1).split("::") if p]
    inner, depth, cur, out = m.group(2), 0, "", []
    for ch in inner:
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    if cur:
        out.append(cur)
    res = []
    for o in out:
        for parts, alias in expand(o):
            if parts == ["self"]:
                res.append((prefix, alias))
            else:
                res.append((prefix + parts, alias))
    return res


class Crate:
    def __init__(self, src, root="lib.rs"):
        self.src = src
        self.files = {}  # module path tuple -> file
        self.walk((), os.path.join(src, root), src)
        self.defs = {}  # module -> set of item names
        self.reexports = {}  # module -> {name: absolute path}
        self.imports = {}  # module -> {name: absolute path}
        self.refs = {}  # module -> list of absolute paths
        for mod, path in self.files.items():
            self.read(mod, path)

    def walk(self, mod, path, folder):
        self.files[mod] = path
        text = strip(open(path).read())
        for m in re.finditer(r"^\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;", text, re.M):
            name = m.group(1)
            for cand in (os.path.join(folder, name + ".rs"), os.path.join(folder, name, "mod.rs")):
                if os.path.exists(cand):
                    self.walk(mod + (name,), cand, os.path.join(folder, name))
                    break

    def absolute(self, mod, parts):
        if not parts:
            return None
        if parts[0] == "crate":
            return list(parts[1:])
        base = list(mod)
        i = 0
        while i < len(parts) and parts[i] in ("super", "self"):
            if parts[i] == "super":
                if not base:
                    return None
                base.pop()
            i += 1
        if i > 0:
            return base + list(parts[i:])
        return None

    def read(self, mod, path):
        text = strip(open(path).read())
        self.defs[mod] = {m.group(2) for m in ITEM.finditer(text)}
        self.reexports[mod], self.imports[mod], refs = {}, {}, []
        for m in USE.finditer(text):
            for parts, _ in expand(m.group(2)):
                if parts and parts[-1] == "*":
                    parts = parts[:-1]
                name = parts[-1] if parts else None
                absolute = self.absolute(mod, parts)
                if absolute is None and parts and parts[0] in self.child_names(mod):
                    absolute = list(mod) + list(parts)
                if absolute is None:
                    continue  # an external crate
                refs.append(absolute)
                # Any `use` binds the name in this module: a child reaches it as `super::name`.
                self.imports[mod][name] = absolute
                self.reexports[mod][name] = absolute
        for m in INLINE.finditer(text):
            parts = [m.group(1)] + m.group(2).strip(":").split("::")
            absolute = self.absolute(mod, parts)
            if absolute:
                refs.append(absolute)
        for m in re.finditer(r"\b(\w+)::(\w+)", text):
            head = m.group(1)
            if head in self.imports[mod]:
                refs.append(self.imports[mod][head] + [m.group(2)])
        self.refs[mod] = refs

    def child_names(self, mod):
        return {m[-1] for m in self.files if len(m) == len(mod) + 1 and m[: len(mod)] == mod}

    def resolve(self, path, seen=None):
        """The module defining the item at `path` (or the module `path` names)."""
        seen = seen or set()
        key = tuple(path)
        if key in seen:
            return None
        seen.add(key)
        mod = ()
        for i, seg in enumerate(path):
            if mod + (seg,) in self.files:
                mod = mod + (seg,)
                continue
            if seg in self.reexports.get(mod, {}):
                target = self.reexports[mod][seg] + list(path[i + 1:])
                found = self.resolve(target, seen)
                return found if found is not None else mod
            return mod
        return mod


def lift(user, used):
    """The pair of sibling modules (children of the common ancestor) the use runs between."""
    n = 0
    while n < min(len(user), len(used)) and user[n] == used[n]:
        n += 1
    if n == len(user) or n == len(used):
        return None  # ancestor or descendant
    return user[: n + 1], used[: n + 1]


def cycles(edges):
    graph = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def main():
    verbose = "--verbose" in sys.argv
    root = ROOT
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if args:
        root = os.path.abspath(args[0])  # another checkout, e.g. to show the scan finds circles
    srcs = []
    for folder in sorted(os.listdir(os.path.join(root, "crates"))) + [".."]:
        src = os.path.normpath(os.path.join(root, "crates", folder, "src"))
        if folder == "..":
            src = os.path.join(root, "tests", "src")
        for file in ("lib.rs", "main.rs"):  # the library, and a binary's own module tree
            if os.path.exists(os.path.join(src, file)):
                srcs.append((src, file))
    found = 0
    for src, file in srcs:
        crate = Crate(src, file)
        name = os.path.basename(os.path.dirname(src)) + ("" if file == "lib.rs" else " (bin)")
        edges = {}
        for mod, refs in crate.refs.items():
            for path in refs:
                target = crate.resolve(path)
                if target is None:
                    continue
                pair = lift(mod, target)
                if pair:
                    edges.setdefault(pair, set()).add("::".join(mod) + " -> " + "::".join(path))
        show = lambda m: "::".join(m) or "crate"
        if verbose:
            for (a, b), why in sorted(edges.items()):
                print(f"{name}: {show(a)} -> {show(b)}  ({sorted(why)[0]})")
        for comp in cycles(edges):
            found += 1
            print(f"{name}: module circle: {' <-> '.join(show(m) for m in comp)}")
            for (a, b), why in sorted(edges.items()):
                if a in comp and b in comp:
                    print(f"    {show(a)} -> {show(b)}: {', '.join(sorted(why)[:3])}")
        print(f"{name}: {len(crate.files)} modules, {len(edges)} sibling uses")
    if found:
        print(f"{found} module circle(s)")
        return 1
    print("no module circle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
