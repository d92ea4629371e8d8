"""A loopback HTTP server the tests start (127.0.0.1 only, bounded, stops itself) and the small
archives it serves (tiny meshes in YCB's google_16k layout)."""

from __future__ import annotations

import hashlib
import io
import tarfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
import yaml

#: The server shuts itself down after this many seconds whatever the test does.
SERVER_LIFETIME_S = 120.0


@dataclass
class Served:
    files: dict[str, bytes] = field(default_factory=dict)
    #: path -> bytes sent before the response stalls (until `release` is set): to kill mid-download
    stall_after: dict[str, int] = field(default_factory=dict)
    release: threading.Event = field(default_factory=threading.Event)
    requests: list[tuple[str, str | None]] = field(default_factory=list)  # (path, Range header)


class LoopbackServer:
    def __init__(self) -> None:
        self.served = Served()
        served = self.served

        class Handler(BaseHTTPRequestHandler):
            timeout = 10  # a stuck client cannot hold a handler thread for long

            def log_message(self, *a: Any) -> None:
                pass

            def do_GET(self) -> None:
                rng = self.headers.get("Range")
                served.requests.append((self.path, rng))
                data = served.files.get(self.path)
                if data is None:
                    self.send_error(404)
                    return
                start = 0
                if rng and rng.startswith("bytes=") and rng.endswith("-"):
                    start = int(rng[6:-1])
                    if start >= len(data):
                        self.send_error(416)
                        return
                    self.send_response(206)
                    self.send_header("Content-Range", f"bytes {start}-{len(data) - 1}/{len(data)}")
                else:
                    self.send_response(200)
                self.send_header("Content-Length", str(len(data) - start))
                self.end_headers()
                body = data[start:]
                cut = served.stall_after.get(self.path)
                try:
                    if cut is not None and not served.release.is_set():
                        self.wfile.write(body[:cut])
                        self.wfile.flush()
                        served.release.wait(30)  # the client is killed meanwhile
                        return
                    self.wfile.write(body)
                except (BrokenPipeError, ConnectionResetError):
                    pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self._timer = threading.Timer(SERVER_LIFETIME_S, self.stop)
        self._timer.daemon = True

    def start(self) -> LoopbackServer:
        self._thread.start()
        self._timer.start()
        return self

    def stop(self) -> None:
        self.served.release.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        self._timer.cancel()


@pytest.fixture
def server() -> Iterator[LoopbackServer]:
    s = LoopbackServer().start()
    try:
        yield s
    finally:
        s.stop()


def ycb_archive(object_id: str, size: float = 0.05, kind: str = "box", padding: int = 0) -> bytes:
    """A .tgz like YCB's ``<id>_google_16k.tgz`` holding a tiny mesh as nontextured.ply
    (``padding``: bytes of seeded noise in a texture file, to make a download take chunks)."""
    if kind == "box":
        mesh = trimesh.creation.box(extents=(size, 0.7 * size, 1.3 * size))
    else:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size / 2)
    ply = mesh.export(file_type="ply")
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tf:
        for name, data in (
            (f"{object_id}/google_16k/nontextured.ply", ply),
            (f"{object_id}/google_16k/kinbody.xml", b"<KinBody/>"),
            (
                f"{object_id}/google_16k/texture_map.png",
                np.random.default_rng(0).bytes(padding),
            ),
        ):
            ti = tarfile.TarInfo(name)
            ti.size = len(data)
            ti.mtime = 0
            tf.addfile(ti, io.BytesIO(data))
    return buf.getvalue()


def sha(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def recipe_doc(
    server_url: str,
    archives: dict[str, bytes],
    pins: dict[str, str] | None = None,
    views: str = "first:2",
    split: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A recipe of the served archives (+ one built-in object), raycast, few views."""
    pins = pins if pins is not None else {k: sha(v) for k, v in archives.items()}
    objects: list[dict[str, Any]] = [
        {
            "name": oid,
            "url": f"{{mirror}}/data/google/{oid}_google_16k.tgz",
            "sha256": pins[oid],
            "member": f"{oid}/google_16k/nontextured.ply",
            "source": "ycb",
        }
        for oid in archives
    ]
    objects.append({"name": "orange", "builtin": "orange"})
    return {
        "format": "scdata-recipe",
        "version": 1,
        "name": "tiny",
        "description": "test recipe",
        "mirrors": {"mirror": server_url},
        "objects": objects,
        "render": {
            "views": views,
            "renderer": "raycast",
            "seed": 0,
            "n_surface_points": 256,
            "occupancy_resolution": 16,
        },
        "splits": {
            "default": split
            or {"seed": 0, "holdout_fraction": 0.34, "n_val_objects": 1, "train_view_fraction": 0.5}
        },
    }


def serve(server: LoopbackServer, archives: dict[str, bytes]) -> None:
    for oid, data in archives.items():
        server.served.files[f"/data/google/{oid}_google_16k.tgz"] = data


def write_recipe(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def mtimes(root: Path) -> dict[str, int]:
    return {
        str(p.relative_to(root)): p.stat().st_mtime_ns
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.name.endswith(".lock") and ".lock" not in p.name
    }


def wait_for(pred: Any, timeout: float = 60.0) -> bool:
    t = time.monotonic()
    while time.monotonic() - t < timeout:
        if pred():
            return True
        time.sleep(0.05)
    return False


def assert_same_arrays(a: Path, b: Path, skip: tuple[str, ...] = ("objects/shard_sha256",)) -> int:
    """Every dataset of two HDF5 files equal (dtype, shape, values), attributes aside; ``skip``:
    datasets allowed to differ (``objects/shard_sha256`` is the hash of the shard *file*, whose
    attributes hold the recipe hash and mesh path). Returns the number compared."""
    import h5py
    import numpy as np

    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        na: list[str] = []
        nb: list[str] = []
        fa.visititems(lambda k, o: na.append(k) if isinstance(o, h5py.Dataset) else None)
        fb.visititems(lambda k, o: nb.append(k) if isinstance(o, h5py.Dataset) else None)
        assert sorted(na) == sorted(nb), f"{a.name}: {set(na) ^ set(nb)}"
        n = 0
        for k in na:
            if k in skip:
                continue
            x, y = fa[k][()], fb[k][()]
            assert x.dtype == y.dtype and x.shape == y.shape, f"{a.name}:{k}"
            np.testing.assert_array_equal(x, y, err_msg=f"{a.name}:{k}")
            n += 1
    return n
