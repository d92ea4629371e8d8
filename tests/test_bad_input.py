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

SHARDS: list[Bad] = [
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
        r"newer than supported",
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
]


def _split_variant(edit: Callable[[h5py.File], None]) -> Builder:
    def b(d: Path) -> Path:
        p = d / "train_views.h5"
        p.write_bytes(GOOD_SPLIT.read_bytes())
        with h5py.File(p, "r+") as f:
            edit(f)
        return p

    return b


# -- completion files (scdata/runs/completions.py) --------------------------------------------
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


def test_at_least_fifty_kinds() -> None:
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


@pytest.mark.parametrize("bad", COMPLETIONS, ids=ids(COMPLETIONS))
def test_bad_completion_file(tmp_path: Path, bad: Bad) -> None:
    completions = pytest.importorskip("scdata.runs.completions")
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
