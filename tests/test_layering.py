"""The layers of scdata: no import runs back up, no cycle anywhere, no private name shared.

Layers, bottom up (``LAYERS``): core (camera, views, grids, occupancy, mesh, shard,
shard_schema, shard_chunks, completion, completions, jobs, chunks, parallel, locking, fps,
groundtruth, objects, fetch, h5files, limits, voxelize, kernels, reconstruction) -> stages (render, splits, metrics: independent siblings) ->
models (the trainable networks and their training engine) -> adapters -> report -> runs of their
own that consume completions (grasp, export, zoo, recipes) -> runs (score, compare, bench, demo:
bench sits above grasp) -> cli.

Checks, all static (every ``import`` statement, module level and inside functions, lazy ones
included; ``if TYPE_CHECKING:`` blocks excepted) but the last:

- every import points at the same layer or below, never sideways between the stages;
- the import graph has no cycle, neither between modules nor between the top-level packages
  (a cycle of lazy imports is still a cycle: it only hides the knot from the interpreter);
- no module imports another module's private (``_name``) definition: what two modules share is
  public and documented (a private *module* may be imported by its own package);
- importing each layer in turn, bottom up, in a fresh interpreter loads no module above it.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "scdata"

CORE = 0
STAGES = 1
MODELS = 2
ADAPTERS = 3
REPORT = 4
CONSUMERS = 5
RUNS = 6
CLI = 7
NAMES = {
    CORE: "core",
    STAGES: "render/splits/metrics",
    MODELS: "models",
    ADAPTERS: "adapters",
    REPORT: "report",
    CONSUMERS: "grasp/export/zoo/recipes",
    RUNS: "runs",
    CLI: "cli",
}

#: Layer of each top-level name under scdata (modules and packages).
LAYERS: dict[str, int] = {
    **dict.fromkeys(
        (
            "__init__",
            "camera",
            "views",
            "grids",
            "mesh",
            "shard",
            "shard_schema",
            "shard_chunks",
            "completion",
            "completions",
            "jobs",
            "chunks",
            "parallel",
            "locking",
            "fps",
            "groundtruth",
            "objects",
            "fetch",
            "normalize",
            "h5files",
            "limits",
            "voxelize",
            "kernels",
            "numba_kernels",
            "occupancy",
            "reconstruction",
            "bounds",
            "docstrings",
        ),
        CORE,
    ),
    "render": STAGES,
    "splits": STAGES,
    "metrics": STAGES,
    "models": MODELS,  # Varley, USN, the hypernetwork, and the engine that trains them
    "adapters": ADAPTERS,
    "report": REPORT,
    # runs of their own that consume completions, below the runs that drive them
    "grasp": CONSUMERS,
    "export": CONSUMERS,
    "zoo": CONSUMERS,
    "recipes": CONSUMERS,
    "runs": RUNS,
    "cli": CLI,
    "__main__": CLI,  # ``python -m scdata``: the CLI
}
#: Packages of one layer that must not import each other (siblings stay independent).
INDEPENDENT = {"render", "splits", "metrics"}


@dataclass(frozen=True)
class Import:
    line: int
    module: str  # the scdata module (or package) imported, resolved to a file under root
    names: tuple[str, ...]  # ``from m import a, b``: the names taken (empty for ``import m``)


def top(module: str) -> str | None:
    """``scdata.x.y`` -> ``x`` (``scdata`` itself -> ``__init__``); None for other packages."""
    parts = module.split(".")
    if parts[0] != "scdata":
        return None
    return parts[1] if len(parts) > 1 else "__init__"


def layer_of(name: str) -> int:
    # a new top-level module or package must be placed in LAYERS (and in docs/ARCHITECTURE.md)
    assert name in LAYERS, f"scdata.{name} is in no layer: add it to LAYERS in {__file__}"
    return LAYERS[name]


def module_name(path: Path, root: Path = ROOT) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules(root: Path = ROOT) -> dict[str, Path]:
    """Every module under ``root`` by its dotted name (a package by its ``__init__.py``)."""
    return {module_name(f, root): f for f in sorted(root.rglob("*.py"))}


def is_lazy_facade(path: Path, root: Path = ROOT) -> bool:
    """``scdata/__init__.py``'s ``__getattr__`` facade imports on use only, never at import."""
    return path == root / "__init__.py" and "__getattr__" in path.read_text(encoding="utf-8")


def imports_of(path: Path, root: Path = ROOT) -> list[Import]:
    """Every import of an scdata module in ``path``, relative imports resolved, a
    ``from package import submodule`` resolved to the submodule."""
    known = modules(root)
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    me = module_name(path, root)
    pkg = me if path.name == "__init__.py" else me.rpartition(".")[0]
    typing_only = {  # ``if TYPE_CHECKING:`` blocks run for type checkers only
        id(n)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and getattr(block.test, "id", "") == "TYPE_CHECKING"
        for stmt in block.body
        for n in ast.walk(stmt)
    }

    def resolve(mod: str) -> str | None:
        while mod and mod not in known:
            mod = mod.rpartition(".")[0]
        return mod or None

    out: list[Import] = []
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            for a in node.names:
                if top(a.name) is not None and (m := resolve(a.name)):
                    out.append(Import(node.lineno, m, ()))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if top(mod) is None:
                continue
            plain: list[str] = []
            for a in node.names:
                if f"{mod}.{a.name}" in known:  # ``from scdata.metrics import points``
                    out.append(Import(node.lineno, f"{mod}.{a.name}", ()))
                else:
                    plain.append(a.name)
            if plain and (m := resolve(mod)):
                out.append(Import(node.lineno, m, tuple(plain)))
    return out


def graph(root: Path = ROOT) -> dict[str, dict[str, int]]:
    """``graph[a][b]`` = the first line of ``a`` that imports ``b`` (modules under root)."""
    g: dict[str, dict[str, int]] = {}
    for name, f in modules(root).items():
        edges = g.setdefault(name, {})
        if is_lazy_facade(f, root):
            continue
        for imp in imports_of(f, root):
            if imp.module != name:
                edges.setdefault(imp.module, imp.line)
    return g


def cycles(g: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan's algorithm, iterative),
    each sorted; a self-loop is not reported (``graph`` drops them)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in sorted(g):
        if start in index:
            continue
        work = [(start, iter(sorted(g[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in g:
                    continue
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(g[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on_stack.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return sorted(found)


def package_graph(g: dict[str, dict[str, int]]) -> dict[str, dict[str, int]]:
    """The module graph folded onto the top-level names (``scdata.runs.bench`` -> ``runs``)."""
    out: dict[str, dict[str, int]] = {}
    for a, edges in g.items():
        ta = top(a) or "__init__"
        row = out.setdefault(ta, {})
        for b, line in edges.items():
            tb = top(b) or "__init__"
            if tb != ta:
                row.setdefault(tb, line)
    return out


def describe(g: dict[str, dict[str, int]], comp: list[str]) -> str:
    members = set(comp)
    links = [f"{a} -> {b} (line {g[a][b]})" for a in comp for b in sorted(g[a]) if b in members]
    return "cycle of " + ", ".join(comp) + ":\n    " + "\n    ".join(links)


def violations(root: Path = ROOT) -> list[str]:
    """Every import under ``root`` (a ``scdata`` folder) that runs up a layer or sideways
    between independent sibling packages."""
    bad: list[str] = []
    for f in sorted(root.rglob("*.py")):
        if is_lazy_facade(f, root):
            continue
        src = top(module_name(f, root)) or "__init__"
        src_layer = layer_of(src)
        for imp in imports_of(f, root):
            dst = top(imp.module) or "__init__"
            if dst == src:
                continue
            dst_layer = layer_of(dst)
            where = f"{f.relative_to(root.parent)}:{imp.line} imports {imp.module}"
            if dst_layer > src_layer:
                bad.append(f"{where} ({NAMES[src_layer]} -> {NAMES[dst_layer]}: upward)")
            elif dst_layer == src_layer and src in INDEPENDENT and dst in INDEPENDENT:
                bad.append(f"{where} (sibling packages of one layer)")
    return bad


def private_imports(root: Path = ROOT) -> list[str]:
    """Every ``from scdata.x import _name`` taking a private name from another module (a
    private module of one's own package, ``from scdata.metrics import _nn_jit``, is allowed)."""
    bad: list[str] = []
    for f in sorted(root.rglob("*.py")):
        me = module_name(f, root)
        for imp in imports_of(f, root):
            leaf = imp.module.rpartition(".")[2]
            if leaf.startswith("_") and not leaf.startswith("__"):
                own_pkg = me if f.name == "__init__.py" else me.rpartition(".")[0]
                if imp.module.rpartition(".")[0] != own_pkg:
                    bad.append(f"{f.relative_to(root.parent)}:{imp.line} imports {imp.module}")
            for n in imp.names:
                if n.startswith("_") and not n.startswith("__") and imp.module != me:
                    where = f"{f.relative_to(root.parent)}:{imp.line}"
                    bad.append(f"{where} imports private {n} from {imp.module}")
    return bad


def test_every_import_points_down() -> None:
    assert len(list(ROOT.rglob("*.py"))) > 40
    bad = violations()
    assert not bad, "imports that run back up the layers:\n" + "\n".join(bad)


def test_no_import_cycle_between_modules() -> None:
    g = graph()
    assert len(g) > 40 and sum(map(len, g.values())) > 100
    found = cycles(g)
    assert not found, "import cycles:\n" + "\n".join(describe(g, c) for c in found)


def test_no_import_cycle_between_packages() -> None:
    pg = package_graph(graph())
    found = cycles(pg)
    assert not found, "import cycles between packages:\n" + "\n".join(
        describe(pg, c) for c in found
    )


def test_no_private_name_imported_across_modules() -> None:
    bad = private_imports()
    assert not bad, "private names shared between modules:\n" + "\n".join(bad)


def _tree(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = root / "scdata" / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    return root / "scdata"


def test_the_static_check_finds_upward_and_sideways_imports(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "__init__.py": "from scdata.metrics import x\n",
            "metrics/__init__.py": "",
            "runs/__init__.py": "",
            "runs/score.py": "",
            "render/__init__.py": "",
            "render/pipeline.py": "",
            "metrics/bad.py": (
                "import numpy\nfrom scdata.metrics import y\n"
                "def f():\n    from scdata.runs.score import score_split\n"
                "from . import z\nfrom ..render import pipeline\n"
            ),
        },
    )
    bad = violations(root)
    assert any("bad.py:4 imports scdata.runs.score" in b and "upward" in b for b in bad), bad
    assert any("bad.py:6 imports scdata.render.pipeline" in b and "sibling" in b for b in bad), bad
    assert any("__init__.py:1 imports scdata.metrics" in b for b in bad), bad
    assert len(bad) == 3, bad


def test_the_cycle_check_finds_a_planted_cycle(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "__init__.py": "",
            "a.py": "from scdata.b import f\n",
            "b.py": "def f():\n    from scdata.c import g\n",  # lazy: still an edge
            "c.py": "import scdata.a\n",
            "d.py": "from scdata import a\n",  # into the cycle, not part of it
            "p/__init__.py": "from scdata.p.m import h\n",
            "p/m.py": "from scdata.p import k\n",  # a module importing its package's facade
            "q/__init__.py": "",
            "q/n.py": "from scdata.r.o import x\n",
            "r/__init__.py": "",
            "r/o.py": "def x():\n    from scdata.q.n import y\n",
        },
    )
    g = graph(root)
    found = cycles(g)
    assert ["scdata.a", "scdata.b", "scdata.c"] in found, found
    assert ["scdata.p", "scdata.p.m"] in found, found
    assert ["scdata.q.n", "scdata.r.o"] in found, found
    assert len(found) == 3, found
    assert "scdata.b -> scdata.c (line 2)" in describe(g, found[0])
    assert cycles(package_graph(g)) == [["a", "b", "c"], ["q", "r"]]
    # and nothing in a tree without one
    (root / "c.py").write_text("import numpy\n", encoding="utf-8")
    (root / "p" / "m.py").write_text("k = 1\n", encoding="utf-8")
    (root / "r" / "o.py").write_text("x = 1\n", encoding="utf-8")
    assert cycles(graph(root)) == []


def test_the_private_name_check(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "__init__.py": "",
            "m/__init__.py": "from scdata.m._jit import kernel\n",  # own private module: fine
            "m/_jit.py": "def kernel(): ...\n",
            "m/a.py": "def _helper(): ...\nfrom scdata.m.a import _helper as h\n",  # itself
            "m/b.py": "from scdata.m.a import _helper as h, public\n",
            "n.py": "from scdata.m import _jit\nfrom scdata.m.a import public as _alias\n",
        },
    )
    bad = private_imports(root)
    assert bad == [
        "scdata/m/b.py:1 imports private _helper from scdata.m.a",
        "scdata/n.py:1 imports scdata.m._jit",
    ], bad


_PROBE = r"""
import importlib, json, pkgutil, sys
layers = json.loads(sys.argv[1])
names = sorted(layers, key=lambda n: layers[n])
def top(m):
    p = m.split(".")
    return None if p[0] != "scdata" else (p[1] if len(p) > 1 else "__init__")
report = []
for level in sorted(set(layers.values())):
    for name in [n for n in names if layers[n] == level]:
        if name in ("__init__", "__main__"):
            continue
        mod = importlib.import_module(f"scdata.{name}")
        if hasattr(mod, "__path__"):
            for info in pkgutil.walk_packages(mod.__path__, f"scdata.{name}."):
                try:
                    importlib.import_module(info.name)
                except ImportError as e:  # an optional dependency (torch, ...) is missing
                    if "scdata" in str(e):
                        raise
    above = sorted(m for m in sys.modules
                   if top(m) in layers and layers[top(m)] > level)
    report.append([level, above])
print(json.dumps(report))
"""


def test_importing_a_layer_loads_nothing_above_it() -> None:
    layers = {k: v for k, v in LAYERS.items() if (ROOT / k).is_dir() or (ROOT / f"{k}.py").exists()}
    r = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(layers)],
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    report = json.loads(r.stdout.strip().splitlines()[-1])
    assert [lv for lv, _ in report] == sorted(set(layers.values()))
    for level, above in report:
        assert not above, f"importing {NAMES[level]} loaded modules above it: {above}"
