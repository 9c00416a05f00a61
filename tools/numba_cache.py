"""Drop the compiled-kernel caches whose sources changed, and only those.

    python tools/numba_cache.py STAMP_FILE

numba keys a cached kernel by its own file's time stamp, so it misses a change
in another file whose compiled functions the kernel calls (they are compiled
into it).  For each module of the package, this hashes its source together
with the sources of every package module it imports, directly or not; where
that hash differs from the one in STAMP_FILE, the module's cache files
(__pycache__/<module>.*.nbi, .nbc) are deleted.  Unchanged kernels keep their
caches, so a pull that touches one kernel recompiles that one.
"""

from __future__ import annotations

import ast
import glob
import hashlib
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("steering", "maps", "planner")  # where the compiled kernels are


def modules() -> dict[str, str]:
    """wheelplan.* module name -> its file, for the packages with kernels."""
    out = {}
    for pkg in PACKAGES:
        for path in glob.glob(os.path.join(ROOT, pkg, "**", "*.py"), recursive=True):
            rel = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".")
            out["wheelplan." + rel.removesuffix(".__init__")] = path
    return out


def imports(path: str, known: dict[str, str]) -> set[str]:
    """The package modules ``path`` imports (a package import counts as its __init__)."""
    found = set()
    for node in ast.walk(ast.parse(open(path, encoding="utf-8").read(), path)):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        found.update(n for n in names if n in known)
    return found


def hashes() -> dict[str, str]:
    known = modules()
    deps = {m: imports(p, known) for m, p in known.items()}
    out = {}
    for m, path in known.items():
        seen, todo = set(), [m]
        while todo:
            n = todo.pop()
            if n not in seen:
                seen.add(n)
                todo.extend(deps[n])
        h = hashlib.sha256()
        for n in sorted(seen):
            h.update(n.encode() + b"\0" + open(known[n], "rb").read())
        out[path] = h.hexdigest()
    return out


def main() -> int:
    stamp = sys.argv[1]
    try:
        old = json.load(open(stamp))
    except (OSError, ValueError):
        old = {}
    new = hashes()
    dropped = 0
    for path, h in new.items():
        if old.get(os.path.relpath(path, ROOT)) != h:
            stem = os.path.splitext(os.path.basename(path))[0]
            for f in glob.glob(os.path.join(os.path.dirname(path), "__pycache__", f"{stem}.*.nb[ic]")):
                os.remove(f)
                dropped += 1
    json.dump({os.path.relpath(p, ROOT): h for p, h in new.items()}, open(stamp, "w"), indent=0, sort_keys=True)
    if dropped:
        print(f"dropped {dropped} compiled-kernel cache files whose sources changed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
