"""Split list files in and out: the USN-style YAML and the four-key JSON (see docs/SPLITS.md).

**YAML (USN style).** The USN repository's ``default_train_test_split.yaml`` groups object names
by dataset, each group with ``train_model_names`` and ``holdout_model_names``::

    grasp_database_objects:
      train_model_names: [avocado_poisson_000, ...]
      holdout_model_names: [...]
    ycb_objects:
      train_model_names: [...]
      holdout_model_names: [...]

scdata reads that, the same keys without groups, and an optional ``valid_model_names`` key
(scdata's own addition: validation objects). It also reads a plain mapping of scdata split
names (``train_views``, ``holdout_views``, ``holdout_models``, ``val``) to object names.
Training objects' views are then split by the seed (the YAML holds no views).

**JSON (four keys).** ``train_models_train_views``, ``train_models_holdout_views``,
``holdout_models_holdout_views``, ``valid_models_valid_views``. Values are lists whose entries
are each either a sample id ``"<object>/<view id>"``, an original file path
(``.../<object>/pointclouds/_<r>_<p>_<y>_pc.pcd`` -> ``"<object>/<r>_<p>_<y>"``) or an object
name (no ``/``). When every entry of the file is an object name, the file assigns objects
like the YAML does (objects under either training key are training objects whose views are split
by the seed). When any entry is a sample id, the file is exact: an object name stands for all
its views in the split it is listed under, and views listed nowhere are excluded
(``not_in_list_file``).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from scdata.splits.assign import SPLITS, Assignment, SplitError, SplitLists

#: JSON key -> scdata split name.
JSON_KEYS = {
    "train_models_train_views": "train_views",
    "train_models_holdout_views": "holdout_views",
    "holdout_models_holdout_views": "holdout_models",
    "valid_models_valid_views": "val",
}
SPLIT_TO_JSON = {v: k for k, v in JSON_KEYS.items()}
#: USN YAML key -> scdata split name (valid_model_names is scdata's addition).
YAML_KEYS = {
    "train_model_names": "train_views",
    "holdout_model_names": "holdout_models",
    "valid_model_names": "val",
}
_ORIGINAL_FILE = re.compile(r"(?:^|/)([^/]+)/pointclouds/_(\d+)_(\d+)_(\d+)_[^/]*$")


def read_list_file(path: str | os.PathLike[str]) -> SplitLists:
    """Read a YAML or JSON split list (chosen by the suffix; ``.yml``/``.yaml`` or ``.json``)."""
    p = Path(path)
    if not p.is_file():
        raise SplitError(f"{p}: no such list file")
    text = p.read_text(encoding="utf-8")
    is_yaml = p.suffix.lower() in (".yml", ".yaml")
    try:
        if is_yaml:
            import yaml

            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except Exception as e:  # yaml.YAMLError / json.JSONDecodeError
        raise SplitError(f"{p}: cannot parse list file ({e})") from None
    return parse_yaml_lists(data, str(p)) if is_yaml else parse_json_lists(data, str(p))


def _str_list(v: Any, where: str) -> list[str]:
    if v is None:
        return []
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise SplitError(f"{where}: expected a list of names")
    return list(v)


def parse_yaml_lists(data: Any, source: str = "") -> SplitLists:
    """Object names per split from a USN-style YAML document (already parsed)."""
    if not isinstance(data, Mapping):
        raise SplitError(f"{source}: expected a mapping at the top level of the YAML")
    out: dict[str, list[str]] = {}

    def add(split: str, names: list[str]) -> None:
        out.setdefault(split, []).extend(names)

    used = False
    for key, value in data.items():
        if key in YAML_KEYS:
            add(YAML_KEYS[key], _str_list(value, f"{source}: {key}"))
            used = True
        elif key in SPLITS:
            add(str(key), _str_list(value, f"{source}: {key}"))
            used = True
        elif isinstance(value, Mapping):  # a group such as grasp_database_objects
            for k2, v2 in value.items():
                if k2 in YAML_KEYS:
                    add(YAML_KEYS[k2], _str_list(v2, f"{source}: {key}.{k2}"))
                    used = True
                else:
                    raise SplitError(
                        f"{source}: unknown key {key}.{k2} (expected {', '.join(YAML_KEYS)})"
                    )
        else:
            raise SplitError(
                f"{source}: unknown key {key!r} (expected groups with {', '.join(YAML_KEYS)}, "
                f"or split names {', '.join(SPLITS)})"
            )
    if not used:
        raise SplitError(f"{source}: the YAML names no objects")
    dup = _duplicates_within(out)
    if dup:
        raise SplitError(f"{source}: names listed more than once in one split: {', '.join(dup)}")
    return SplitLists(objects=out, source=source)


def parse_json_lists(data: Any, source: str = "") -> SplitLists:
    """Sample ids / object names per split from the four-key JSON (already parsed)."""
    if not isinstance(data, Mapping):
        raise SplitError(f"{source}: expected a JSON object with keys {', '.join(JSON_KEYS)}")
    unknown = [k for k in data if k not in JSON_KEYS]
    if unknown:
        raise SplitError(
            f"{source}: unknown key(s) {', '.join(map(str, unknown))}; expected {', '.join(JSON_KEYS)}"
        )
    if not data:
        raise SplitError(f"{source}: the JSON names no split")
    objects: dict[str, list[str]] = {}
    samples: dict[str, list[str]] = {}
    for key, value in data.items():
        split = JSON_KEYS[key]
        for entry in _str_list(value, f"{source}: {key}"):
            sid = normalize_entry(entry)
            if "/" in sid:
                samples.setdefault(split, []).append(sid)
            else:
                objects.setdefault(split, []).append(sid)
    dup = _duplicates_within(objects) + _duplicates_within(samples)
    if dup:
        raise SplitError(f"{source}: entries listed more than once in one split: {', '.join(dup)}")
    return SplitLists(objects=objects, samples=samples, source=source)


def normalize_entry(entry: str) -> str:
    """A list entry as a sample id or object name: original file paths become sample ids."""
    e = entry.strip().replace("\\", "/")
    m = _ORIGINAL_FILE.search(e)
    if m:
        return f"{m.group(1)}/{m.group(2)}_{m.group(3)}_{m.group(4)}"
    return e


def _duplicates_within(d: dict[str, list[str]]) -> list[str]:
    out: list[str] = []
    for split, xs in d.items():
        seen: set[str] = set()
        for x in xs:
            if x in seen:
                out.append(f"{x} ({split})")
            seen.add(x)
    return out


def assignment_to_json(a: Assignment) -> dict[str, list[str]]:
    """The four-key JSON of an assignment, sample ids per key."""
    return {SPLIT_TO_JSON[s]: list(a.samples[s]) for s in SPLITS}


def _group_key(source: str) -> str:
    s = source.lower()
    if "ycb" in s:
        return "ycb_objects"
    if "grasp" in s:
        return "grasp_database_objects"
    return f"{re.sub(r'[^a-z0-9_]+', '_', s) or 'scdata'}_objects"


def assignment_to_yaml_dict(
    a: Assignment, sources: Mapping[str, str] | None = None
) -> dict[str, dict[str, list[str]]]:
    """The USN-style YAML of an assignment: object names by group (from each object's source).

    ``train_model_names`` are the training objects (views in train_views/holdout_views),
    ``holdout_model_names`` the holdout models, ``valid_model_names`` the validation objects.
    """
    src = sources or {}
    out: dict[str, dict[str, list[str]]] = {}
    role_key = {
        "train": "train_model_names",
        "holdout": "holdout_model_names",
        "val": "valid_model_names",
    }
    for name in sorted(a.roles):
        role = a.roles[name]
        if role not in role_key:
            continue
        g = out.setdefault(
            _group_key(src.get(name, "")),
            {"train_model_names": [], "holdout_model_names": [], "valid_model_names": []},
        )
        g[role_key[role]].append(name)
    return out


def write_list_files(
    a: Assignment, out_dir: str | os.PathLike[str], sources: Mapping[str, str] | None = None
) -> tuple[Path, Path]:
    """Write ``split.json`` (four keys, sample ids) and ``split.yaml`` (USN style) atomically."""
    import yaml

    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    j = d / "split.json"
    y = d / "split.yaml"
    _atomic_write_text(j, json.dumps(assignment_to_json(a), indent=1) + "\n")
    _atomic_write_text(
        y, yaml.safe_dump(assignment_to_yaml_dict(a, sources), sort_keys=True, width=100)
    )
    return j, y


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
