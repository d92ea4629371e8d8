"""The bad-input sweep: malformed meshes, point clouds, poses, split lists, HDF5 shards and split
files, completion files. Each must give a clear error (scdata's own exception type) naming the
file, and leave no partial outputs; nothing is ever unpickled.

``BAD_INPUTS`` below is the list of every kind tried: (name, what it is, the error expected).
The parametrized tests iterate it, so ``len(BAD_INPUTS)`` is the count (asserted >= 50). The
hypothesis tests at the end add random meshes, clouds and list files on top.
"""

from __future__ import annotations

import json
import re
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scdata.mesh import MeshError, load_mesh, prepare_mesh
from scdata.render.pipeline import RenderConfig, render_objects, sources_from_paths
from scdata.shard import Shard, ShardError
from scdata.splits.assign import SplitError
from scdata.splits.importers import ImportError_, read_cloud
from scdata.splits.lists import read_list_file
from scdata.splits.reader import SplitFileError, open_split
from scdata.splits.writer import make_splits

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

# ---------------------------------------------------------------------------------------------
# the table

#: Builders take the folder to write in and return the bad file.
Builder = Callable[[Path], Path]


@dataclass(frozen=True)
class Bad:
    name: str
    category: str  # mesh | cloud | pose | list | shard | split | completion
    what: str
    expected: str  # regex the error message must match
    build: Builder
    #: Non-empty: a known gap in a core module (left for its owner), see the report.
    pending: str = ""


def _write(name: str, data: bytes | str) -> Builder:
    def b(d: Path) -> Path:
        p = d / name
        p.write_bytes(data.encode() if isinstance(data, str) else data)
        return p

    return b


def _npy(name: str, arr: Any, allow_pickle: bool = False) -> Builder:
    def b(d: Path) -> Path:
        p = d / name
        np.save(p, arr, allow_pickle=allow_pickle)
        return p

    return b


def _npy_raw(name: str, fn: Callable[[Path], None]) -> Builder:
    def b(d: Path) -> Path:
        p = d / name
        fn(p)
        return p

    return b


def _truncate_npy(p: Path) -> None:
    np.save(p, np.ones((100, 3), np.float32))
    p.write_bytes(p.read_bytes()[:200])


def _npz_as_npy(p: Path) -> None:
    with open(p, "wb") as f:
        np.savez(f, a=np.ones((10, 3)))


def _pcd(header_points: int, body: str, fields: str = "x y z", binary: bool = False) -> str:
    return (
        "# .PCD v0.7\nVERSION 0.7\n"
        f"FIELDS {fields}\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {header_points}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {header_points}\n"
        f"DATA {'binary' if binary else 'ascii'}\n{body}"
    )


TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"


def _binary_stl_truncated(d: Path) -> Path:
    p = d / "trunc.stl"
    header = b"\0" * 80 + struct.pack("<I", 1000)  # claims 1000 triangles, holds one
    tri = struct.pack("<12fH", *([0.0] * 3 + [0, 0, 0, 1, 0, 0, 0, 1, 0]), 0)
    p.write_bytes(header + tri)
    return p


def _gltf_missing_bin(d: Path) -> Path:
    p = d / "nobin.gltf"
    g = {
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "missing.bin", "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": 3,
                "type": "VEC3",
                "min": [0, 0, 0],
                "max": [1, 1, 0],
            }
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    p.write_text(json.dumps(g))
    return p


def _points_only_ply(d: Path) -> Path:
    p = d / "points.ply"
    trimesh.PointCloud(np.random.default_rng(0).normal(size=(50, 3)) * 0.1).export(p)
    return p


def _ply_header(n_vertex: int, n_face: int, body: str, fmt: str = "ascii 1.0") -> str:
    return (
        f"ply\nformat {fmt}\nelement vertex {n_vertex}\nproperty float x\nproperty float y\n"
        f"property float z\nelement face {n_face}\nproperty list uchar int vertex_indices\n"
        f"end_header\n{body}"
    )


MESHES: list[Bad] = [
    Bad(
        "mesh_empty_file",
        "mesh",
        "a 0-byte .obj",
        r"cannot read|empty|no geometry|not a triangle",
        _write("empty.obj", b""),
    ),
    Bad(
        "mesh_junk_obj",
        "mesh",
        "binary junk named .obj",
        r"cannot read|empty|no geometry|not a triangle",
        _write("junk.obj", b"\x00\xff\x13garbage\x00" * 64),
    ),
    Bad(
        "mesh_junk_ply",
        "mesh",
        "binary junk named .ply",
        r"cannot read",
        _write("junk.ply", b"\x89\x00\xffnot a ply" * 64),
    ),
    Bad(
        "mesh_junk_stl",
        "mesh",
        "binary junk named .stl",
        r"cannot read|empty|no geometry",
        _write("junk.stl", b"\x01\x02" * 37),
    ),
    Bad(
        "mesh_junk_glb",
        "mesh",
        "binary junk named .glb",
        r"cannot read",
        _write("junk.glb", b"glTF\x02\x00\x00\x00junk" * 8),
    ),
    Bad(
        "mesh_junk_gltf",
        "mesh",
        "invalid JSON named .gltf",
        r"cannot read",
        _write("junk.gltf", "{ not json ]"),
    ),
    Bad(
        "mesh_junk_off",
        "mesh",
        "an OFF file with a broken header",
        r"cannot read|empty",
        _write("junk.off", "OFF\nthree four\n1 2 3\n"),
    ),
    Bad(
        "mesh_vertices_only",
        "mesh",
        "an OBJ with vertices and no faces",
        r"empty mesh|no triangle|no geometry|not a triangle",
        _write("verts.obj", TRI),
    ),
    Bad(
        "mesh_nan_vertex",
        "mesh",
        "an OBJ with a NaN vertex",
        r"NaN or infinite",
        _write("nan.obj", TRI.replace("v 1 0 0", "v nan 0 0") + "f 1 2 3\n"),
    ),
    Bad(
        "mesh_inf_vertex",
        "mesh",
        "an OBJ with an infinite vertex",
        r"NaN or infinite",
        _write("inf.obj", TRI.replace("v 1 0 0", "v inf 0 0") + "f 1 2 3\n"),
    ),
    Bad(
        "mesh_index_out_of_range",
        "mesh",
        "a PLY face indexing vertex 7 of 3",
        r"out of range|cannot read",
        _write("oor.ply", _ply_header(3, 1, "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")),
    ),
    Bad(
        "mesh_negative_index",
        "mesh",
        "a PLY face with index -5",
        r"out of range|cannot read",
        _write("neg.ply", _ply_header(3, 1, "0 0 0\n1 0 0\n0 1 0\n3 0 1 -5\n")),
    ),
    Bad(
        "mesh_zero_area",
        "mesh",
        "every face collinear (zero area)",
        r"degenerate|zero surface area",
        _write("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n"),
    ),
    Bad(
        "mesh_repeated_vertex_faces",
        "mesh",
        "faces whose three corners coincide",
        r"degenerate|zero surface area",
        _write("point.obj", "v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n"),
    ),
    Bad(
        "mesh_gigantic",
        "mesh",
        "coordinates of 1e12 (not metres)",
        r"not a mesh in metres",
        _write("huge.obj", "v 0 0 0\nv 1e12 0 0\nv 0 1e12 0\nf 1 2 3\n"),
    ),
    Bad(
        "mesh_ply_truncated",
        "mesh",
        "a PLY whose header promises 100 vertices, body has 2",
        r"cannot read|out of range|empty",
        _write("trunc.ply", _ply_header(100, 1, "0 0 0\n1 0 0\n")),
    ),
    Bad(
        "mesh_ply_bad_format",
        "mesh",
        "a PLY with an unknown format line",
        r"cannot read",
        _write("fmt.ply", _ply_header(3, 1, "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", fmt="martian 9.9")),
    ),
    Bad(
        "mesh_ply_bad_number",
        "mesh",
        "a PLY with words where numbers go",
        r"cannot read",
        _write("words.ply", _ply_header(3, 1, "zero 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")),
    ),
    Bad(
        "mesh_stl_truncated",
        "mesh",
        "a binary STL claiming 1000 triangles, holding 1",
        r"cannot read|zero surface area|degenerate|empty|no geometry",
        _binary_stl_truncated,
    ),
    Bad(
        "mesh_gltf_missing_bin",
        "mesh",
        "a glTF whose .bin buffer is missing",
        r"cannot read|no geometry|empty",
        _gltf_missing_bin,
    ),
    Bad(
        "mesh_points_only",
        "mesh",
        "a PLY point cloud (no faces)",
        r"not a triangle mesh|no triangle|empty",
        _points_only_ply,
    ),
    Bad(
        "mesh_unsupported_ext",
        "mesh",
        "a mesh with an unsupported extension",
        r"unsupported mesh format",
        _write("thing.xyz", TRI),
    ),
]

CLOUDS: list[Bad] = [
    Bad(
        "cloud_npy_2_columns",
        "cloud",
        "an (N, 2) .npy",
        r"expected an \(N, 3\) array",
        _npy("c2.npy", np.ones((10, 2), np.float32)),
    ),
    Bad(
        "cloud_npy_1d",
        "cloud",
        "a 1-D .npy",
        r"expected an \(N, 3\) array",
        _npy("c1.npy", np.ones(30, np.float32)),
    ),
    Bad(
        "cloud_npy_3d",
        "cloud",
        "an (N, 3, 2) .npy",
        r"expected an \(N, 3\) array",
        _npy("c3.npy", np.ones((5, 3, 2), np.float32)),
    ),
    Bad(
        "cloud_npy_pickled",
        "cloud",
        "a pickled object array .npy",
        r"pickle",
        _npy("pk.npy", np.array([{"a": 1}, None], dtype=object), allow_pickle=True),
    ),
    Bad(
        "cloud_npy_strings",
        "cloud",
        "a .npy of strings",
        r"numeric|dtype|cannot read",
        _npy("s.npy", np.array([["a", "b", "c"]] * 4)),
    ),
    Bad(
        "cloud_npy_complex",
        "cloud",
        "a complex-valued .npy",
        r"numeric|dtype|complex",
        _npy("cx.npy", np.ones((4, 3), np.complex64)),
    ),
    Bad(
        "cloud_npy_bool",
        "cloud",
        "a boolean .npy",
        r"numeric|dtype",
        _npy("b.npy", np.ones((4, 3), bool)),
    ),
    Bad(
        "cloud_npy_all_nan",
        "cloud",
        "every point NaN",
        r"no points",
        _npy("nan.npy", np.full((6, 3), np.nan, np.float32)),
    ),
    Bad(
        "cloud_npy_empty",
        "cloud",
        "a (0, 3) cloud",
        r"no points",
        _npy("e.npy", np.zeros((0, 3), np.float32)),
    ),
    Bad(
        "cloud_npy_truncated",
        "cloud",
        "a .npy cut short",
        r"cannot read",
        _npy_raw("tr.npy", _truncate_npy),
    ),
    Bad(
        "cloud_npy_junk",
        "cloud",
        "junk bytes named .npy",
        r"cannot read",
        _write("junk.npy", b"\x93NUMPX junk" * 9),
    ),
    Bad(
        "cloud_npz_named_npy",
        "cloud",
        "an .npz archive named .npy",
        r"cannot read|expected an \(N, 3\)|npz",
        _npy_raw("z.npy", _npz_as_npy),
    ),
    Bad(
        "cloud_pcd_empty_file", "cloud", "a 0-byte .pcd", r"missing or empty", _write("e.pcd", b"")
    ),
    Bad(
        "cloud_pcd_junk",
        "cloud",
        "junk named .pcd",
        r"no points",
        _write("junk.pcd", b"\x00junk\xff" * 30),
    ),
    Bad(
        "cloud_pcd_bad_header",
        "cloud",
        "a PCD with a broken FIELDS line",
        r"no points",
        _write("h.pcd", _pcd(2, "0 0 1\n1 1 1\n", fields="x y")),
    ),
    Bad(
        "cloud_pcd_truncated",
        "cloud",
        "a binary PCD promising 1000 points, holding 2",
        r"no points",
        _write("t.pcd", _pcd(1000, "", binary=True).encode() + b"\0" * 24),
    ),
    Bad(
        "cloud_pcd_all_nan",
        "cloud",
        "a PCD of NaN points",
        r"no points",
        _write("n.pcd", _pcd(2, "nan nan nan\nnan nan nan\n")),
    ),
    Bad(
        "cloud_ply_wrong_header",
        "cloud",
        "a point PLY with a junk header",
        r"no points",
        _write("w.ply", "ply\nformat ascii 1.0\nelement vertex two\nend_header\n0 0 0\n"),
    ),
]

POSES: list[Bad] = [
    Bad(
        "pose_3x3",
        "pose",
        "a 3x3 model pose",
        r"expected a 4 x 4 pose",
        _npy("_0_0_0_model_pose.npy", np.eye(3)),
    ),
    Bad(
        "pose_pickled",
        "pose",
        "a pickled model pose",
        r"pickle|cannot read pose",
        _npy("_0_0_0_model_pose.npy", np.array([np.eye(4), None], dtype=object), allow_pickle=True),
    ),
    Bad(
        "pose_strings",
        "pose",
        "a model pose of strings",
        r"cannot read pose|numeric|dtype",
        _npy("_0_0_0_model_pose.npy", np.array([["x"] * 4] * 4)),
    ),
    Bad(
        "pose_nan",
        "pose",
        "a model pose with NaN",
        r"finite|NaN",
        _npy("_0_0_0_model_pose.npy", np.full((4, 4), np.nan)),
    ),
]

#: Valid as a cloud file, unusable as a view: only through the importer.
IMPORT_ONLY: list[Bad] = [
    Bad(
        "cloud_npy_one_point",
        "import",
        "a one-point cloud (zero extent: no Varley grid)",
        r"cannot build the view's grids",
        _npy("one.npy", np.ones((1, 3), np.float32)),
    ),
]

LISTS: list[Bad] = [
    Bad(
        "list_yaml_syntax",
        "list",
        "YAML with a syntax error",
        r"cannot parse|invalid|YAML",
        _write("l.yaml", "train_model_names: [a, b\nholdout: ]]\n"),
    ),
    Bad(
        "list_yaml_not_mapping",
        "list",
        "YAML holding a plain list",
        r"mapping|expected",
        _write("l.yaml", "- obj0\n- obj1\n"),
    ),
    Bad(
        "list_yaml_python_tag",
        "list",
        "YAML with a !!python/object tag (code execution attempt)",
        r"cannot parse|invalid|YAML",
        _write("l.yaml", "train_model_names: !!python/object/apply:os.system ['echo pwned']\n"),
    ),
    Bad(
        "list_yaml_not_strings",
        "list",
        "YAML with numbers as object names",
        r"string|names",
        _write("l.yaml", "train_model_names: [1, 2]\nholdout_model_names: [obj3]\n"),
    ),
    Bad(
        "list_yaml_unknown_key",
        "list",
        "YAML with an unknown key only",
        r"unknown|no .*key|expected",
        _write("l.yaml", "trian_model_names: [obj0]\n"),
    ),
    Bad(
        "list_yaml_empty",
        "list",
        "an empty YAML file",
        r"empty|mapping|expected",
        _write("l.yaml", ""),
    ),
    Bad(
        "list_json_syntax",
        "list",
        "JSON with a syntax error",
        r"cannot parse|invalid|JSON",
        _write("l.json", '{"train_models_train_views": ['),
    ),
    Bad(
        "list_json_not_object",
        "list",
        "JSON holding a list",
        r"object|mapping|expected",
        _write("l.json", '["obj0"]'),
    ),
    Bad(
        "list_json_unknown_key",
        "list",
        "JSON with an unknown key",
        r"unknown",
        _write("l.json", '{"train_models_train_viewz": ["obj0"]}'),
    ),
    Bad(
        "list_wrong_suffix",
        "list",
        "a list file named .txt",
        r"\.yaml|\.json|suffix|unsupported|cannot parse",
        _write("l.txt", "obj0\n"),
    ),
    Bad(
        "list_unknown_objects",
        "list",
        "a YAML naming objects that have no shard",
        r"unknown|no shard|not among",
        _write("l.yaml", "train_model_names: [obj0, ghost_a]\nholdout_model_names: [ghost_b]\n"),
    ),
    Bad(
        "list_overlap",
        "list",
        "an object both in train and holdout",
        r"both|overlap|more than one|twice|two splits",
        _write("l.yaml", "train_model_names: [obj0, obj1]\nholdout_model_names: [obj1, obj2]\n"),
    ),
    Bad(
        "list_json_unknown_view",
        "list",
        "a JSON sample id of a view the shard lacks",
        r"unknown|no such view|not in|view",
        _write(
            "l.json",
            json.dumps(
                {
                    "train_models_train_views": ["obj0/99_99_99"],
                    "holdout_models_holdout_views": ["obj1"],
                    "valid_models_valid_views": ["obj2"],
                    "train_models_holdout_views": ["obj0/0_0_0"],
                }
            ),
        ),
    ),
]


# -- HDF5 ------------------------------------------------------------------------------------
def _shard_variant(edit: Callable[[h5py.File], None], name: str = "bad.h5") -> Builder:
    def b(d: Path) -> Path:
        p = d / name
        p.write_bytes(GOOD_SHARD.read_bytes())
        with h5py.File(p, "r+") as f:
            edit(f)
        return p

    return b


def _truncated_copy(src: Callable[[], Path], name: str, frac: float = 0.5) -> Builder:
    def b(d: Path) -> Path:
        p = d / name
        data = src().read_bytes()
        p.write_bytes(data[: int(len(data) * frac)])
        return p

    return b


def _del(path: str) -> Callable[[h5py.File], None]:
    def e(f: h5py.File) -> None:
        del f[path]

    return e


def _attr(key: str, value: Any) -> Callable[[h5py.File], None]:
    def e(f: h5py.File) -> None:
        f.attrs[key] = value

    return e


def _replace(path: str, data: Any) -> Callable[[h5py.File], None]:
    def e(f: h5py.File) -> None:
        del f[path]
        f.create_dataset(path, data=data)

    return e


def _bomb(path: str, shape: tuple[int, ...], dtype: Any) -> Callable[[h5py.File], None]:
    """Replace ``path`` by a dataset that declares ``shape`` but stores nothing (chunked,
    compressed, never written: it reads as fill value, gigabytes from a small file)."""

    def e(f: h5py.File) -> None:
        del f[path]
        f.create_dataset(
            path, shape=shape, dtype=dtype, chunks=(1024, *shape[1:]), compression="gzip"
        )

    return e


def _reshape(f: h5py.File, path: str, cols: int) -> None:
    a = np.asarray(f[path][()])
    del f[path]
    f.create_dataset(path, data=np.zeros((a.shape[0], cols), a.dtype))


def _retype(f: h5py.File, path: str, dtype: Any) -> None:
    a = np.asarray(f[path][()])
    del f[path]
    f.create_dataset(path, data=a.astype(dtype))


def _fill(f: h5py.File, path: str, value: Any) -> None:
    ds = f[path]
    a = np.asarray(ds[()])
    a[...] = value
    ds[...] = a


def _soft(path: str, target: str) -> Callable[[h5py.File], None]:
    def e(f: h5py.File) -> None:
        del f[path]
        f[path] = h5py.SoftLink(target)

    return e


def _external(path: str, d: Path) -> Callable[[h5py.File], None]:
    """``path`` becomes an external link into a file next to it holding the same values."""

    def e(f: h5py.File) -> None:
        other = d / "elsewhere.h5"
        with h5py.File(other, "w") as g:
            g.create_dataset("x", data=np.asarray(f[path][()]))
        del f[path]
        f[path] = h5py.ExternalLink(str(other), "/x")

    return e


def _external_storage(path: str, d: Path) -> Callable[[h5py.File], None]:
    def e(f: h5py.File) -> None:
        a = np.ascontiguousarray(np.asarray(f[path][()]))
        raw = d / "raw.bin"
        raw.write_bytes(a.tobytes())
        del f[path]
        f.create_dataset(path, shape=a.shape, dtype=a.dtype, external=[(str(raw), 0, a.nbytes)])

    return e


def _empty_first_gt(f: h5py.File) -> None:
    go = np.asarray(f["objects/gt_offsets"][()])
    go[1] = 0
    f["objects/gt_offsets"][...] = go


def _bytes_to_h5(d: Path) -> Path:
    p = d / "junk.h5"
    p.write_bytes(b"\x89HDF\r\n\x1a\njunk junk" * 20)
    return p


def _empty_h5(d: Path) -> Path:
    p = d / "empty.h5"
    h5py.File(p, "w").close()
    return p


#: The Shard reader (scdata/shard.py, a core module) lets these escape as KeyError / ValueError /
#: IndexError / JSONDecodeError instead of ShardError; the split and render paths do name the file.
GOOD_SHARD: Path = Path()  # set by the module fixture
GOOD_SPLIT: Path = Path()


def _flip_points_chunk(f: h5py.File) -> None:
    """Flip bits in the middle of the first compressed chunk of /partial/points (the deflate
    stream no longer decodes: "filter returned failure during read")."""
    ds = f["partial/points"]
    info = ds.id.get_chunk_info(0)
    _FLIPS.append((int(info.byte_offset), int(info.size)))


_FLIPS: list[tuple[int, int]] = []


def _flipped_bits(d: Path) -> Path:
    p = d / "flipped.h5"
    p.write_bytes(GOOD_SHARD.read_bytes())
    with h5py.File(p, "r") as f:
        _flip_points_chunk(f)
    off, size = _FLIPS.pop()
    data = bytearray(p.read_bytes())
    for i in range(off + size // 4, off + size // 4 + 64):
        data[i] ^= 0xFF
    p.write_bytes(bytes(data))
    return p


def _view_id(value: str) -> Callable[[h5py.File], None]:
    def e(f: h5py.File) -> None:
        ids = [x.decode() if isinstance(x, bytes) else str(x) for x in f["views/ids"][()]]
        ids[0] = value
        del f["views/ids"]
        f.create_dataset("views/ids", data=ids, dtype=h5py.string_dtype())

    return e


SHARDS: list[Bad] = [
    # issue 24: names from shard attributes are data, validated where they are read
    *(
        Bad(
            f"shard_object_name_{n}",
            "shard",
            f"object name {v!r}",
            r"corrupt shard: object name \(attribute 'object_name'\) .* cannot name a folder",
            _shard_variant(_attr("object_name", v)),
        )
        for n, v in [
            ("dotdot", "../../../evil"),
            ("slash", "a/b"),
            ("empty", ""),
            ("absolute", "/etc/x"),
            ("newline", "a\nb"),
        ]
    ),
    Bad(
        "shard_view_id_dotdot",
        "shard",
        "a view id '../x'",
        r"corrupt shard: view id \(/views/ids\) '\.\./x' cannot name a folder",
        _shard_variant(_view_id("../x")),
    ),
    Bad(
        "shard_flipped_bits",
        "shard",
        "flipped bits in a compressed /partial/points chunk",
        r"corrupt shard: /partial/points cannot be read, its stored data is damaged",
        _flipped_bits,
    ),
    Bad(
        "shard_truncated",
        "shard",
        "a shard cut in half",
        r"not a readable HDF5|corrupt",
        _truncated_copy(lambda: GOOD_SHARD, "obj9.h5"),
    ),
    Bad(
        "shard_truncated_tail",
        "shard",
        "a shard missing its last 100 bytes",
        r"not a readable HDF5|corrupt",
        _truncated_copy(lambda: GOOD_SHARD, "obj9.h5", 0.98),
    ),
    Bad(
        "shard_junk", "shard", "junk with the HDF5 signature", r"not a readable HDF5", _bytes_to_h5
    ),
    Bad("shard_empty_hdf5", "shard", "a valid, empty HDF5 file", r"not an scdata shard", _empty_h5),
    Bad(
        "shard_wrong_format",
        "shard",
        "format attribute of another tool",
        r"not an scdata shard",
        _shard_variant(_attr("format", "other-tool")),
    ),
    Bad(
        "shard_newer_schema",
        "shard",
        "schema_version 99",
        r"newer than this scdata supports",
        _shard_variant(_attr("schema_version", 99)),
    ),
    Bad(
        "shard_incomplete",
        "shard",
        "complete=0 (a killed writer's file renamed by hand)",
        r"incomplete|complete",
        _shard_variant(_attr("complete", 0)),
    ),
    Bad(
        "shard_missing_offsets",
        "shard",
        "no /partial/offsets",
        r"corrupt|missing",
        _shard_variant(_del("partial/offsets")),
    ),
    Bad(
        "shard_missing_ids",
        "shard",
        "no /views/ids",
        r"corrupt|missing",
        _shard_variant(_del("views/ids")),
    ),
    Bad(
        "shard_missing_points",
        "shard",
        "no /partial/points",
        r"corrupt|missing",
        _shard_variant(_del("partial/points")),
    ),
    Bad(
        "shard_missing_grid_kind",
        "shard",
        "no /grids/varley/gt_filled",
        r"corrupt|missing|no grid",
        _shard_variant(_del("grids/varley/gt_filled")),
    ),
    Bad(
        "shard_missing_surface",
        "shard",
        "no /object/surface_points",
        r"corrupt|missing",
        _shard_variant(_del("object/surface_points")),
    ),
    Bad(
        "shard_points_wrong_dtype",
        "shard",
        "/partial/points stored as strings",
        r"corrupt|dtype",
        _shard_variant(_replace("partial/points", np.array(["a"] * 9, dtype=h5py.string_dtype()))),
    ),
    Bad(
        "shard_offsets_wrong_shape",
        "shard",
        "/partial/offsets shorter than views + 1",
        r"corrupt|offsets",
        _shard_variant(_replace("partial/offsets", np.array([0, 1], np.int64))),
    ),
    Bad(
        "shard_config_not_json",
        "shard",
        "config attribute that is not JSON",
        r"corrupt|config",
        _shard_variant(_attr("config", "{not json")),
    ),
    Bad(
        "shard_declared_size_bomb",
        "shard",
        "/partial/points declared (3e8, 3) in a small file (never written: fill value)",
        r"declares shape|offsets",
        _shard_variant(_bomb("partial/points", (300_000_000, 3), np.float32)),
    ),
    Bad(
        "shard_points_shape_changed",
        "shard",
        "/partial/points reshaped to (N, 4)",
        r"corrupt|shape",
        _shard_variant(lambda f: _reshape(f, "partial/points", 4)),
    ),
    Bad(
        "shard_points_int_dtype",
        "shard",
        "/partial/points stored as int8",
        r"corrupt|dtype",
        _shard_variant(lambda f: _retype(f, "partial/points", np.int8)),
    ),
    Bad(
        "shard_grid_shape_2d",
        "shard",
        "a grid convention's shape attribute [40, 40] (2-D)",
        r"grid shape",
        _shard_variant(lambda f: f["grids/varley"].attrs.__setitem__("shape", [40, 40])),
    ),
    Bad(
        "shard_grid_shape_huge",
        "shard",
        "a grid shape of 100000^3",
        r"grid shape",
        _shard_variant(lambda f: f["grids/varley"].attrs.__setitem__("shape", [10**5] * 3)),
    ),
    Bad(
        "shard_voxel_size_zero",
        "shard",
        "grid voxel size 0 for placed grids",
        r"voxel_size",
        _shard_variant(lambda f: _fill(f, "grids/hyperpcr/voxel_size", 0.0)),
    ),
    Bad(
        "shard_voxel_size_negative",
        "shard",
        "grid voxel size -0.01",
        r"voxel_size",
        _shard_variant(lambda f: _fill(f, "grids/varley/voxel_size", -0.01)),
    ),
    Bad(
        "shard_gt_nan",
        "shard",
        "NaN in the ground-truth surface points",
        r"NaN|finite",
        _shard_variant(lambda f: _fill(f, "object/surface_points", np.nan)),
    ),
    Bad(
        "shard_gt_empty",
        "shard",
        "an empty (0, 3) ground truth",
        r"empty",
        _shard_variant(_replace("object/surface_points", np.zeros((0, 3), np.float32))),
    ),
    Bad(
        "shard_gt_external_link",
        "shard",
        "the ground truth behind an HDF5 external link",
        r"external link",
        lambda d: _shard_variant(_external("object/surface_points", d))(d),
    ),
    Bad(
        "shard_soft_link",
        "shard",
        "/partial/points as a soft link to another dataset",
        r"soft link",
        _shard_variant(_soft("partial/points", "/object/surface_points")),
    ),
    Bad(
        "shard_external_storage",
        "shard",
        "a dataset whose raw data lives in an external file",
        r"external files",
        lambda d: _shard_variant(_external_storage("object/surface_normals", d))(d),
    ),
    Bad(
        "shard_n_points_mismatch",
        "shard",
        "/views/n_points disagreeing with the offsets",
        r"n_points",
        _shard_variant(lambda f: _fill(f, "views/n_points", 7)),
    ),
    Bad(
        "shard_pose_nan",
        "shard",
        "NaN in /views/camera_from_object",
        r"camera_from_object",
        _shard_variant(lambda f: _fill(f, "views/camera_from_object", np.nan)),
    ),
    Bad(
        "shard_points_nan",
        "shard",
        "NaN partial points",
        r"not finite|NaN",
        _shard_variant(lambda f: _fill(f, "partial/points", np.nan)),
    ),
    Bad(
        "shard_occupancy_spec_junk",
        "shard",
        "/object/occupancy spec attribute not JSON",
        r"occupancy",
        _shard_variant(lambda f: f["object/occupancy"].attrs.__setitem__("spec", "{bad")),
    ),
    Bad(
        "shard_intrinsics_negative",
        "shard",
        "fx = -1 in /camera",
        r"intrinsics",
        _shard_variant(lambda f: f["camera"].attrs.__setitem__("fx", -1.0)),
    ),
    Bad(
        "shard_grid_rows_wrong_width",
        "shard",
        "grid rows of 100 bytes for a 40^3 grid",
        r"shape|corrupt",
        _shard_variant(_replace("grids/varley/gt_filled", np.zeros((7, 100), np.uint8))),
    ),
    Bad(
        "split_truncated",
        "split",
        "a split file cut in half",
        r"not a readable HDF5|corrupt",
        _truncated_copy(lambda: GOOD_SPLIT, "train_views.h5"),
    ),
    Bad("split_junk", "split", "junk named train_views.h5", r"not a readable HDF5", _bytes_to_h5),
    Bad(
        "split_wrong_format",
        "split",
        "a shard given as a split file",
        r"not an scdata split file",
        lambda d: _shard_variant(lambda f: None, "shard_as_split.h5")(d),
    ),
    Bad(
        "split_newer_schema",
        "split",
        "split schema_version 99",
        r"newer than this scdata supports",
        lambda d: _split_variant(_attr("schema_version", 99))(d),
    ),
    Bad(
        "split_incomplete",
        "split",
        "split complete=0",
        r"incomplete",
        lambda d: _split_variant(_attr("complete", 0))(d),
    ),
    Bad(
        "split_missing_names",
        "split",
        "no /objects/names",
        r"corrupt|missing",
        lambda d: _split_variant(_del("objects/names"))(d),
    ),
    # issue 24: object names read from a split file pass jobs.safe_component where read
    *(
        Bad(
            f"split_object_name_{n}",
            "split",
            f"a split file's object name {v!r}",
            r"corrupt split file: /objects/names: object name .* cannot name a folder",
            lambda d, v=v: _split_variant(_first_object_name(v))(d),
        )
        for n, v in [("dotdot", "../../../evil"), ("slash", "a/b"), ("empty", "")]
    ),
    Bad(
        "split_missing_points",
        "split",
        "no /partial/points",
        r"corrupt|missing",
        lambda d: _split_variant(_del("partial/points"))(d),
    ),
    Bad(
        "split_missing_grids",
        "split",
        "no grids of a listed convention",
        r"corrupt|missing",
        lambda d: _split_variant(_del("grids"))(d),
    ),
    Bad(
        "split_conventions_not_json",
        "split",
        "conventions attribute not JSON",
        r"corrupt",
        lambda d: _split_variant(_attr("conventions", "[varley"))(d),
    ),
    Bad(
        "split_intrinsics_wrong_dtype",
        "split",
        "/objects/intrinsics as strings",
        r"corrupt",
        lambda d: _split_variant(
            _replace("objects/intrinsics", np.array(["x"] * 8, dtype=h5py.string_dtype()))
        )(d),
    ),
    Bad(
        "split_declared_size_bomb",
        "split",
        "/partial/points declared (3e8, 3), never written",
        r"declares shape|offsets",
        lambda d: _split_variant(_bomb("partial/points", (300_000_000, 3), np.float32))(d),
    ),
    Bad(
        "split_n_samples_lies",
        "split",
        "n_samples attribute larger than the tables",
        r"corrupt",
        lambda d: _split_variant(_attr("n_samples", 10**6))(d),
    ),
    Bad(
        "split_object_index_out_of_range",
        "split",
        "a sample pointing at object 99",
        r"object_index",
        lambda d: _split_variant(lambda f: _fill(f, "samples/object_index", 99))(d),
    ),
    Bad(
        "split_gt_nan",
        "split",
        "NaN ground truth",
        r"NaN|finite",
        lambda d: _split_variant(lambda f: _fill(f, "objects/surface_points", np.nan))(d),
    ),
    Bad(
        "split_gt_empty_object",
        "split",
        "an object with no ground-truth points (gt_offsets repeat)",
        r"no ground-truth|gt_offsets",
        lambda d: _split_variant(_empty_first_gt)(d),
    ),
    Bad(
        "split_gt_external_link",
        "split",
        "/objects/surface_points behind an external link",
        r"external link",
        lambda d: _split_variant(_external("objects/surface_points", d))(d),
    ),
    Bad(
        "split_soft_link",
        "split",
        "/partial/points as a soft link",
        r"soft link",
        lambda d: _split_variant(_soft("partial/points", "/objects/surface_points"))(d),
    ),
    Bad(
        "split_grid_shape_2d",
        "split",
        "a 2-D grid shape attribute",
        r"grid shape",
        lambda d: _split_variant(lambda f: f["grids/varley"].attrs.__setitem__("shape", [40, 40]))(
            d
        ),
    ),
    Bad(
        "split_voxel_size_zero",
        "split",
        "voxel size 0",
        r"voxel_size",
        lambda d: _split_variant(lambda f: _fill(f, "grids/hyperpcr/voxel_size", 0.0))(d),
    ),
    Bad(
        "split_offsets_decreasing",
        "split",
        "a decreasing offset table",
        r"offsets",
        lambda d: _split_variant(lambda f: _fill(f, "samples/offsets", 5))(d),
    ),
    Bad(
        "split_points_nan",
        "split",
        "NaN partial points",
        r"NaN|infinite",
        lambda d: _split_variant(lambda f: _fill(f, "partial/points", np.nan))(d),
    ),
    Bad(
        "split_intrinsics_nan",
        "split",
        "NaN intrinsics",
        r"corrupt|fx",
        lambda d: _split_variant(lambda f: _fill(f, "objects/intrinsics", np.nan))(d),
    ),
    Bad(
        "split_points_dtype_changed",
        "split",
        "/partial/points as int16",
        r"dtype|corrupt",
        lambda d: _split_variant(lambda f: _retype(f, "partial/points", np.int16))(d),
    ),
]


def _first_object_name(value: str) -> Callable[[h5py.File], None]:
    def e(f: h5py.File) -> None:
        names = [x.decode() if isinstance(x, bytes) else str(x) for x in f["objects/names"][()]]
        names[0] = value
        del f["objects/names"]
        f.create_dataset("objects/names", data=names, dtype=h5py.string_dtype())

    return e


def _split_variant(edit: Callable[[h5py.File], None]) -> Builder:
    def b(d: Path) -> Path:
        p = d / "train_views.h5"
        p.write_bytes(GOOD_SPLIT.read_bytes())
        with h5py.File(p, "r+") as f:
            edit(f)
        return p

    return b


# -- completion files (scdata/completions/) -----------------------------------------------
COMPLETIONS: list[Bad] = [
    Bad(
        "completion_npy_pickled",
        "completion",
        "a pickled object array as a completion",
        r"pickle",
        _npy("c.npy", np.array([{"x": 1}], dtype=object), allow_pickle=True),
    ),
    Bad(
        "completion_npy_wrong_shape",
        "completion",
        "an (N, 2) completion",
        r"shape|\(N, 3\)|expected",
        _npy("c.npy", np.ones((10, 2), np.float32)),
    ),
    Bad(
        "completion_npy_strings",
        "completion",
        "a completion of strings",
        r"numeric|dtype",
        _npy("c.npy", np.array([["a", "b", "c"]])),
    ),
    Bad(
        "completion_grid_wrong_shape",
        "completion",
        "a 3-D grid not 40^3",
        r"40|grid|shape",
        _npy("c.npy", np.zeros((10, 10, 10), bool)),
    ),
    Bad(
        "completion_npz_wrong_ids",
        "completion",
        "an .npz keyed by ids no split has",
        r"key|sample|id",
        _npy_raw("c.npz", lambda p: np.savez(p, not_a_sample_id=np.ones((4, 3)))),
    ),
    Bad(
        "completion_npz_pickled",
        "completion",
        "an .npz holding a pickled array",
        r"pickle",
        _npy_raw(
            "c.npz", lambda p: np.savez(p, **{"obj0__0_0_0": np.array([None, {}], dtype=object)})
        ),
    ),
    Bad(
        "completion_junk_npz",
        "completion",
        "junk named .npz",
        r"cannot read|not a|corrupt|zip",
        _write("c.npz", b"PK\x03\x04junk" * 10),
    ),
]

BAD_INPUTS: list[Bad] = MESHES + CLOUDS + POSES + IMPORT_ONLY + LISTS + SHARDS + COMPLETIONS


def test_at_least_fifty_table_kinds() -> None:
    names = [b.name for b in BAD_INPUTS]
    assert len(set(names)) == len(names)
    assert len(BAD_INPUTS) >= 50, len(BAD_INPUTS)


def ids(xs: list[Bad]) -> list[str]:
    return [x.name for x in xs]


def names_file(msg: str, p: Path) -> bool:
    return str(p) in msg or p.name in msg


# ---------------------------------------------------------------------------------------------
# fixtures: good shards and a split to damage

CFG = RenderConfig(
    renderer="raycast", views="every:120", occupancy_resolution=24, n_surface_points=512
)


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    global GOOD_SHARD, GOOD_SPLIT
    base = tmp_path_factory.mktemp("good")
    m = base / "meshes"
    m.mkdir()
    for i, mesh in enumerate(
        [
            trimesh.creation.icosphere(2, 0.05),
            trimesh.creation.box((0.06, 0.05, 0.1)),
            trimesh.creation.cylinder(0.03, 0.08, sections=24),
            trimesh.creation.box((0.03, 0.09, 0.05)),
        ]
    ):
        mesh.export(m / f"obj{i}.ply")
    s = render_objects(sources_from_paths([m]), base / "shards", CFG, progress=False)
    assert len(s.done) == 4
    from scdata.splits.assign import SplitConfig

    make_splits(base / "shards", base / "split", SplitConfig(holdout_fraction=0.3, n_val_objects=1))
    GOOD_SHARD = base / "shards" / "obj0.h5"
    GOOD_SPLIT = base / "split" / "train_views.h5"
    return {"meshes": m, "shards": base / "shards", "split": base / "split"}


def listing(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*")) if d.exists() else []


# ---------------------------------------------------------------------------------------------
# the sweep


@pytest.mark.parametrize("bad", MESHES, ids=ids(MESHES))
def test_bad_mesh(tmp_path: Path, bad: Bad, good: dict[str, Path]) -> None:
    p = bad.build(tmp_path)
    with pytest.raises(MeshError) as ei:
        load_mesh(p)
    msg = str(ei.value)
    assert names_file(msg, p) and re.search(bad.expected, msg), msg
    # through the render pipeline: the object fails alone, named; nothing is written for it
    out = tmp_path / "out"
    (m := tmp_path / "one").mkdir()
    p.rename(m / p.name)
    if p.suffix == ".xyz":
        return  # not even found as a mesh by the render command
    s = render_objects(sources_from_paths([m]), out, CFG, progress=False)
    assert [r.status for r in s.results] == ["failed"], s.text()
    assert p.name in (s.failed[0].error or "")
    assert listing(out) == []


@pytest.mark.parametrize("bad", CLOUDS, ids=ids(CLOUDS))
def test_bad_point_cloud(tmp_path: Path, bad: Bad) -> None:
    p = bad.build(tmp_path)
    with pytest.raises(ImportError_) as ei:
        read_cloud(p)
    msg = str(ei.value)
    assert names_file(msg, p) and re.search(bad.expected, msg), msg


def _varley_tree(root: Path) -> Path:
    """One object in the original layout, 1 view; returns its pointclouds folder."""
    folder = root / "orig" / "obj"
    (folder / "pointclouds").mkdir(parents=True)
    (folder / "meshes").mkdir()
    trimesh.creation.box((0.1, 0.08, 0.06)).export(folder / "meshes" / "obj.ply")
    pc = folder / "pointclouds"
    np.save(pc / "_0_0_0_pc.npy", np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32))
    np.save(pc / "_0_0_0_model_pose.npy", np.eye(4))
    return pc


IMPORTED = [b for b in CLOUDS if b.name.startswith("cloud_npy")] + POSES + IMPORT_ONLY


@pytest.mark.parametrize("bad", IMPORTED, ids=ids(IMPORTED))
def test_bad_input_in_import_leaves_no_shard(tmp_path: Path, bad: Bad) -> None:
    from scdata.splits.importers import VarleyImportConfig, import_varley

    pc = _varley_tree(tmp_path)
    if bad.category == "pose":
        p = bad.build(pc)
    else:
        (pc / "_0_0_0_pc.npy").unlink()
        p = bad.build(tmp_path)
        p = p.rename(pc / "_0_0_0_pc.npy")
    out = tmp_path / "shards"
    cfg = VarleyImportConfig(n_surface_points=256, occupancy_resolution=16)
    with pytest.raises(ImportError_) as ei:
        import_varley(tmp_path / "orig", out, cfg)
    msg = str(ei.value)
    assert names_file(msg, p), msg
    if bad.category in ("pose", "import"):
        assert re.search(bad.expected, msg), msg
    assert listing(out) == []


@pytest.mark.parametrize("bad", LISTS, ids=ids(LISTS))
def test_bad_split_list(tmp_path: Path, bad: Bad, good: dict[str, Path]) -> None:
    p = bad.build(tmp_path)
    out = tmp_path / "split"
    from scdata.splits.assign import SplitConfig

    with pytest.raises(SplitError) as ei:
        make_splits(good["shards"], out, SplitConfig(n_val_objects=1), list_file=p)
    msg = str(ei.value)
    assert re.search(bad.expected, msg, re.IGNORECASE), msg
    if bad.name not in ("list_unknown_objects", "list_overlap", "list_json_unknown_view"):
        assert names_file(msg, p), msg  # parse errors name the file
        with pytest.raises(SplitError):
            read_list_file(p)
    assert listing(out) == []


@pytest.mark.parametrize(
    "bad",
    [b for b in SHARDS if b.category == "shard"],
    ids=ids([b for b in SHARDS if b.category == "shard"]),
)
def test_bad_shard(tmp_path: Path, bad: Bad, good: dict[str, Path]) -> None:
    p = bad.build(tmp_path)
    direct: Exception | None = None
    try:
        with Shard(p) as s:  # opening and reading everything
            for v in s:
                s.partial_points(s.view_ids.index(v.view_id))
            for c in s.conventions:
                s.grid(c, "gt_filled", 0)
            s.surface_points()
            s.occupancy()
            _ = s.config
    except Exception as e:
        direct = e
    assert direct is not None, f"{bad.name}: read without any error"
    if isinstance(direct, ShardError):
        msg = str(direct)
        assert names_file(msg, p) and re.search(bad.expected, msg), msg
    else:
        assert bad.pending, f"{bad.name}: {type(direct).__name__}: {direct}"
    # splitting a folder holding it: stops naming it, writes nothing
    d = tmp_path / "shards"
    d.mkdir()
    for q in good["shards"].glob("*.h5"):
        if q.name != GOOD_SHARD.name:  # the bad file stands in for it (same object name)
            (d / q.name).write_bytes(q.read_bytes())
    p = p.rename(d / ("zz_" + p.name))
    out = tmp_path / "split"
    from scdata.splits.assign import SplitConfig

    if bad.name == "shard_config_not_json":  # render redoes it rather than crashing
        from scdata.render.pipeline import shard_status

        assert shard_status(p, CFG) == "broken"
    with pytest.raises((ShardError, SplitError)) as ei2:
        make_splits(d, out, SplitConfig(holdout_fraction=0.3, n_val_objects=1))
    assert p.name in str(ei2.value) and "also in" not in str(ei2.value), str(ei2.value)
    assert listing(out) == []
    assert isinstance(direct, ShardError)
    # and verify reports it, naming the file (damage verify passed used to surface later)
    from scdata.splits.inspect import verify

    probs = verify(p)
    assert probs and names_file(str(probs[0]), p), probs


@pytest.mark.parametrize(
    "bad",
    [b for b in SHARDS if b.category == "split"],
    ids=ids([b for b in SHARDS if b.category == "split"]),
)
def test_bad_split_file(tmp_path: Path, bad: Bad, good: dict[str, Path]) -> None:
    p = bad.build(tmp_path)
    with pytest.raises(SplitFileError) as ei:
        sp = open_split(p)
        try:
            for i in range(min(len(sp), 3)):
                sp[i]
        finally:
            sp.close()
    msg = str(ei.value)
    assert names_file(msg, p) and re.search(bad.expected, msg), msg
    from scdata.splits.inspect import verify

    if bad.name != "split_wrong_format":  # a good shard: verify checks it as one
        probs = verify(p)
        assert probs and names_file(str(probs[0]), p), probs


@pytest.mark.parametrize("bad", COMPLETIONS, ids=ids(COMPLETIONS))
def test_bad_completion_file(tmp_path: Path, bad: Bad) -> None:
    import scdata.completions as completions

    p = bad.build(tmp_path)
    with pytest.raises(completions.CompletionError) as ei:
        if p.suffix == ".npy":
            completions.read_completion_file(p, "obj0/0_0_0")
        else:
            src = completions.CompletionSource(p)
            for sid in src.ids():
                src.get(sid)
            if not src.ids():
                raise completions.CompletionError(f"{p}: no sample ids")
    msg = str(ei.value)
    assert names_file(msg, p) and re.search(bad.expected, msg, re.IGNORECASE), msg


# ---------------------------------------------------------------------------------------------
# property-based


finite = st.floats(-10, 10, allow_nan=False, width=32)
anyfloat = st.one_of(finite, st.just(float("nan")), st.just(float("inf")), st.just(1e30))


@SETTINGS
@given(
    verts=st.lists(st.tuples(anyfloat, anyfloat, anyfloat), min_size=0, max_size=12),
    faces=st.lists(st.tuples(*[st.integers(-3, 14)] * 3), min_size=0, max_size=12),
)
def test_prepare_mesh_raises_only_mesh_error(
    verts: list[tuple[float, float, float]], faces: list[tuple[int, int, int]]
) -> None:
    v = np.array(verts, np.float64).reshape(-1, 3)
    f = np.array(faces, np.int64).reshape(-1, 3)
    m = trimesh.Trimesh(vertices=v, faces=f, process=False, validate=False)
    try:
        out, _ = prepare_mesh(m, "random.obj")
    except MeshError as e:
        assert "random.obj" in str(e)
        return
    assert np.isfinite(out.vertices).all() and out.area > 0
    assert out.faces.min() >= 0 and out.faces.max() < len(out.vertices)


@SETTINGS
@given(
    data=st.binary(min_size=0, max_size=400), ext=st.sampled_from([".obj", ".ply", ".stl", ".off"])
)
def test_random_bytes_as_mesh(tmp_path: Path, data: bytes, ext: str) -> None:
    p = tmp_path / f"rand{ext}"
    p.write_bytes(data)
    try:
        load_mesh(p)
    except MeshError as e:
        assert p.name in str(e)


@SETTINGS
@given(
    arr=st.one_of(
        st.builds(
            lambda n, k: np.full((n, k), np.nan, np.float32), st.integers(0, 5), st.integers(1, 5)
        ),
        st.builds(lambda n, k: np.ones((n, k), np.int8), st.integers(0, 5), st.integers(0, 5)),
        st.builds(lambda n: np.arange(n, dtype=np.float64), st.integers(0, 9)),
    )
)
def test_random_npy_clouds(tmp_path: Path, arr: np.ndarray) -> None:
    p = tmp_path / "r.npy"
    np.save(p, arr)
    try:
        pts = read_cloud(p)
    except ImportError_ as e:
        assert p.name in str(e)
        return
    assert pts.ndim == 2 and pts.shape[1] == 3 and len(pts) > 0 and np.isfinite(pts).all()


@SETTINGS
@given(text=st.text(max_size=200), suffix=st.sampled_from([".yaml", ".json"]))
def test_random_list_files(tmp_path: Path, text: str, suffix: str) -> None:
    p = tmp_path / f"l{suffix}"
    p.write_text(text, encoding="utf-8")
    try:
        read_list_file(p)
    except SplitError as e:
        assert p.name in str(e)


def test_no_unpickling_anywhere() -> None:
    """Every np.load in the library passes allow_pickle=False."""
    offenders = []
    for f in sorted((ROOT / "scdata").rglob("*.py")):
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if re.search(r"\bnp\.load\(", line) and "allow_pickle=False" not in line:
                offenders.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()}")
            if re.search(r"\bpickle\.loads?\(|allow_pickle=True", line):
                offenders.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()}")
    assert offenders == []


# =============================================================================================
# More families (issue 12): each case is a hostile input and the checks on what scdata does
# with it: the exit code, the message naming the argument or file, and nothing written or
# replaced. ``CASES`` + ``BAD_INPUTS`` is the whole sweep; see test_at_least_150_kinds.


@dataclass(frozen=True)
class Case:
    name: str
    family: (
        str  # cli | manifest | ownership | mesh_units | completion_size | archive | fetch | links
    )
    what: str
    run: Callable[[Path, dict[str, Path], pytest.CaptureFixture[str]], None]


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``scdata ARGV`` in this process: (exit code, stdout, stderr). A traceback fails the test."""
    from scdata.cli.main import main

    capsys.readouterr()
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse
        rc = int(e.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


TINY = ["--renderer", "raycast", "--occupancy-resolution", "16", "--surface-points", "256"]


def _render_arg(flag: list[str], expect: str, views: str = "every:240") -> Callable[..., None]:
    """``scdata render --builtin --objects mug`` with a nonsense flag: exit 2, the message
    matches ``expect``, nothing rendered, no output folder made."""

    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        out = tmp / "out"
        argv = ["render", "--builtin", "--objects", "mug", "--out", str(out), "--no-progress"]
        argv += [*TINY, "--views", views, *flag]
        rc, so, se = _cli(argv, capsys)
        assert rc == 2, (rc, so, se)
        assert re.search(expect, se, re.IGNORECASE), se
        assert "Traceback" not in se and listing(out) == []

    return run


def _score_arg(flag: list[str], expect: str) -> Callable[..., None]:
    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        out = tmp / "scores"
        comp = tmp / "c.npz"
        np.savez(comp, **{"obj0__0_0_0": np.ones((4, 3), np.float32)})
        argv = ["score", str(good["split"] / "train_views.h5"), str(comp), "--out", str(out)]
        rc, so, se = _cli([*argv, "--frame", "camera", "--no-progress", *flag], capsys)
        assert rc == 2, (rc, so, se)
        assert re.search(expect, se, re.IGNORECASE), se
        assert "Traceback" not in se and listing(out) == []

    return run


def _split_arg(flag: list[str], expect: str) -> Callable[..., None]:
    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        out = tmp / "split"
        rc, so, se = _cli(["split", str(good["shards"]), "--out", str(out), *flag], capsys)
        assert rc != 0, (rc, so, se)
        assert re.search(expect, se, re.IGNORECASE), se
        assert "Traceback" not in se and listing(out) == []

    return run


CLI_CASES: list[Case] = (
    [
        Case(
            f"cli_render_{name}",
            "cli",
            f"render {' '.join(flag) or views}",
            _render_arg(flag, exp, views),
        )
        for name, flag, exp, views in [
            ("views_first_negative", [], r"first:N takes N in 1\.\.726", "first:-5"),
            ("views_first_zero", [], r"first:N takes N in 1\.\.726", "first:0"),
            ("views_first_too_many", [], r"first:N takes N in 1\.\.726", "first:1000"),
            ("views_every_zero", [], r"every:K takes K", "every:0"),
            ("views_every_negative", [], r"every:K takes K", "every:-3"),
            ("views_grid_zero", [], r"positive number of radians", "grid:0"),
            ("views_grid_negative", [], r"positive number of radians", "grid:-0.6"),
            ("views_grid_nan", [], r"positive number of radians", "grid:nan"),
            ("views_grid_tiny_step", [], r"limit of 20,000.*SCDATA_MAX_VIEWS", "grid:1e-4"),
            ("views_so3_huge", [], r"limit of 20,000.*SCDATA_MAX_VIEWS", "so3:200000000"),
            ("views_so3_zero", [], r"n must be positive", "so3:0"),
            ("views_so3_not_int", [], r"bad view-set spec", "so3:many"),
            ("views_unknown_kind", [], r"bad view-set spec", "spiral:5"),
            (
                "scale_negative",
                ["--scale", "-1"],
                r"scale must be a positive.*inside out",
                "every:240",
            ),
            ("scale_zero", ["--scale", "0"], r"scale must be a positive", "every:240"),
            ("scale_nan", ["--scale", "nan"], r"scale must be a positive", "every:240"),
            ("scale_inf", ["--scale", "inf"], r"scale must be a positive", "every:240"),
            (
                "dropout_negative",
                ["--noise", "--dropout", "-1"],
                r"dropout must be a probability",
                "every:240",
            ),
            (
                "dropout_above_one",
                ["--noise", "--dropout", "1.5"],
                r"dropout must be a probability",
                "every:240",
            ),
            (
                "dropout_nan",
                ["--noise", "--dropout", "nan"],
                r"dropout must be a probability",
                "every:240",
            ),
            ("dropout_without_noise", ["--dropout", "0.3"], r"add --noise", "every:240"),
            (
                "occupancy_resolution_huge",
                ["--occupancy-resolution", "50000"],
                r"limit of 512.*SCDATA_MAX_OCCUPANCY_RESOLUTION",
                "every:240",
            ),
            (
                "occupancy_resolution_zero",
                ["--occupancy-resolution", "0"],
                r"occupancy resolution must be >= 8",
                "every:240",
            ),
            (
                "surface_points_zero",
                ["--surface-points", "0"],
                r"surface points must be >= 1",
                "every:240",
            ),
            (
                "surface_points_huge",
                ["--surface-points", "1000000000"],
                r"limit of 1,000,000",
                "every:240",
            ),
            ("conventions_comma", ["--conventions", ","], r"conventions", "every:240"),
            ("conventions_unknown", ["--conventions", "varley,bogus"], r"bogus", "every:240"),
            (
                "builtin_objects_typo",
                ["--objects", "mugg"],
                r"unknown built-in objects \['mugg'\]",
                "every:240",
            ),
        ]
    ]
    + [
        Case(f"cli_score_{name}", "cli", f"score {' '.join(flag)}", _score_arg(flag, exp))
        for name, flag, exp in [
            (
                "confidence_tau_negative",
                ["--confidence-tau", "-1"],
                r"confidence_tau must be a positive",
            ),
            (
                "confidence_tau_nan",
                ["--confidence-tau", "nan"],
                r"confidence_tau must be a positive",
            ),
            (
                "confidence_tau_zero",
                ["--confidence-tau", "0"],
                r"confidence_tau must be a positive",
            ),
            (
                "confidence_tau_inf",
                ["--confidence-tau", "inf"],
                r"confidence_tau must be a positive",
            ),
            ("conventions_comma", ["--conventions", ","], r"convention"),
            ("conventions_unknown", ["--conventions", "nope"], r"nope"),
            ("taus_negative", ["--taus", "-0.01"], r"taus must be positive"),
        ]
    ]
    + [
        Case(f"cli_split_{name}", "cli", f"split {' '.join(flag)}", _split_arg(flag, exp))
        for name, flag, exp in [
            ("holdout_fraction_two", ["--holdout-fraction", "2"], r"holdout_fraction must be in"),
            (
                "train_view_fraction_negative",
                ["--train-view-fraction", "-0.5"],
                r"train_view_fraction",
            ),
            ("val_objects_negative", ["--val-objects", "-1"], r"n_val_objects"),
        ]
    ]
)


def _jobs_capped(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    import os

    from scdata.parallel import ExecutorSpec, parallel_map

    old = os.environ.get("SCDATA_MAX_JOBS")
    os.environ["SCDATA_MAX_JOBS"] = "2"
    try:
        capsys.readouterr()
        got = sorted(parallel_map(abs, [-1, -2, -3], ExecutorSpec(jobs=10000)))
    finally:
        if old is None:
            del os.environ["SCDATA_MAX_JOBS"]
        else:
            os.environ["SCDATA_MAX_JOBS"] = old
    assert got == [1, 2, 3]
    assert "-j 10000 capped to 2" in capsys.readouterr().err


CLI_CASES.append(Case("cli_jobs_10000", "cli", "-j 10000: capped, with a message", _jobs_capped))


# -- hand-edited manifest.json: verify and info give a clear error, never a traceback ---------
def _manifest_case(edit: Callable[[dict[str, Any]], Any], expect: str) -> Callable[..., None]:
    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        import shutil

        d = tmp / "split"
        shutil.copytree(good["split"], d)
        mpath = d / "manifest.json"
        m = json.loads(mpath.read_text())
        new = edit(m)
        if isinstance(new, bytes):
            mpath.write_bytes(new)
        else:
            mpath.write_text(json.dumps(m if new is None else new))
        for verb in ("verify", "info"):
            rc, so, se = _cli([verb, str(d)], capsys)
            assert rc == 1, (verb, rc, so, se)
            assert "Traceback" not in se and "manifest.json" in (so + se), (verb, so, se)
            assert re.search(expect, so + se), (verb, so, se)
        # the split files themselves are untouched and still open
        with open_split(d / "train_views.h5") as sp:
            assert len(sp) > 0

    return run


def _set(path: list[str], value: Any) -> Callable[[dict[str, Any]], None]:
    def e(m: dict[str, Any]) -> None:
        cur: Any = m
        for k in path[:-1]:
            cur = cur[k]
        cur[path[-1]] = value

    return e


MANIFEST_CASES: list[Case] = [
    Case(f"manifest_{name}", "manifest", what, _manifest_case(edit, exp))
    for name, what, edit, exp in [
        ("a_list", "manifest.json holding a JSON list", lambda m: [1, 2], r"not an object"),
        (
            "not_json",
            "manifest.json cut mid-way",
            lambda m: json.dumps(m)[:40].encode(),
            r"not JSON",
        ),
        (
            "not_utf8",
            "manifest.json with a Latin-1 byte",
            lambda m: b'{"format": "caf\xe9"}',
            r"UTF-8",
        ),
        (
            "splits_a_list",
            "'splits' as a list",
            _set(["splits"], ["train_views"]),
            r"'splits' is not an object",
        ),
        (
            "file_escapes",
            "splits.val.file = ../../etc/passwd",
            _set(["splits", "val", "file"], "../../etc/passwd"),
            r"file must be 'val\.h5'",
        ),
        (
            "file_absolute",
            "splits.val.file = /etc/passwd",
            _set(["splits", "val", "file"], "/etc/passwd"),
            r"file must be 'val\.h5'",
        ),
        (
            "file_missing",
            "a split entry without 'file'",
            lambda m: (m["splits"]["val"].pop("file"), None)[1],
            r"file must be",
        ),
        (
            "n_samples_string",
            "n_samples as a string",
            _set(["splits", "val", "n_samples"], "many"),
            r"not an integer",
        ),
        (
            "unknown_split",
            "a split the protocol does not have",
            _set(["splits", "test"], {"file": "test.h5"}),
            r"unknown split 'test'",
        ),
        (
            "lists_escape",
            "lists naming a path outside",
            _set(["lists"], {"../x": "0"}),
            r"'lists' must map",
        ),
        (
            "excluded_list",
            "'excluded' as a list",
            _set(["excluded"], ["a"]),
            r"'excluded' is not an object",
        ),
        (
            "format_other",
            "another tool's manifest",
            _set(["format"], "other-tool"),
            r"not a split manifest",
        ),
    ]
]


# -- render and split never replace or delete a file they did not write ----------------------
def _user_bytes(p: Path) -> bytes:
    p.write_bytes(b"my notes, not a shard\n" * 10)
    return p.read_bytes()


def _hdf5_other(p: Path) -> bytes:
    with h5py.File(p, "w") as f:
        f.create_dataset("mine", data=np.arange(10))
    return p.read_bytes()


def _split_file_named_like(p: Path) -> bytes:
    p.write_bytes(GOOD_SPLIT.read_bytes())
    return p.read_bytes()


def _symlink_to_user_file(p: Path) -> bytes:
    target = p.parent.parent / "elsewhere.txt"
    target.write_bytes(b"precious")
    p.symlink_to(target)
    return b"precious"


def _render_over(make: Callable[[Path], bytes], expect: str) -> Callable[..., None]:
    """A file ``obj0.h5`` that scdata did not write sits in ``render --out``: refused, named,
    unchanged (the other objects still render); ``--force`` replaces it."""

    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        out = tmp / "out"
        out.mkdir()
        victim = out / "obj0.h5"
        before = make(victim)
        meshes = tmp / "m"
        meshes.mkdir()
        for n in ("obj0.ply", "obj1.ply"):
            (meshes / n).write_bytes((good["meshes"] / n).read_bytes())
        s = render_objects(sources_from_paths([meshes]), out, CFG, progress=False)
        assert [r.status for r in s.results] == ["failed", "done"], s.text()
        err = s.results[0].error or ""
        assert str(victim) in err and re.search(expect, err) and "--force" in err, err
        target = victim.resolve() if victim.is_symlink() else victim
        assert target.read_bytes() == before
        s = render_objects(sources_from_paths([meshes]), out, CFG, progress=False, force=True)
        assert [r.status for r in s.results] == ["done", "done"], s.text()
        with Shard(victim):
            pass
        if target != victim:
            assert target.read_bytes() == before  # --force replaced the link, not its target

    return run


def _split_over(name: str, make: Callable[[Path], bytes], expect: str) -> Callable[..., None]:
    """A file named like a split output that scdata did not write: split stops before writing
    anything, names it, leaves it as it was; ``--force`` replaces it."""

    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        out = tmp / "split"
        out.mkdir()
        victim = out / name
        before = make(victim)
        rc, _so, se = _cli(
            ["split", str(good["shards"]), "--out", str(out), "--val-objects", "1"], capsys
        )
        assert rc == 1 and str(victim) in se and re.search(expect, se) and "--force" in se, se
        assert victim.read_bytes() == before
        assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [name]
        rc, _so, se = _cli(
            ["split", str(good["shards"]), "--out", str(out), "--val-objects", "1", "--force"],
            capsys,
        )
        assert rc == 0, se
        assert victim.read_bytes() != before

    return run


def _split_over_shard_folder(
    tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    """``split --out`` = the shard folder, which holds a shard of an object named ``val``."""
    import shutil

    d = tmp / "shards"
    shutil.copytree(good["shards"], d)
    val = d / "val.h5"
    shutil.copy(d / "obj3.h5", val)
    with h5py.File(val, "r+") as f:
        f.attrs["object_name"] = "val"
        f.attrs["mesh_sha256"] = "0" * 64  # another object, not a duplicate of obj3
    before = val.read_bytes()
    rc, _so, se = _cli(["split", str(d), "--out", str(d), "--val-objects", "1"], capsys)
    assert rc == 1 and str(val) in se and "is an scdata shard" in se, se
    assert val.read_bytes() == before and not (d / "manifest.json").exists()


def _render_keeps_foreign_tmp(
    tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    """A user's ``notes.h5.tmp-old`` in ``render --out`` is not a temporary scdata made."""
    out = tmp / "out"
    out.mkdir()
    keep = out / "notes.h5.tmp-old"
    keep.write_bytes(b"mine")
    meshes = tmp / "m"
    meshes.mkdir()
    (meshes / "obj1.ply").write_bytes((good["meshes"] / "obj1.ply").read_bytes())
    s = render_objects(sources_from_paths([meshes]), out, CFG, progress=False)
    assert len(s.done) == 1 and keep.read_bytes() == b"mine"


def _manifest_user(p: Path) -> bytes:
    p.write_text('{"my": "own manifest"}')
    return p.read_bytes()


def _yaml_user(p: Path) -> bytes:
    p.write_text("my: own yaml\n")
    return p.read_bytes()


OWNERSHIP_CASES: list[Case] = [
    Case(
        "own_render_user_file",
        "ownership",
        "a user's text file named obj0.h5",
        _render_over(_user_bytes, r"not a shard written by scdata"),
    ),
    Case(
        "own_render_other_hdf5",
        "ownership",
        "another tool's HDF5 file named obj0.h5",
        _render_over(_hdf5_other, r"not a shard written by scdata"),
    ),
    Case(
        "own_render_split_file",
        "ownership",
        "a split file named obj0.h5",
        _render_over(_split_file_named_like, r"not a shard written by scdata"),
    ),
    Case(
        "own_render_symlink",
        "ownership",
        "obj0.h5 a symlink to a user's file",
        _render_over(_symlink_to_user_file, r"not a shard written by scdata"),
    ),
    Case(
        "own_render_foreign_tmp",
        "ownership",
        "a user's file named like a temporary",
        _render_keeps_foreign_tmp,
    ),
    Case(
        "own_split_user_val",
        "ownership",
        "a user's val.h5 in split --out",
        _split_over("val.h5", _user_bytes, r"not a split file written by scdata"),
    ),
    Case(
        "own_split_other_hdf5",
        "ownership",
        "another tool's HDF5 named holdout_models.h5",
        _split_over("holdout_models.h5", _hdf5_other, r"not a split file written by scdata"),
    ),
    Case(
        "own_split_user_manifest",
        "ownership",
        "a user's manifest.json",
        _split_over("manifest.json", _manifest_user, r"not a split manifest written by scdata"),
    ),
    Case(
        "own_split_user_yaml",
        "ownership",
        "a user's split.yaml (no manifest lists it)",
        _split_over("split.yaml", _yaml_user, r"no scdata manifest or split file here"),
    ),
    Case(
        "own_split_user_json",
        "ownership",
        "a user's split.json",
        _split_over("split.json", _manifest_user, r"no scdata manifest or split file here"),
    ),
    Case(
        "own_split_into_shard_folder",
        "ownership",
        "split --out = the shards, one named val",
        _split_over_shard_folder,
    ),
]


# -- mesh units and sizes: a camera inside the object, millimetres, empty views -------------
def _box_file(tmp: Path, name: str, extents: tuple[float, float, float]) -> Path:
    m = tmp / "m"
    m.mkdir(exist_ok=True)
    p = m / name
    trimesh.creation.box(extents).export(p)
    return p


def _refused_size(
    extents: tuple[float, float, float], expect: str, scale: float = 1.0
) -> Callable[..., None]:
    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        from scdata.mesh import LoadOptions

        p = _box_file(tmp, "thing.ply", extents)
        from dataclasses import replace

        cfg = replace(CFG, load=LoadOptions(scale=scale))
        s = render_objects(sources_from_paths([p]), tmp / "out", cfg, progress=False)
        assert [r.status for r in s.results] == ["failed"], s.text()
        err = s.results[0].error or ""
        assert p.name in err and re.search(expect, err), err
        assert listing(tmp / "out") == []

    return run


def _warned_size(extents: tuple[float, float, float], expect: str) -> Callable[..., None]:
    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        p = _box_file(tmp, "thing.ply", extents)
        s = render_objects(sources_from_paths([p]), tmp / "out", CFG, progress=False)
        assert [r.status for r in s.results] == ["done"], s.text()
        assert any(re.search(expect, w) for w in s.results[0].warnings), s.results[0].warnings
        assert "WARNING" in s.text() and p.name in s.text()

    return run


def _nonutf8_name(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """A valid mesh whose file name holds a byte that is not UTF-8 is rendered, its object
    name escaped as one plain path component (``caf%E9``, issue 24: split reads it back) and
    its path escaped (``caf\\xe9``) in the shard and the summary."""
    import os

    m = tmp / "m"
    m.mkdir()
    p = Path(os.fsdecode(bytes(m) + b"/caf\xe9.ply"))
    p.write_bytes((good["meshes"] / "obj1.ply").read_bytes())
    s = render_objects(sources_from_paths([m]), tmp / "out", CFG, progress=False)
    assert [r.status for r in s.results] == ["done"], s.text()
    assert s.results[0].name == "caf%E9"
    s.text().encode("utf-8")  # printable
    with Shard(tmp / "out" / "caf%E9.h5") as sh:
        assert sh.object_name == "caf%E9" and "caf\\xe9.ply" in str(sh._f.attrs["mesh_path"])
    from scdata.splits.writer import scan_shards

    objs = [e.info for e in scan_shards(tmp / "out")]  # split reads the name back
    assert [o.name for o in objs] == ["caf%E9"]


def _unsafe_name(fname: str) -> Callable[..., None]:
    """A mesh file whose name cannot be one plain path component as an object name (issue 24:
    split would refuse its shard): render refuses it at once, naming the file; nothing written."""

    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        m = tmp / "m"
        m.mkdir()
        (m / fname).write_bytes((good["meshes"] / "obj1.ply").read_bytes())
        with pytest.raises(
            MeshError, match=r"object name .* cannot name a folder.*rename the file"
        ):
            sources_from_paths([m])
        rc, so, se = _cli(["render", str(m), "--out", str(tmp / "out"), "--no-progress", *TINY,
                           "--views", "every:240"], capsys)  # fmt: skip
        assert rc != 0 and fname in se and "rename the file" in se, (rc, so, se)
        assert "Traceback" not in se and listing(tmp / "out") == []

    return run


MESH_UNIT_CASES: list[Case] = [
    Case(
        "units_millimetres",
        "mesh_units",
        "a 120 mm box saved in millimetres",
        _refused_size(
            (120.0, 80.0, 50.0), r"camera would be inside.*--scale 0\.001 makes it 12\.0 cm"
        ),
    ),
    Case(
        "units_centimetres",
        "mesh_units",
        "a 30 cm box saved in centimetres",
        _refused_size((30.0, 20.0, 10.0), r"--scale 0\.01 makes it 30\.0 cm"),
    ),
    Case(
        "units_camera_inside",
        "mesh_units",
        "a 6 m box (the camera at 1 m is inside)",
        _refused_size((6.0, 6.0, 6.0), r"camera would be inside or clipping"),
    ),
    Case(
        "units_scale_makes_it_huge",
        "mesh_units",
        "--scale 100 on a 12 cm object",
        _refused_size((0.12, 0.08, 0.05), r"camera would be inside", scale=100.0),
    ),
    Case(
        "units_large_warning",
        "mesh_units",
        "a 0.8 m box: rendered with a warning",
        _warned_size((0.8, 0.3, 0.3), r"large for a tabletop object"),
    ),
    Case(
        "units_tiny_warning",
        "mesh_units",
        "a 4 mm box: rendered with a warning",
        _warned_size((0.004, 0.004, 0.004), r"mm across.*in metres"),
    ),
    Case(
        "units_every_view_empty",
        "mesh_units",
        "a 0.2 mm speck: every view empty",
        _refused_size((0.0002, 0.0002, 0.0002), r"every one of the \d+ views is empty"),
    ),
    Case("units_nonutf8_file_name", "mesh_units", "a file name with a Latin-1 byte", _nonutf8_name),
    *(
        Case(f"units_unsafe_file_name_{n}", "mesh_units", f"a mesh file {f!r}", _unsafe_name(f))
        for n, f in [("backslash", "a\\b.ply"), ("dash", "-rf.ply"), ("space", " x.ply")]
    ),
]


# -- completion files that declare more than they hold -----------------------------------------
def _npz_with_header(p: Path, key: str, shape: tuple[int, ...]) -> None:
    """An .npz whose member ``key``'s .npy header declares ``shape`` (float32) over a few bytes
    (next to a good points member for the same sample, when ``key`` is a suffix member)."""
    import io
    import zipfile

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": "<f4", "fortran_order": False, "shape": shape}
    )
    buf.write(b"\0" * 1200)
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
        if key.endswith("__confidence"):
            good = io.BytesIO()
            np.save(good, np.ones((10, 3), np.float32))
            z.writestr(f"{key.removesuffix('__confidence')}.npy", good.getvalue())
        z.writestr(f"{key}.npy", buf.getvalue())


def _completion_case(build: Callable[[Path], Path], expect: str) -> Callable[..., None]:
    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        from scdata.completions import CompletionError, CompletionSource

        p = build(tmp)
        with pytest.raises(CompletionError) as ei:
            src = CompletionSource(p)
            for sid in src.ids():
                src.get(sid)
        msg = str(ei.value)
        assert names_file(msg, p) and re.search(expect, msg), msg

    return run


def _npz_bomb(key: str, shape: tuple[int, ...]) -> Callable[[Path], Path]:
    def b(d: Path) -> Path:
        p = d / "c.npz"
        _npz_with_header(p, key, shape)
        return p

    return b


def _h5_completion(edit: Callable[[h5py.File, Path], None]) -> Callable[[Path], Path]:
    def b(d: Path) -> Path:
        p = d / "c.h5"
        with h5py.File(p, "w") as f:
            f.create_dataset("obj0/0_0_0/points", data=np.ones((10, 3), np.float32))
            edit(f, d)
        return p

    return b


def _h5_bomb(f: h5py.File, d: Path) -> None:
    f.create_dataset(
        "obj0/0_0_1/points",
        shape=(40_000_000, 3),
        dtype=np.float32,
        chunks=(4096, 3),
        compression="gzip",
    )


def _h5_ext(f: h5py.File, d: Path) -> None:
    with h5py.File(d / "other.h5", "w") as g:
        g.create_dataset("p", data=np.ones((5, 3), np.float32))
    f["obj0/0_0_1/points"] = h5py.ExternalLink(str(d / "other.h5"), "/p")


def _h5_soft(f: h5py.File, d: Path) -> None:
    f["obj0/0_0_1/points"] = h5py.SoftLink("/obj0/0_0_0/points")


def _h5_fifo(f: h5py.File, d: Path) -> None:
    import os

    os.mkfifo(d / "pipe.h5")
    f["obj0/0_0_1"] = h5py.ExternalLink(str(d / "pipe.h5"), "/x")


def _h5_external_raw(f: h5py.File, d: Path) -> None:
    (d / "raw.bin").write_bytes(np.ones((5, 3), np.float32).tobytes())
    f.create_dataset(
        "obj0/0_0_1/points", shape=(5, 3), dtype=np.float32, external=[(str(d / "raw.bin"), 0, 60)]
    )


def _npy_bomb(d: Path) -> Path:
    p = d / "c.npy"
    with open(p, "wb") as fh:
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f4", "fortran_order": False, "shape": (40_000_000, 3)}
        )
        fh.write(b"\0" * 100)
    return p


def _npy_case(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    from scdata.completions import CompletionError, read_completion_file

    p = _npy_bomb(tmp)
    with pytest.raises(CompletionError, match=r"limit of 5,000,000 points") as ei:
        read_completion_file(p, "obj0/0_0_0")
    assert names_file(str(ei.value), p)


COMPLETION_SIZE_CASES: list[Case] = [
    Case(
        "csize_npz_40M_points",
        "completion_size",
        "a small npz declaring 40 M points",
        _completion_case(_npz_bomb("obj0__0_0_0", (40_000_000, 3)), r"limit of 5,000,000 points"),
    ),
    Case(
        "csize_npz_huge_confidence",
        "completion_size",
        "an npz confidence member declaring 1e9 values",
        _completion_case(_npz_bomb("obj0__0_0_0__confidence", (10**9,)), r"limit of 5,000,000|key"),
    ),
    Case(
        "csize_npz_huge_grid",
        "completion_size",
        "a 3000^3 grid member",
        _completion_case(_npz_bomb("obj0__0_0_0", (3000, 3000, 3000)), r"limit of 5,000,000"),
    ),
    Case(
        "csize_npz_mesh_vertices",
        "completion_size",
        "mesh vertices declaring 1e8 rows",
        _completion_case(_npz_bomb("obj0__0_0_0__vertices", (10**8, 3)), r"limit of 5,000,000|key"),
    ),
    Case(
        "csize_npy_40M_points",
        "completion_size",
        "a per-sample .npy declaring 40 M points",
        _npy_case,
    ),
    Case(
        "csize_h5_unwritten_40M",
        "completion_size",
        "an HDF5 completion declaring (4e7, 3), never written",
        _completion_case(_h5_completion(_h5_bomb), r"declares shape|limit"),
    ),
    Case(
        "links_h5_completion_external",
        "links",
        "a completion behind an external link",
        _completion_case(_h5_completion(_h5_ext), r"external link"),
    ),
    Case(
        "links_h5_completion_soft",
        "links",
        "a completion that is a soft link",
        _completion_case(_h5_completion(_h5_soft), r"soft link"),
    ),
    Case(
        "links_h5_completion_fifo",
        "links",
        "an external link to a FIFO (used to hang score)",
        _completion_case(_h5_completion(_h5_fifo), r"external link"),
    ),
    Case(
        "links_h5_completion_external_raw",
        "links",
        "points stored in an external raw file",
        _completion_case(_h5_completion(_h5_external_raw), r"external files"),
    ),
]


def _split_fifo(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """A split file whose ground truth is an external link to a FIFO: ``verify``, ``info`` and
    ``score`` refuse it at once (a reader following the link would block forever). Run as
    subprocesses with a timeout so a regression fails instead of hanging the suite."""
    import os
    import subprocess
    import sys

    p = tmp / "train_views.h5"
    p.write_bytes(GOOD_SPLIT.read_bytes())
    os.mkfifo(tmp / "fifo.h5")
    with h5py.File(p, "r+") as f:
        del f["objects/surface_points"]
        f["objects/surface_points"] = h5py.ExternalLink(str(tmp / "fifo.h5"), "/x")
    comp = tmp / "c.npz"
    np.savez(comp, **{"obj0__0_0_0": np.ones((4, 3), np.float32)})
    for argv in (
        ["verify", str(p)],
        ["info", str(p)],
        ["score", str(p), str(comp), "--out", str(tmp / "s"), "--no-progress", "--frame", "camera"],
    ):
        r = subprocess.run(
            [sys.executable, "-m", "scdata.cli.main", *argv],
            capture_output=True, text=True, timeout=120, cwd=ROOT,
        )  # fmt: skip
        assert r.returncode != 0 and "external link" in (r.stdout + r.stderr), (
            argv,
            r.stdout,
            r.stderr,
        )
        assert "Traceback" not in r.stderr
    assert listing(tmp / "s") == []


LINK_CASES: list[Case] = [
    Case("links_split_gt_fifo", "links", "a split's ground truth linked to a FIFO", _split_fifo),
]


# -- archives and downloads: every size has a limit, every wait a deadline -------------------
class _env:
    """Set environment variables for a block (the limits of scdata.limits read them)."""

    def __init__(self, **kv: str) -> None:
        self.kv = kv
        self.old: dict[str, str | None] = {}

    def __enter__(self) -> None:
        import os

        for k, v in self.kv.items():
            self.old[k] = os.environ.get(k)
            os.environ[k] = v

    def __exit__(self, *exc: object) -> None:
        import os

        for k, v in self.old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _tgz(p: Path, members: list[tuple[str, bytes]]) -> Path:
    import io
    import tarfile

    with tarfile.open(p, "w:gz") as tf:
        for name, data in members:
            ti = tarfile.TarInfo(name)
            ti.size = len(data)
            tf.addfile(ti, io.BytesIO(data))
    return p


def _archive_refused(build: Callable[[Path], Path], expect: str, **env: str) -> Callable[..., None]:
    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        from scdata.fetch import UnsafeArchiveError, safe_extract

        a = build(tmp)
        dest = tmp / "dest"
        with _env(**env), pytest.raises(UnsafeArchiveError) as ei:
            safe_extract(a, dest)
        msg = str(ei.value)
        assert str(a) in msg and re.search(expect, msg), msg
        assert listing(dest) == []  # nothing extracted

    return run


def _gzip_bomb(d: Path) -> Path:
    return _tgz(d / "bomb.tgz", [("x/zeros.bin", b"\0" * (4 << 20))])


def _many_members(d: Path) -> Path:
    return _tgz(d / "many.tgz", [(f"x/f{i}.obj", b"v 0 0 0\n" * 2000) for i in range(100)])


def _zip_bomb(d: Path) -> Path:
    import zipfile

    p = d / "bomb.zip"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("x/zeros.bin", b"\0" * (4 << 20))
    return p


def _sparse_member(d: Path) -> Path:
    import shutil
    import subprocess

    tar = shutil.which("tar")
    if tar is None:
        pytest.skip("GNU tar is needed to make a sparse member")
    src = d / "srcdir"
    src.mkdir()
    with open(src / "huge.bin", "wb") as f:
        f.truncate(50 << 30)  # 50 GB apparent, no blocks
    p = d / "sparse.tgz"
    r = subprocess.run([tar, "-cSzf", str(p), "-C", str(src), "huge.bin"], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"tar cannot write sparse members here: {r.stderr!r}")
    (src / "huge.bin").unlink()
    return p


ARCHIVE_CASES: list[Case] = [
    Case(
        "archive_gzip_bomb",
        "archive",
        "a tgz expanding 4 MB of zeros past a 1 MB budget",
        _archive_refused(
            _gzip_bomb, r"would extract to .* above the limit", SCDATA_MAX_EXTRACT_BYTES="1000000"
        ),
    ),
    Case(
        "archive_many_members",
        "archive",
        "100 members summing past the budget",
        _archive_refused(
            _many_members,
            r"would extract to .* above the limit",
            SCDATA_MAX_EXTRACT_BYTES="1000000",
        ),
    ),
    Case(
        "archive_zip_bomb",
        "archive",
        "a zip expanding past the budget",
        _archive_refused(
            _zip_bomb, r"would extract to .* above the limit", SCDATA_MAX_EXTRACT_BYTES="1000000"
        ),
    ),
    Case(
        "archive_sparse_50GB",
        "archive",
        "a sparse member of 50 GB apparent size",
        _archive_refused(_sparse_member, r"sparse file|above the limit"),
    ),
]


class _SlowServer:
    """A loopback HTTP server with hostile behaviours: ``trickle`` (one byte per 0.2 s),
    ``huge`` (announces more than the limit), ``endless`` (no length, never stops)."""

    def __init__(self) -> None:
        import http.server
        import threading
        import time

        class H(http.server.BaseHTTPRequestHandler):
            def log_message(self, *a: object) -> None:
                pass

            def do_GET(self) -> None:
                try:
                    if self.path == "/trickle":
                        self.send_response(200)
                        self.send_header("Content-Length", "1000")
                        self.end_headers()
                        for _ in range(1000):
                            self.wfile.write(b"x")
                            self.wfile.flush()
                            time.sleep(0.2)
                    elif self.path == "/huge":
                        self.send_response(200)
                        self.send_header("Content-Length", str(10**12))
                        self.end_headers()
                        self.wfile.write(b"x" * 10)
                    elif self.path == "/endless":
                        self.send_response(200)
                        self.end_headers()
                        for _ in range(10_000):
                            self.wfile.write(b"y" * 4096)
                    self.close_connection = True
                except OSError:
                    pass  # the client gave up: good

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), H)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def _fetch_case(path: str, expect: str, keep_part: bool, **env: str) -> Callable[..., None]:
    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        from scdata.fetch import FetchError, download

        srv = _SlowServer()
        dest = tmp / "a.tgz"
        try:
            with _env(**env), pytest.raises(FetchError) as ei:
                download(f"{srv.url}{path}", dest, progress=False, timeout=10)
        finally:
            srv.close()
        msg = str(ei.value)
        assert path in msg and re.search(expect, msg), msg
        assert not dest.exists()  # nothing with the final name
        part = dest.with_name(dest.name + ".part")
        assert part.exists() == keep_part
        if keep_part:
            assert part.stat().st_size > 0  # what arrived is kept for the rerun to resume

    return run


FETCH_CASES: list[Case] = [
    Case(
        "fetch_trickle_deadline",
        "fetch",
        "a server sending one byte per 0.2 s",
        _fetch_case(
            "/trickle", r"longer than its deadline \(1 s", True, SCDATA_MAX_FETCH_SECONDS="1"
        ),
    ),
    Case(
        "fetch_trickle_stall",
        "fetch",
        "a server sending one byte per 0.2 s: stalled long before the deadline",
        _fetch_case(
            "/trickle",
            r"the download stalled: \d+ bytes in the last 1 s \(fewer than 65,536 in 1 s, "
            r"SCDATA_MAX_FETCH_STALL_SECONDS\) .*rerun to resume",
            True,
            SCDATA_MAX_FETCH_STALL_SECONDS="1",
        ),
    ),
    Case(
        "fetch_announces_too_much",
        "fetch",
        "Content-Length of 1 TB",
        _fetch_case("/huge", r"announces .* above the limit", False),
    ),
    Case(
        "fetch_endless_stream",
        "fetch",
        "a response with no length that never ends",
        _fetch_case(
            "/endless", r"more than 100,000 bytes", True, SCDATA_MAX_DOWNLOAD_BYTES="100000"
        ),
    ),
]


# -- issue 24, nothing silent: a model that ends its process ---------------------------------
CRASHING_ADAPTER = """
import ctypes, os, signal
import numpy as np
from scdata.adapters import InputSpec, PointsOutput


class Crash:
    input_spec = InputSpec(n_points=64, frame="camera")
    name = "crash"

    def __init__(self, how="exit0", bad=""):
        self.how, self.bad = how, bad

    def complete(self, inputs):
        if any(i.sample_id == self.bad for i in inputs):
            if self.how == "exit0":
                os._exit(0)
            if self.how == "segv":
                ctypes.string_at(0)
            os.kill(os.getpid(), signal.SIGKILL)  # what the kernel's OOM killer does
        return [PointsOutput(i.points) for i in inputs]
"""


def _model_dies(how: str, says: str, jobs: int = 1) -> Callable[..., None]:
    """``bench`` with a model that ends its own process on one sample (``os._exit(0)``, a
    segfault, SIGKILL as from the OOM killer): before, bench ended with it (exit 0, no report);
    now that batch fails with the reason, the others are scored, --strict exits 1, and a rerun
    resumes the committed chunks."""

    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        from scdata.runs.files import read_rows_csv

        (tmp / "crash.py").write_text(CRASHING_ADAPTER)
        with open_split(good["split"] / "holdout_views.h5") as sp:
            ids = sp.sample_ids()
        assert len(ids) >= 2
        out = tmp / "report"
        argv = ["bench", str(good["split"]), "--adapter", f"{tmp / 'crash.py'}:Crash",
                "--adapter-arg", f"how={how}", "--adapter-arg", f"bad={ids[1]}",
                "--splits", "holdout_views", "--batch-size", "2", "--chunk-size", "2",
                "--no-plots", "--no-progress", "--strict", "--out", str(out),
                "-j", str(jobs)]  # fmt: skip
        rc, so, se = _cli(argv, capsys)
        assert rc == 1, (rc, so, se)
        assert "Traceback" not in se
        rows = {r["sample_id"]: r for r in read_rows_csv(out / "scores.csv")}
        assert set(rows) == set(ids)
        assert rows[ids[1]]["status"] == "failed"
        assert re.search(says, rows[ids[1]]["reason"]), rows[ids[1]]["reason"]
        assert all(rows[i]["status"] == "ok" for i in ids if i != ids[1])
        assert ids[1] in (out / "failures.csv").read_text()
        prov = json.loads((out / "provenance.json").read_text())
        assert prov["isolation"] == {"crash": "child process"}
        before = (out / "scores.csv").read_text()
        rc, so, se = _cli(argv, capsys)
        assert rc == 1 and "chunks resumed" in se, se
        assert (out / "scores.csv").read_text() == before

    return run


def _copy_split(good: dict[str, Path], tmp: Path) -> Path:
    import shutil

    d = tmp / "split"
    shutil.copytree(good["split"], d)
    return d


def _bench_split_swapped(
    tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    """holdout_models.h5 that holds the training views: bench refused it, naming both names;
    --no-verify runs and says so in the provenance."""
    d = _copy_split(good, tmp)
    (d / "holdout_models.h5").write_bytes((d / "train_views.h5").read_bytes())
    out = tmp / "report"
    argv = ["bench", str(d), "--adapter", "partial", "--splits", "holdout_models", "--limit", "1",
            "--no-plots", "--no-progress", "--out", str(out)]  # fmt: skip
    rc, so, se = _cli(argv, capsys)
    assert rc == 2, (rc, so, se)
    assert "holds split 'train_views'" in se and "says 'holdout_models'" in se, se
    assert "--no-verify" in se and "Traceback" not in se
    assert not (out / "scores.csv").exists()
    rc, so, se = _cli([*argv, "--no-verify"], capsys)
    assert rc == 0, (rc, so, se)
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["split_checks"].startswith("skipped (--no-verify)")


def _score_split_changed(
    tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    """A split file whose points were changed after `scdata split` (its sha256 is not the
    manifest's): score refused it, naming both hashes; unchanged files are checked and
    recorded in the provenance."""
    d = _copy_split(good, tmp)
    f = d / "train_views.h5"
    comp = tmp / "c.npz"
    np.savez(comp, **{"obj0__0_0_0": np.ones((4, 3), np.float32)})
    argv = ["score", str(f), str(comp), "--frame", "camera", "--no-progress", "--no-plots"]
    rc, so, se = _cli([*argv, "--out", str(tmp / "ok")], capsys)
    assert rc in (0, 1), (rc, se)  # scored (most samples missing)
    prov = json.loads((tmp / "ok" / "provenance.json").read_text())
    (rec,) = prov["split_checks"].values()
    assert rec["manifest"] == str(d / "manifest.json") and "sha256 = manifest" in rec["checked"]
    with h5py.File(f, "r+") as h:
        pts = h["partial/points"]
        pts[0] = pts[0] + np.float32(0.5)
    from scdata.jobs import sha256_file

    want = json.loads((d / "manifest.json").read_text())["splits"]["train_views"]["sha256"]
    out = tmp / "scores"
    rc, so, se = _cli([*argv, "--out", str(out)], capsys)
    assert rc == 2, (rc, so, se)
    assert f"sha256 {sha256_file(f)} differs from '{want}'" in se and "manifest.json" in se, se
    assert listing(out) == []
    rc, so, se = _cli([*argv, "--out", str(out), "--no-verify"], capsys)
    assert rc in (0, 1) and (out / "scores.csv").is_file(), se
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["split_checks"].startswith("skipped (--no-verify)"), prov["split_checks"]


def _score_split_renamed(
    tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    d = _copy_split(good, tmp)
    (d / "val.h5").write_bytes((d / "holdout_views.h5").read_bytes())
    comp = tmp / "c.npz"
    np.savez(comp, **{"obj0__0_0_0": np.ones((4, 3), np.float32)})
    out = tmp / "scores"
    rc, so, se = _cli(["score", str(d / "val.h5"), str(comp), "--out", str(out),
                       "--frame", "camera", "--no-progress"], capsys)  # fmt: skip
    assert rc == 2, (rc, so, se)
    assert "holds split 'holdout_views'" in se and "its file name says 'val'" in se, se
    assert listing(out) == []


VERIFY_CASES: list[Case] = [
    Case(
        "verify_bench_holdout_models_is_train_views",
        "verify",
        "bench on a holdout_models.h5 holding the training views",
        _bench_split_swapped,
    ),
    Case(
        "verify_score_points_changed",
        "verify",
        "score on a split file changed after it was written (sha256 != manifest)",
        _score_split_changed,
    ),
    Case(
        "verify_score_renamed_split",
        "verify",
        "score on holdout_views saved as val.h5",
        _score_split_renamed,
    ),
]


# -- issue 24: flags that did nothing, tracebacks, errors that hid the culprit ------------------
def _scores_csv(p: Path, values: list[str]) -> Path:
    rows = ["sample_id,split,status,jaccard_surface_varley"]
    rows += [f"o/{i}_0_0,train_views,ok,{v}" for i, v in enumerate(values)]
    p.write_text("\n".join(rows) + "\n")
    return p


def _compare_case(make_a: Callable[[Path], Path], expect: str) -> Callable[..., None]:
    """``compare A B`` where A is damaged: exit 2, the message names A and what is wrong."""

    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        a = make_a(tmp)
        b = _scores_csv(tmp / "b.csv", ["0.5", "0.6", "0.7"])
        out = tmp / "cmp"
        rc, so, se = _cli(["compare", str(a), str(b), "--out", str(out), "--no-plots"], capsys)
        assert rc == 2, (rc, so, se)
        assert str(a) in se and re.search(expect, se), se
        assert "Traceback" not in se and listing(out) == []

    return run


def _text_metric(tmp: Path) -> Path:
    return _scores_csv(tmp / "a.csv", ["0.5", "high", "0.7"])


def _huge_field(tmp: Path) -> Path:
    return _scores_csv(tmp / "a.csv", ["0.5", "x" * 200_000, "0.7"])


def _nul_csv(tmp: Path) -> Path:
    p = tmp / "a.csv"
    p.write_bytes(b"\0" * 4096)
    return p


def _fetch_manifest_case(record: Any, expect: str) -> Callable[..., None]:
    """``fetch`` into a folder whose fetch_manifest.json holds a bad archive record: exit 2
    naming the manifest and the archive (was: TypeError / KeyError traceback); no network."""

    def run(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
        out = tmp / "ycb"
        out.mkdir()
        name = "001_chips_can_google_16k.tgz"
        m = {"format": "scdata-fetch-manifest", "archives": {name: record}, "extracted": {}}
        (out / "fetch_manifest.json").write_text(json.dumps(m))
        (out / "archives").mkdir()
        (out / "archives" / name).write_bytes(b"not checked yet")  # what made rec["sha256"] run
        rc, so, se = _cli(["fetch", "ycb", "--objects", "001_chips_can", "--out", str(out),
                           "--base-url", "http://127.0.0.1:9", "--no-progress"], capsys)  # fmt: skip
        assert rc == 2, (rc, so, se)
        assert "fetch_manifest.json" in se and name in se and re.search(expect, se), se
        assert "Traceback" not in se

    return run


def _fetch_comma_list(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """``fetch ycb --objects a,b``: two objects, each tried on its own (was: one object named
    'a,b'); no network (nothing listens on port 9)."""
    rc, so, se = _cli(["fetch", "ycb", "--objects", "001_chips_can,002_master_chef_can",
                       "--out", str(tmp / "ycb"), "--base-url", "http://127.0.0.1:9",
                       "--no-progress"], capsys)  # fmt: skip
    assert rc == 1 and "0 ok, 2 failed" in so, (rc, so, se)
    assert "FAILED 001_chips_can (" in se and "FAILED 002_master_chef_can (" in se, se
    assert "Traceback" not in se


def _h5_nonutf8_attr(d: Path) -> Path:
    p = d / "c.h5"
    with h5py.File(p, "w") as f:
        f.attrs["frame"] = np.bytes_(b"cam\xff\xfera")
        f.create_dataset("obj0/0_0_0", data=np.ones((4, 3), np.float32))
    return p


def _ply_declaring(d: Path) -> Path:
    """A PLY point cloud whose header declares 20 M vertices (a few bytes of body)."""
    p = d / "obj0" / "0_0_0.ply"
    p.parent.mkdir(parents=True)
    p.write_text("ply\nformat ascii 1.0\nelement vertex 20000000\nproperty float x\n"
                 "property float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n")  # fmt: skip
    return p.parent.parent


def _obj_declaring(d: Path) -> Path:
    p = d / "obj0" / "0_0_0.obj"
    p.parent.mkdir(parents=True)
    p.write_text("v 0 0 0\n" * 30 + "f 1 2 3\n")
    return p.parent.parent


def _obj_counted(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """An .obj has no header: its v / f lines are counted (in blocks) before it is read."""
    from scdata.completions import CompletionError, read_completion_file

    p = _obj_declaring(tmp) / "obj0" / "0_0_0.obj"
    with _env(SCDATA_MAX_COMPLETION_POINTS="10"), pytest.raises(CompletionError) as ei:
        read_completion_file(p, "obj0/0_0_0")
    assert str(p) in str(ei.value) and "30 declared vertex entries" in str(ei.value), ei.value
    assert read_completion_file(p, "obj0/0_0_0").kind == "mesh"  # under the default limit


HUGE_INPUT_ADAPTER = """
from scdata.adapters import InputSpec, PointsOutput


class Huge:
    name = "huge"
    input_spec = InputSpec(n_points=10**9, frame="camera")

    def complete(self, inputs):
        return [PointsOutput(i.points) for i in inputs]
"""


def _huge_input_spec(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """An adapter asking for 10^9 input points is refused at once against the stated limit
    (was: every sample failed with "Unable to allocate 7.45 GiB")."""
    (tmp / "huge.py").write_text(HUGE_INPUT_ADAPTER)
    out = tmp / "report"
    rc, so, se = _cli(["bench", str(good["split"]), "--adapter", f"{tmp / 'huge.py'}:Huge",
                       "--splits", "holdout_views", "--no-progress", "--out", str(out)], capsys)  # fmt: skip
    assert rc == 2, (rc, so, se)
    assert re.search(r"input_spec.n_points \(1,000,000,000\) is above the limit of 1,000,000 .*"
                     r"SCDATA_MAX_INPUT_POINTS", se), se  # fmt: skip
    assert not (out / "scores.csv").exists()


def _split_no_val(tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """``split --val-objects 0``: written without validation (an empty val.h5), and said so
    (was: refused as "empty split(s): val")."""
    out = tmp / "split"
    rc, so, se = _cli(["split", str(good["shards"]), "--out", str(out), "--val-objects", "0",
                       "--holdout-fraction", "0.3"], capsys)  # fmt: skip
    assert rc == 0, (rc, so, se)
    assert "val.h5 is empty: no validation split (--val-objects 0)" in so, so
    with open_split(out / "val.h5") as sp:
        assert len(sp) == 0
    m = json.loads((out / "manifest.json").read_text())
    assert m["splits"]["val"]["n_samples"] == 0 and m["splits"]["train_views"]["n_samples"] > 0


def _published_list_without_val(
    tmp: Path, good: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    """A sample list without a validation split (as USN's built YAML): the refusal names
    --val-objects 0 and --as-published; with --val-objects 0 it is written."""
    from scdata.splits.assign import SplitConfig, SplitLists, assign
    from scdata.splits.writer import scan_shards

    objs = [e.info for e in scan_shards(good["shards"])]
    ids = {o.name: [f"{o.name}/{v}" for v in o.view_ids] for o in objs}
    a, b = sorted(ids)[:2]
    lists = SplitLists(samples={"train_views": ids[a][:-1], "holdout_views": ids[a][-1:],
                                "holdout_models": ids[b]}, source="usn_built.yaml")  # fmt: skip
    with pytest.raises(SplitError) as ei:
        assign(objs, SplitConfig(), lists)
    msg = str(ei.value)
    assert "usn_built.yaml has no validation split" in msg and "--val-objects 0" in msg, msg
    assert "--as-published" in msg, msg
    got = assign(objs, SplitConfig(n_val_objects=0), lists)
    assert got.samples["val"] == [] and got.samples["holdout_models"] == ids[b]


SILENT_CASES: list[Case] = [
    Case(
        "silent_score_normalization_with_camera_frame",
        "silent",
        "score --normalization gt_bbox --frame camera",
        _score_arg(
            ["--normalization", "gt_bbox"],
            r"normalization 'gt_bbox' \(--normalization\) applies only to frame "
            r"'normalized' \(--frame normalized\); with frame 'camera' it would do nothing",
        ),
    ),
    Case(
        "silent_compare_text_metric",
        "silent",
        "compare on a CSV whose metric column holds text",
        _compare_case(
            _text_metric,
            r"column 'jaccard_surface_varley' holds text, not numbers, "
            r"in 1 of 3 rows \(first: 'o/1_0_0' = 'high'\)",
        ),
    ),
    Case(
        "silent_compare_huge_field",
        "silent",
        "compare on a CSV with a 200 kB field",
        _compare_case(_huge_field, r"not a readable scores CSV \(field larger than field limit"),
    ),
    Case(
        "silent_compare_nul_csv",
        "silent",
        "compare on a NUL-filled CSV",
        _compare_case(_nul_csv, r"not a readable scores CSV \(it holds NUL bytes"),
    ),
    Case(
        "silent_fetch_record_string",
        "silent",
        "fetch manifest: an archive record is a string",
        _fetch_manifest_case("abc", r"record of archive .* is a str"),
    ),
    Case(
        "silent_fetch_record_no_sha",
        "silent",
        "fetch manifest: a record without its sha256",
        _fetch_manifest_case({"url": "x"}, r"record of archive .* has no 'sha256'"),
    ),
    Case(
        "silent_render_seed_negative",
        "silent",
        "render --seed -1",
        _render_arg(
            ["--seed", "-1"], r"argument --seed: must be an integer in 0\.\.4294967295, got -1"
        ),
    ),
    Case(
        "silent_score_seed_negative",
        "silent",
        "score --seed -1",
        _score_arg(
            ["--seed", "-1"], r"argument --seed: must be an integer in 0\.\.4294967295, got -1"
        ),
    ),
    Case(
        "silent_completions_nonutf8_attribute",
        "silent",
        "a completions HDF5 whose frame attribute is not UTF-8",
        _completion_case(_h5_nonutf8_attr, r"attribute 'frame' is not UTF-8 text"),
    ),
    Case(
        "silent_ply_declaring_20M_points",
        "silent",
        "a .ply completion declaring 20 M vertices",
        _completion_case(
            _ply_declaring,
            r"20,000,000 declared vertex entries\): declares an "
            r"array of shape \(20000000, 3\), above the limit",
        ),
    ),
    Case(
        "silent_obj_counted_before_reading",
        "silent",
        "an .obj completion above the limit",
        _obj_counted,
    ),
    Case(
        "silent_adapter_asks_1e9_points",
        "silent",
        "an adapter whose InputSpec asks 10^9 points",
        _huge_input_spec,
    ),
    Case("silent_split_val_objects_zero", "silent", "split --val-objects 0", _split_no_val),
    Case(
        "silent_split_list_without_val",
        "silent",
        "a sample list with no validation split",
        _published_list_without_val,
    ),
    Case(
        "silent_split_defaults_leave_train_empty",
        "silent",
        "4 objects with the defaults (1 held out, 4 validation objects)",
        _split_arg(
            [],
            r"1 held out \(--holdout-fraction 0.25\) and 3 for validation "
            r"\(--val-objects 4\) leave no object for training: use --val-objects 2 "
            r"or fewer",
        ),
    ),
    Case(
        "silent_render_objects_comma_list",
        "silent",
        "render --objects mug,mugg",
        _render_arg(["--objects", "mug,mugg"], r"unknown built-in objects \['mugg'\]"),
    ),
    Case("silent_fetch_objects_comma_list", "silent", "fetch --objects a,b", _fetch_comma_list),
]


MODEL_CASES: list[Case] = [
    Case(f"model_{how}", "model", what, _model_dies(how, says))
    for how, what, says in [
        ("exit0", "an adapter calling os._exit(0)", r"exited with status 0 \(os._exit"),
        ("segv", "an adapter that segfaults", r"killed by SIGSEGV \(a segmentation fault"),
        (
            "kill",
            "an adapter killed by SIGKILL (out of memory)",
            r"killed by SIGKILL \(out of memory",
        ),
    ]
] + [
    Case(
        "model_exit0_j2",
        "model",
        "an adapter calling os._exit(0), bench -j 2 (the model's process under a worker)",
        _model_dies("exit0", r"exited with status 0 \(os._exit", jobs=2),
    )
]


CASES: list[Case] = (
    CLI_CASES
    + MANIFEST_CASES
    + OWNERSHIP_CASES
    + MESH_UNIT_CASES
    + COMPLETION_SIZE_CASES
    + LINK_CASES
    + ARCHIVE_CASES
    + FETCH_CASES
    + MODEL_CASES
    + VERIFY_CASES
    + SILENT_CASES
)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_case(
    tmp_path: Path, case: Case, good: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    case.run(tmp_path, good, capsys)


def kinds_per_family() -> dict[str, int]:
    """How many kinds of hostile input the sweep tries, per family (README, issue report)."""
    from collections import Counter

    c: Counter[str] = Counter(b.category for b in BAD_INPUTS)
    c.update(x.family for x in CASES)
    return dict(sorted(c.items()))


def test_at_least_150_kinds() -> None:
    names = [b.name for b in BAD_INPUTS] + [c.name for c in CASES]
    assert len(set(names)) == len(names)
    fam = kinds_per_family()
    assert sum(fam.values()) >= 150, fam
    assert all(n >= 1 for n in fam.values()), fam
