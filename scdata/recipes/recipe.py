"""A recipe: one declarative YAML file that pins a whole dataset (see docs/RECIPES.md).

.. code-block:: yaml

    format: scdata-recipe
    version: 1
    name: my-data
    description: what it is
    mirrors: {ycb: https://ycb-benchmarks.s3.amazonaws.com}   # {ycb} in urls; --mirror overrides
    objects:
      - {name: mug, builtin: mug}                              # a built-in object
      - name: 006_mustard_bottle                               # a downloaded mesh
        url: "{ycb}/data/google/006_mustard_bottle_google_16k.tgz"
        sha256: 0f3c...                                        # or: unpinned
        member: 006_mustard_bottle/google_16k/nontextured.ply  # the mesh inside the archive
        source: ycb
    unavailable: [{name: cheerios_14oz, reason: no YCB id}]   # listed, not buildable: stated
    render: {views: every:12, renderer: auto, seed: 0, conventions: [varley, hyperpcr], ...}
    splits:
      default: {seed: 0, holdout_fraction: 0.25, train_view_fraction: 0.8, n_val_objects: 4}
      usn: {list: builtin:usn_default_train_test_split.yaml, groups: [ycb_objects],
            as_published: true}

A recipe's hash (:attr:`Recipe.sha256`) is the SHA-256 of its canonical JSON (sorted keys), so
comments and layout do not change it. Every name a recipe gives is data, never a path: object
names are checked, archive members must be relative and ``..``-free, URLs http(s) only.
"""

from __future__ import annotations

import hashlib
import json
import os
import posixpath
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

RECIPE_FORMAT = "scdata-recipe"
RECIPE_VERSION = 1
UNPINNED = "unpinned"
#: Limits on what a recipe may declare.
MAX_RECIPE_BYTES = 4 << 20
MAX_OBJECTS = 100_000
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,199}$")
_SHA = re.compile(r"^[0-9a-f]{64}$")
_TOP_KEYS = {
    "format",
    "version",
    "name",
    "description",
    "mirrors",
    "objects",
    "unavailable",
    "render",
    "splits",
}
_OBJECT_KEYS = {"name", "builtin", "url", "sha256", "member", "source", "bytes", "note"}
_RENDER_KEYS = {
    "views",
    "renderer",
    "seed",
    "conventions",
    "noise",
    "n_surface_points",
    "occupancy_resolution",
    "grid_resolution",
    "load",
}
_SPLIT_KEYS = {
    "seed",
    "holdout_fraction",
    "train_view_fraction",
    "n_val_objects",
    "apply_varley_filter",
    "allow_duplicates",
    "list",
    "groups",
    "as_published",
    "correct",
    "note",
}
BUILTIN_PREFIX = "builtin:"


class RecipeError(ValueError):
    """A recipe is malformed, or cannot be built; the message names the file and key."""


@dataclass(frozen=True)
class ObjectSpec:
    """One object of a recipe: a built-in object, or a mesh file at a URL (maybe in an archive)."""

    name: str
    builtin: str | None = None
    url: str | None = None
    #: 64 hex digits, or :data:`UNPINNED` (the first download's hash is recorded and checked).
    sha256: str | None = None
    #: For an archive: the mesh file inside it (its folder is extracted, for materials).
    member: str | None = None
    source: str = "custom"
    #: Declared download size (for ``scdata build --list``), when known.
    bytes: int | None = None

    @property
    def pinned(self) -> bool:
        return self.url is None or (self.sha256 is not None and self.sha256 != UNPINNED)


@dataclass(frozen=True)
class SplitSpec:
    """One split folder of a recipe: the :class:`~scdata.splits.SplitConfig` fields plus the list."""

    name: str
    config: dict[str, Any]
    #: A list file: ``builtin:<file>`` (shipped with scdata) or a path relative to the recipe.
    list: str | None = None
    #: Only these top-level groups of a grouped YAML list (e.g. ``ycb_objects``).
    groups: tuple[str, ...] = ()
    #: Apply :func:`scdata.splits.defects.correct_lists` (duplicates once, leaks out of training).
    correct: bool = False


@dataclass(frozen=True)
class Recipe:
    name: str
    description: str
    objects: tuple[ObjectSpec, ...]
    render: dict[str, Any]
    splits: tuple[SplitSpec, ...]
    #: The recipe as read (canonical form hashed into :attr:`sha256`).
    data: dict[str, Any] = field(repr=False)
    sha256: str = ""
    #: Where it was read from: a file path, or ``builtin:<name>``.
    origin: str = ""
    mirrors: dict[str, str] = field(default_factory=dict)
    unavailable: tuple[tuple[str, str], ...] = ()

    @property
    def is_builtin(self) -> bool:
        return self.origin.startswith(BUILTIN_PREFIX)

    def base_dir(self) -> Path | None:
        return None if self.is_builtin else Path(self.origin).resolve().parent

    def url_of(self, obj: ObjectSpec, mirrors: Mapping[str, str] | None = None) -> str:
        """``obj.url`` with ``{mirror}`` names filled (``mirrors`` override the recipe's)."""
        assert obj.url is not None
        m = {**self.mirrors, **dict(mirrors or {})}
        try:
            return obj.url.format_map({k: v.rstrip("/") for k, v in m.items()})
        except (KeyError, ValueError) as e:
            raise RecipeError(f"{self.origin}: object {obj.name}: url {obj.url!r} ({e})") from None

    def render_config(self, provenance: tuple[tuple[str, str], ...] = ()) -> Any:
        """The :class:`~scdata.render.pipeline.RenderConfig` the recipe pins."""
        return render_config_from(self.render, f"{self.origin}: render", provenance)


def canonical_sha256(data: Any) -> str:
    return hashlib.sha256(
        json.dumps(data, sort_keys=True, separators=(",", ":")).encode()
    ).hexdigest()


def builtin_recipe_names() -> list[str]:
    """The recipes shipped with scdata (``scdata build --list``)."""
    d = resources.files("scdata.recipes") / "builtin"
    return sorted(p.name[: -len(".yaml")] for p in d.iterdir() if p.name.endswith(".yaml"))


def builtin_data_file(name: str) -> Path:
    """A data file shipped with the built-in recipes (e.g. USN's published list)."""
    if not _NAME.match(name):
        raise RecipeError(f"bad built-in data file name {name!r}")
    p = Path(str(resources.files("scdata.recipes") / "data" / name))
    if not p.is_file():
        raise RecipeError(f"no built-in data file {name!r}")
    return p


def load_recipe(recipe: str | os.PathLike[str]) -> Recipe:
    """A recipe from a file path or the name of a built-in one (``builtin-demo``, ...)."""
    s = str(recipe)
    p = Path(s)
    if p.is_file():
        origin = str(p)
    elif s.removeprefix(BUILTIN_PREFIX) in builtin_recipe_names():
        name = s.removeprefix(BUILTIN_PREFIX)
        p = Path(str(resources.files("scdata.recipes") / "builtin" / f"{name}.yaml"))
        origin = f"{BUILTIN_PREFIX}{name}"
    else:
        raise RecipeError(
            f"{s}: neither a recipe file nor a built-in recipe "
            f"({', '.join(builtin_recipe_names())})"
        )
    if p.stat().st_size > MAX_RECIPE_BYTES:
        raise RecipeError(f"{origin}: larger than a recipe may be ({MAX_RECIPE_BYTES} bytes)")
    import yaml

    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        raise RecipeError(f"{origin}: cannot parse the recipe ({e})") from None
    return parse_recipe(data, origin)


def parse_recipe(data: Any, origin: str = "recipe") -> Recipe:
    """Validate a parsed recipe document; every error names ``origin`` and the key."""
    if not isinstance(data, dict):
        raise RecipeError(f"{origin}: a recipe is a YAML mapping")
    unknown = sorted(set(map(str, data)) - _TOP_KEYS)
    if unknown:
        raise RecipeError(f"{origin}: unknown key(s) {', '.join(unknown)}")
    if data.get("format") != RECIPE_FORMAT:
        raise RecipeError(f"{origin}: format must be {RECIPE_FORMAT!r}")
    if data.get("version") != RECIPE_VERSION:
        raise RecipeError(
            f"{origin}: version {data.get('version')!r} (this scdata reads {RECIPE_VERSION})"
        )
    name = data.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise RecipeError(f"{origin}: name must be letters, digits, '_', '-', '.', got {name!r}")
    mirrors = data.get("mirrors") or {}
    if not isinstance(mirrors, dict) or not all(
        isinstance(k, str) and isinstance(v, str) and _http(v) for k, v in mirrors.items()
    ):
        raise RecipeError(f"{origin}: mirrors must map names to http(s) URLs")
    objs = data.get("objects")
    if not isinstance(objs, list) or not objs:
        raise RecipeError(f"{origin}: objects must be a non-empty list")
    if len(objs) > MAX_OBJECTS:
        raise RecipeError(f"{origin}: {len(objs)} objects, more than {MAX_OBJECTS}")
    objects = tuple(_object(o, f"{origin}: objects[{i}]") for i, o in enumerate(objs))
    names = [o.name for o in objects]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise RecipeError(f"{origin}: object names listed twice: {', '.join(dup)}")
    unavailable = []
    for i, u in enumerate(data.get("unavailable") or []):
        if not isinstance(u, dict) or set(u) != {"name", "reason"}:
            raise RecipeError(f"{origin}: unavailable[{i}] must be {{name, reason}}")
        unavailable.append((str(u["name"]), str(u["reason"])))
    render = data.get("render") or {}
    if not isinstance(render, dict):
        raise RecipeError(f"{origin}: render must be a mapping")
    bad = sorted(set(map(str, render)) - _RENDER_KEYS)
    if bad:
        raise RecipeError(f"{origin}: render: unknown key(s) {', '.join(bad)}")
    render_config_from(render, f"{origin}: render")  # validate now, not after the downloads
    sp = data.get("splits")
    if not isinstance(sp, dict) or not sp:
        raise RecipeError(f"{origin}: splits must map split folder names to split settings")
    splits = tuple(_split(str(k), v, f"{origin}: splits.{k}") for k, v in sp.items())
    return Recipe(
        name=name,
        description=str(data.get("description") or ""),
        objects=objects,
        render=dict(render),
        splits=splits,
        data=data,
        sha256=canonical_sha256(data),
        origin=origin,
        mirrors=dict(mirrors),
        unavailable=tuple(unavailable),
    )


def _http(u: str) -> bool:
    return u.startswith(("https://", "http://"))


def _object(o: Any, where: str) -> ObjectSpec:
    if not isinstance(o, dict):
        raise RecipeError(f"{where}: an object is a mapping")
    bad = sorted(set(map(str, o)) - _OBJECT_KEYS)
    if bad:
        raise RecipeError(f"{where}: unknown key(s) {', '.join(bad)}")
    name = o.get("name")
    if not isinstance(name, str) or not _NAME.match(name) or ".." in name:
        raise RecipeError(f"{where}: bad object name {name!r} (letters, digits, '_', '-', '.')")
    builtin, url = o.get("builtin"), o.get("url")
    if (builtin is None) == (url is None):
        raise RecipeError(f"{where} ({name}): give exactly one of builtin, url")
    sha = o.get("sha256")
    member = o.get("member")
    nbytes = o.get("bytes")
    if nbytes is not None and (not isinstance(nbytes, int) or nbytes < 0):
        raise RecipeError(f"{where} ({name}): bytes must be a non-negative integer")
    if url is not None:
        if not isinstance(url, str) or not (_http(url) or re.match(r"^\{[A-Za-z0-9_]+\}/", url)):
            raise RecipeError(f"{where} ({name}): url must be http(s) (or start with a {{mirror}})")
        if not isinstance(sha, str) or not (sha == UNPINNED or _SHA.match(sha)):
            raise RecipeError(
                f"{where} ({name}): sha256 must be 64 lowercase hex digits or {UNPINNED!r}"
            )
        if member is not None:
            m = str(member).replace("\\", "/")
            if m.startswith("/") or ".." in m.split("/") or posixpath.normpath(m) in ("", "."):
                raise RecipeError(f"{where} ({name}): member {member!r} must be a relative path")
            member = posixpath.normpath(m)
    elif sha is not None or member is not None:
        raise RecipeError(f"{where} ({name}): a built-in object takes no sha256 / member")
    return ObjectSpec(
        name=name,
        builtin=None if builtin is None else str(builtin),
        url=url,
        sha256=sha,
        member=member,
        source=str(o.get("source") or ("builtin" if builtin is not None else "custom")),
        bytes=nbytes,
    )


def _split(name: str, v: Any, where: str) -> SplitSpec:
    if not _NAME.match(name):
        raise RecipeError(f"{where}: bad split folder name")
    if not isinstance(v, dict):
        raise RecipeError(f"{where}: split settings are a mapping")
    bad = sorted(set(map(str, v)) - _SPLIT_KEYS)
    if bad:
        raise RecipeError(f"{where}: unknown key(s) {', '.join(bad)}")
    cfg = {k: v[k] for k in v if k not in ("list", "groups", "correct", "note")}
    from scdata.splits.assign import SplitConfig, SplitError

    try:
        SplitConfig(**cfg)
    except (TypeError, SplitError) as e:
        raise RecipeError(f"{where}: {e}") from None
    lst = v.get("list")
    if lst is not None and not isinstance(lst, str):
        raise RecipeError(f"{where}: list must be a file name")
    groups = v.get("groups") or []
    if not isinstance(groups, list) or not all(isinstance(g, str) for g in groups):
        raise RecipeError(f"{where}: groups must be a list of names")
    if (v.get("as_published") or v.get("correct")) and lst is None:
        raise RecipeError(f"{where}: as_published / correct need a list")
    if v.get("as_published") and v.get("correct"):
        raise RecipeError(f"{where}: as_published and correct exclude each other")
    return SplitSpec(name, cfg, lst, tuple(groups), bool(v.get("correct")))


def render_config_from(
    d: Mapping[str, Any], where: str, provenance: tuple[tuple[str, str], ...] = ()
) -> Any:
    """A :class:`~scdata.render.pipeline.RenderConfig` from a recipe's ``render`` mapping."""
    from scdata.mesh import LoadOptions
    from scdata.render.noise import NoiseConfig
    from scdata.render.pipeline import RenderConfig
    from scdata.views import view_set_from_spec

    kw: dict[str, Any] = {k: d[k] for k in d if k not in ("noise", "load", "conventions")}
    try:
        if "views" in kw:
            view_set_from_spec(str(kw["views"]))
        if "conventions" in d:
            kw["conventions"] = tuple(d["conventions"])
        if d.get("noise"):
            kw["noise"] = NoiseConfig(**(d["noise"] if isinstance(d["noise"], dict) else {}))
        if d.get("load"):
            kw["load"] = LoadOptions(**d["load"])
        return RenderConfig(**kw, provenance=provenance)
    except (TypeError, ValueError) as e:
        raise RecipeError(f"{where}: {e}") from None
