"""The docstrings of the numeric core: their examples run, and every public name has one.

Modules checked: every module of ``scdata.metrics``, ``scdata.grids``, ``scdata.occupancy``, ``scdata.camera``,
``scdata.fps`` and every module of ``scdata.models`` (those that need torch are skipped without
it). Two checks per module: ``doctest`` passes (``NORMALIZE_WHITESPACE | ELLIPSIS``), and every
public function defined there has a numpydoc docstring with a ``Parameters`` section when it
takes arguments and a ``Returns`` (or ``Yields``) section when it returns something; public
classes and their public methods have a docstring. The main entry points must carry an
``Examples`` section that doctest runs.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil
from types import ModuleType
from typing import Any

import pytest

import scdata.metrics
import scdata.models

#: Modules whose import needs torch (at module level).
NEEDS_TORCH = {"scdata.models.varley", "scdata.models.usn", "scdata.models.hypernet"}
#: Modules whose examples call torch.
EXAMPLES_NEED_TORCH = NEEDS_TORCH | {"scdata.models.tasks", "scdata.models.factory"}


def _submodules(pkg: ModuleType) -> list[str]:
    return sorted(
        f"{pkg.__name__}.{m.name}"
        for m in pkgutil.iter_modules(pkg.__path__)
        if not m.name.startswith("_")
    )


MODULES = [
    *_submodules(scdata.metrics),
    "scdata.grids",
    "scdata.occupancy",
    "scdata.camera",
    "scdata.fps",
    "scdata.docstrings",
    *_submodules(scdata.models),
]

#: Entry points whose docstring must hold a runnable example.
ENTRY_POINTS = [
    "scdata.metrics.voxels.jaccard",
    "scdata.metrics.points.chamfer_l1",
    "scdata.metrics.points.chamfer_l2",
    "scdata.metrics.points.fscore",
    "scdata.metrics.points.point_metrics",
    "scdata.grids.GridSpec",
    "scdata.grids.GridSpec.varley",
    "scdata.occupancy.pack_grid",
    "scdata.occupancy.binarize",
    "scdata.camera.backproject_depth",
    "scdata.camera.project_points",
    "scdata.fps.farthest_point_sample",
    "scdata.models.runtime.seeded_rng",
]

FLAGS = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS


def _import(name: str, *, examples: bool = False) -> ModuleType:
    if name in (EXAMPLES_NEED_TORCH if examples else NEEDS_TORCH):
        pytest.importorskip("torch")
    return importlib.import_module(name)


def _resolve(dotted: str) -> Any:
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name: str) -> None:
    mod = _import(name, examples=True)
    # A local runner, so that a failure's report names the example (pytest shows the output).
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    for test in finder.find(mod, name):
        runner.run(test)
    res = runner.summarize(verbose=False)
    assert res.failed == 0, f"{name}: {res.failed} of {res.attempted} examples failed (above)"


@pytest.mark.parametrize("dotted", ENTRY_POINTS)
def test_entry_points_have_examples(dotted: str) -> None:
    obj = _resolve(dotted)
    doc = inspect.getdoc(obj) or ""
    assert "Examples\n--------" in doc and ">>> " in doc, f"{dotted}: no Examples section"


def _own(mod: ModuleType) -> list[tuple[str, Any]]:
    """The public functions and classes defined in ``mod`` itself (not imported ones)."""
    return [
        (n, o)
        for n, o in vars(mod).items()
        if not n.startswith("_")
        and (inspect.isfunction(o) or inspect.isclass(o))
        and getattr(o, "__module__", None) == mod.__name__
    ]


def _has_own_doc(cls: type) -> bool:
    doc = cls.__dict__.get("__doc__")
    # a dataclass without a docstring gets one made from its signature: "Name(field: type, ...)"
    return bool(doc) and not doc.startswith(f"{cls.__name__}(")


def _function_problems(qualname: str, f: Any, *, sections: bool) -> list[str]:
    doc = inspect.getdoc(f)
    if not doc:
        return [f"{qualname}: no docstring"]
    if not sections:
        return []
    out = []
    sig = inspect.signature(f)
    params = [p for p in sig.parameters if p not in ("self", "cls")]
    if params and "Parameters\n----------" not in doc:
        out.append(f"{qualname}: no Parameters section")
    returns = sig.return_annotation not in ("None", None, inspect.Signature.empty)
    if returns and not any(s in doc for s in ("Returns\n-------", "Yields\n------")):
        out.append(f"{qualname}: no Returns section")
    return out


def _method_functions(cls: type) -> list[tuple[str, Any]]:
    out = []
    for n, v in cls.__dict__.items():
        if n.startswith("_"):
            continue
        if isinstance(v, staticmethod | classmethod):
            v = v.__func__
        elif isinstance(v, property):
            v = v.fget
        elif hasattr(v, "func") and type(v).__name__ == "cached_property":
            v = v.func
        if inspect.isfunction(v):
            out.append((n, v))
    return out


@pytest.mark.parametrize("name", MODULES)
def test_public_names_documented(name: str) -> None:
    mod = _import(name)
    problems: list[str] = []
    assert inspect.getdoc(mod), f"{name}: no module docstring"
    for n, obj in _own(mod):
        if inspect.isclass(obj):
            if not _has_own_doc(obj):
                problems.append(f"{n}: no class docstring")
            for m, f in _method_functions(obj):
                problems += _function_problems(f"{n}.{m}", f, sections=False)
        else:
            problems += _function_problems(n, obj, sections=True)
    assert not problems, f"{name}:\n  " + "\n  ".join(problems)


def test_the_checks_can_fail() -> None:
    """The two checks above catch what they are meant to (a planted bad docstring)."""

    def f(x: int) -> int:
        """Twice ``x``.

        >>> f(2)
        5
        """
        return 2 * x

    assert _function_problems("f", f, sections=True) == [
        "f: no Parameters section",
        "f: no Returns section",
    ]
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    for test in doctest.DocTestFinder().find(f, "f", globs={"f": f}):
        runner.run(test, out=lambda s: None)
    assert runner.summarize(verbose=False).failed == 1


def _placeholder_owners() -> list[tuple[str, str, bool]]:
    """(file:line, name, decorated with fill_doc) of every definition in scdata/ whose
    docstring holds a ``%(key)s`` placeholder (read from the source: nothing imported)."""
    import ast
    import re
    from pathlib import Path

    root = Path(scdata.metrics.__file__).parents[1]
    out = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                continue
            doc = ast.get_docstring(node, clean=False) or ""
            if not re.search(r"^\s*%\(\w+\)s\s*$", doc, re.M):
                continue
            names = {
                d.id if isinstance(d, ast.Name) else getattr(d, "attr", "")
                for d in node.decorator_list
            }
            out.append((f"{path.relative_to(root)}:{node.lineno}", node.name, "fill_doc" in names))
    return out


def test_every_docstring_placeholder_is_filled() -> None:
    """A ``%(key)s`` line is shared text (scdata.docstrings): its definition must carry
    ``@fill_doc``, else help() would show the placeholder; the filled text has none left."""
    owners = _placeholder_owners()
    assert len(owners) >= 10  # the metrics' shared parameters (the scan does find them)
    assert not [o for o in owners if not o[2]], [o for o in owners if not o[2]]
    from scdata.metrics import points, stats

    for f, text in (
        (points.chamfer_l1, "pred : array_like"),
        (points.fscore, "pred : array_like"),
        (stats.summarize, "n_boot : int"),
    ):
        doc = f.__doc__ or ""
        assert "%(" not in doc and text in doc, f.__name__


def test_fill_docstring_indents_and_refuses_what_it_cannot_fill() -> None:
    from scdata.docstrings import DOCS, fill_doc, fill_docstring

    doc = "Summary.\n\n        Raises\n        ------\n        %(raises_cloud)s\n        "
    filled = fill_docstring(doc)
    want = "\n".join("        " + x for x in DOCS["raises_cloud"].split("\n"))
    assert filled == "Summary.\n\n        Raises\n        ------\n" + want + "\n        "
    assert fill_docstring("95% of %d points, no placeholder") == "95% of %d points, no placeholder"
    with pytest.raises(KeyError, match=r"mod\.f: no shared docstring text 'nope'"):
        fill_docstring("    %(nope)s", "mod.f")
    with pytest.raises(ValueError, match="must stand alone on its line"):
        fill_docstring("    see %(raises_cloud)s here")

    def g() -> None:
        pass

    g.__doc__ = None  # python -OO strips docstrings: left alone
    assert fill_doc(g) is g and g.__doc__ is None
