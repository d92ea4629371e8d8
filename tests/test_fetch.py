"""``scdata fetch ycb`` against a local HTTP server (127.0.0.1) serving archives built here.

Never touches the internet: every URL is the loopback server's. It supports HTTP Range, can
cut a response short (an interrupted download) and counts requests.
"""

from __future__ import annotations

import hashlib
import http.server
import io
import json
import stat
import tarfile
import threading
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from scdata.cli.main import main
from scdata.fetch import (
    MANIFEST,
    FetchError,
    UnsafeArchiveError,
    archive_url,
    fetch_object_list,
    fetch_ycb,
    safe_extract,
)

OBJ_TEXT = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


class Server:
    def __init__(self) -> None:
        self.files: dict[str, bytes] = {}
        self.truncate: dict[str, int] = {}  # path -> bytes to send before dropping the line
        self.requests: list[tuple[str, str | None]] = []  # (path, Range header)
        srv = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *a: object) -> None:
                pass

            def do_GET(self) -> None:
                rng = self.headers.get("Range")
                srv.requests.append((self.path, rng))
                data = srv.files.get(self.path)
                if data is None:
                    self.send_error(404)
                    return
                start = 0
                if rng and rng.startswith("bytes=") and rng.endswith("-"):
                    start = int(rng[6:-1])
                    if start >= len(data):
                        self.send_response(416)
                        self.send_header("Content-Range", f"bytes */{len(data)}")
                        self.end_headers()
                        return
                    self.send_response(206)
                    self.send_header("Content-Range", f"bytes {start}-{len(data) - 1}/{len(data)}")
                else:
                    self.send_response(200)
                body = data[start:]
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                cut = srv.truncate.pop(self.path, None)
                self.wfile.write(body if cut is None else body[:cut])
                if cut is not None:
                    self.close_connection = True

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def put(self, url: str, data: bytes) -> None:
        self.files[url[len(self.url) :]] = data

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def server() -> Iterator[Server]:
    s = Server()
    try:
        yield s
    finally:
        s.close()


def tgz(members: list[tuple[tarfile.TarInfo, bytes | None]]) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tf:
        for ti, data in members:
            if data is not None:
                ti.size = len(data)
                tf.addfile(ti, io.BytesIO(data))
            else:
                tf.addfile(ti)
    return buf.getvalue()


def file_member(name: str, data: bytes) -> tuple[tarfile.TarInfo, bytes]:
    ti = tarfile.TarInfo(name)
    ti.mode = 0o644
    return ti, data


def special(name: str, typ: bytes, linkname: str = "") -> tuple[tarfile.TarInfo, None]:
    ti = tarfile.TarInfo(name)
    ti.type = typ
    ti.linkname = linkname
    return ti, None


def google_archive(oid: str, extra: bytes = b"") -> bytes:
    return tgz(
        [
            file_member(f"{oid}/google_16k/textured.obj", OBJ_TEXT + extra),
            file_member(f"{oid}/google_16k/texture_map.png", b"\x89PNG fake" * 100),
        ]
    )


def serve_ycb(server: Server, ids: list[str]) -> None:
    server.put(f"{server.url}/data/objects.json", json.dumps({"objects": ids}).encode())
    for i, oid in enumerate(ids):
        server.put(archive_url(oid, "google_16k", server.url), google_archive(oid, b"#%d" % i))


def test_urls_follow_the_ycb_layout() -> None:
    b = "https://ycb-benchmarks.s3.amazonaws.com"
    assert archive_url("006_mustard_bottle", "google_16k") == (
        f"{b}/data/google/006_mustard_bottle_google_16k.tgz"
    )
    assert archive_url("006_mustard_bottle", "poisson") == (
        f"{b}/data/berkeley/006_mustard_bottle/006_mustard_bottle_berkeley_meshes.tgz"
    )
    with pytest.raises(FetchError, match="invalid YCB object id"):
        archive_url("../etc", "google_16k")
    with pytest.raises(FetchError, match="unknown kind"):
        archive_url("006_mustard_bottle", "google_64k")


def test_fetch_extract_manifest_and_rerun(server: Server, tmp_path: Path) -> None:
    ids = ["002_master_chef_can", "006_mustard_bottle", "011_banana"]
    serve_ycb(server, ids)
    assert fetch_object_list(server.url) == ids
    out = tmp_path / "ycb"
    res = fetch_ycb(ids[:2], out, base_url=server.url, progress=False)
    assert [r.status for r in res] == ["fetched", "fetched"]
    for i, oid in enumerate(ids[:2]):
        mesh = out / oid / "google_16k" / "textured.obj"
        assert mesh.read_bytes() == OBJ_TEXT + b"#%d" % i
    m = json.loads((out / MANIFEST).read_text())
    name = f"{ids[0]}_google_16k.tgz"
    data = server.files[f"/data/google/{name}"]
    assert m["archives"][name]["sha256"] == hashlib.sha256(data).hexdigest()
    assert m["archives"][name]["bytes"] == len(data)
    n_req = len(server.requests)
    again = fetch_ycb(ids[:2], out, base_url=server.url, progress=False)
    assert [r.status for r in again] == ["present", "present"]
    assert len(server.requests) == n_req  # verified locally, nothing downloaded
    # no --objects: everything the server lists
    allr = fetch_ycb(None, out, base_url=server.url, progress=False)
    assert [r.status for r in allr] == ["present", "present", "fetched"]
    assert not list(out.glob(".extract-*")) and not list(out.glob("**/*.part"))


def test_interrupted_download_resumes_with_range(server: Server, tmp_path: Path) -> None:
    oid = "003_cracker_box"
    serve_ycb(server, [oid])
    path = f"/data/google/{oid}_google_16k.tgz"
    full = server.files[path]
    server.truncate[path] = len(full) // 2
    out = tmp_path / "ycb"
    (r,) = fetch_ycb([oid], out, base_url=server.url, progress=False)
    assert r.status == "failed" and "rerun to resume" in (r.error or "")
    part = out / "archives" / f"{oid}_google_16k.tgz.part"
    assert part.stat().st_size == len(full) // 2
    assert not (out / oid).exists()  # nothing extracted from a partial download
    (r,) = fetch_ycb([oid], out, base_url=server.url, progress=False)
    assert r.status == "fetched"
    assert server.requests[-1] == (path, f"bytes={len(full) // 2}-")
    assert (out / "archives" / f"{oid}_google_16k.tgz").read_bytes() == full
    assert r.archive_sha256 == hashlib.sha256(full).hexdigest()


def test_checksums_verified_on_rerun(server: Server, tmp_path: Path) -> None:
    oid = "004_sugar_box"
    serve_ycb(server, [oid])
    out = tmp_path / "ycb"
    fetch_ycb([oid], out, base_url=server.url, progress=False)
    arch = out / "archives" / f"{oid}_google_16k.tgz"
    good = arch.read_bytes()
    arch.write_bytes(b"corrupted on disk")  # local damage: fetched again, matches the record
    (r,) = fetch_ycb([oid], out, base_url=server.url, progress=False)
    assert r.status == "fetched" and arch.read_bytes() == good
    # the server now sends something else: refused (trust on first use)
    server.put(archive_url(oid, "google_16k", server.url), google_archive(oid, b"changed"))
    arch.unlink()
    (r,) = fetch_ycb([oid], out, base_url=server.url, progress=False)
    assert r.status == "failed" and "differs from the one recorded" in (r.error or "")
    assert (out / oid / "google_16k" / "textured.obj").read_bytes() == OBJ_TEXT + b"#0"


def test_first_use_is_said_and_pins_are_checked(server: Server, tmp_path: Path) -> None:
    import hashlib

    oid = "004_sugar_box"
    serve_ycb(server, [oid])
    logs: list[str] = []
    (r,) = fetch_ycb([oid], tmp_path / "a", base_url=server.url, progress=False, log=logs.append)
    assert r.first_use and [m for m in logs if "no pinned SHA-256" in m and r.archive_sha256 in m]
    logs.clear()
    (r2,) = fetch_ycb([oid], tmp_path / "a", base_url=server.url, progress=False, log=logs.append)
    assert r2.status == "present" and not r2.first_use and logs == []
    name = f"{oid}_google_16k.tgz"
    good = hashlib.sha256((tmp_path / "a" / "archives" / name).read_bytes()).hexdigest()
    (r3,) = fetch_ycb(
        [oid], tmp_path / "b", base_url=server.url, progress=False, log=logs.append,
        expected_sha256={name: good},
    )  # fmt: skip
    assert r3.status == "fetched" and not r3.first_use and logs == []
    (r4,) = fetch_ycb(
        [oid], tmp_path / "c", base_url=server.url, progress=False, expected_sha256={name: "0" * 64}
    )
    assert r4.status == "failed" and "differs from the pinned" in (r4.error or "")
    assert not (tmp_path / "c" / "archives" / name).exists() and not (tmp_path / "c" / oid).exists()


def test_poisson_kind_extracts_only_its_folder(server: Server, tmp_path: Path) -> None:
    oid = "005_tomato_soup_can"
    server.put(
        archive_url(oid, "poisson", server.url),
        tgz(
            [
                file_member(f"{oid}/poisson/nontextured.ply", b"ply-ish"),
                file_member(f"{oid}/tsdf/nontextured.ply", b"tsdf"),
            ]
        ),
    )
    out = tmp_path / "ycb"
    (r,) = fetch_ycb([oid], out, kind="poisson", base_url=server.url, progress=False)
    assert r.status == "fetched"
    assert (out / oid / "poisson" / "nontextured.ply").read_bytes() == b"ply-ish"
    assert not (out / oid / "tsdf").exists()


# (name, archive members, text the error must contain)
HOSTILE: list[tuple[str, list[tuple[tarfile.TarInfo, bytes | None]], str]] = [
    ("absolute_path", [file_member("/tmp/scdata_evil_abs.txt", b"x")], "absolute path"),
    ("dotdot", [file_member("{oid}/google_16k/../../../evil.txt", b"x")], "contains '..'"),
    (
        "symlink_absolute",
        [special("{oid}/google_16k/link", tarfile.SYMTYPE, "/etc/passwd")],
        "absolute path",
    ),
    (
        "symlink_escaping",
        [special("{oid}/google_16k/link", tarfile.SYMTYPE, "../../../../outside")],
        "pointing outside",
    ),
    (
        "hardlink_escaping",
        [special("{oid}/google_16k/hl", tarfile.LNKTYPE, "../../outside")],
        "pointing outside",
    ),
    ("char_device", [special("{oid}/google_16k/dev", tarfile.CHRTYPE)], "device file or FIFO"),
    ("block_device", [special("{oid}/google_16k/blk", tarfile.BLKTYPE)], "device file or FIFO"),
    ("fifo", [special("{oid}/google_16k/fifo", tarfile.FIFOTYPE)], "device file or FIFO"),
    (
        "write_through_symlink",
        [
            special("{oid}/google_16k/d", tarfile.SYMTYPE, "."),
            file_member("{oid}/google_16k/d/x.obj", b"x"),
        ],
        "below the symlink",
    ),
]


@pytest.mark.parametrize("name,members,why", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_tar_is_refused(
    server: Server,
    tmp_path: Path,
    name: str,
    members: list[tuple[tarfile.TarInfo, bytes | None]],
    why: str,
) -> None:
    oid = "007_tuna_fish_can"
    built = []
    for ti, data in [file_member(f"{oid}/google_16k/textured.obj", OBJ_TEXT), *members]:
        t = tarfile.TarInfo(ti.name.replace("{oid}", oid))
        t.type, t.linkname, t.mode = ti.type, ti.linkname, ti.mode
        built.append((t, data))
    server.put(archive_url(oid, "google_16k", server.url), tgz(built))
    out = tmp_path / "deep" / "ycb"
    (r,) = fetch_ycb([oid], out, base_url=server.url, progress=False)
    assert r.status == "failed" and why in (r.error or ""), r.error
    bad = built[-1][0].name
    assert repr(bad) in (r.error or "")  # the error names the member
    assert not (out / oid).exists()  # not even the good member was extracted
    assert not list(out.glob(".extract-*"))
    assert not (tmp_path / "evil.txt").exists() and not (tmp_path / "outside").exists()
    assert not Path("/tmp/scdata_evil_abs.txt").exists()
    assert json.loads((out / MANIFEST).read_text())["archives"] == {}  # never trusted


def _zip(entries: list[tuple[str, bytes, int]]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data, mode in entries:
            zi = zipfile.ZipInfo(name)
            zi.external_attr = mode << 16
            zf.writestr(zi, data)
    return buf.getvalue()


ZIP_HOSTILE = [
    ("zip_dotdot", ("a/../../evil.txt", b"x", 0o100644), "contains '..'"),
    ("zip_absolute", ("/evil.txt", b"x", 0o100644), "absolute path"),
    ("zip_drive", ("C:/evil.txt", b"x", 0o100644), "absolute path"),
    ("zip_backslash_dotdot", ("a\\..\\..\\evil.txt", b"x", 0o100644), "contains '..'"),
    (
        "zip_symlink_escaping",
        ("a/link", b"../../outside", stat.S_IFLNK | 0o777),
        "pointing outside",
    ),
    ("zip_fifo", ("a/fifo", b"", stat.S_IFIFO | 0o644), "device file or FIFO"),
]


@pytest.mark.parametrize("name,entry,why", ZIP_HOSTILE, ids=[z[0] for z in ZIP_HOSTILE])
def test_hostile_zip_is_refused(
    tmp_path: Path, name: str, entry: tuple[str, bytes, int], why: str
) -> None:
    arch = tmp_path / "x.zip"
    arch.write_bytes(_zip([("a/good.obj", OBJ_TEXT, 0o100644), entry]))
    dest = tmp_path / "t" / "dest"
    with pytest.raises(UnsafeArchiveError, match=why) as ei:
        safe_extract(arch, dest)
    assert repr(entry[0]) in str(ei.value)
    assert not (dest / "a").exists() and not (tmp_path / "evil.txt").exists()


def test_safe_zip_and_inside_symlink_tar_extract(tmp_path: Path) -> None:
    arch = tmp_path / "ok.zip"
    arch.write_bytes(_zip([("a/b/good.obj", OBJ_TEXT, 0o100644)]))
    assert safe_extract(arch, tmp_path / "z") == ["a/b/good.obj"]
    assert (tmp_path / "z/a/b/good.obj").read_bytes() == OBJ_TEXT
    t = tmp_path / "ok.tgz"
    t.write_bytes(
        tgz(
            [
                file_member("a/real.obj", OBJ_TEXT),
                special("a/alias.obj", tarfile.SYMTYPE, "real.obj"),
            ]
        )
    )
    safe_extract(t, tmp_path / "t")
    assert (tmp_path / "t/a/alias.obj").read_bytes() == OBJ_TEXT


def test_garbage_archive_and_404(server: Server, tmp_path: Path) -> None:
    oid = "008_pudding_box"
    server.put(archive_url(oid, "google_16k", server.url), b"not an archive at all" * 10)
    (r,) = fetch_ycb([oid], tmp_path, base_url=server.url, progress=False)
    assert r.status == "failed" and "not a tar or zip archive" in (r.error or "")
    (r,) = fetch_ycb(["009_gelatin_box"], tmp_path, base_url=server.url, progress=False)
    assert r.status == "failed" and "HTTP 404" in (r.error or "")


def test_cli_fetch(server: Server, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ids = ["010_potted_meat_can", "011_banana"]
    serve_ycb(server, ids)
    out = tmp_path / "ycb"
    assert main(["fetch", "ycb", "--base-url", server.url, "--list"]) == 0
    assert capsys.readouterr().out.split() == ids
    argv = ["fetch", "ycb", "--objects", ids[1], "--out", str(out), "--base-url", server.url]
    assert main([*argv, "--no-progress"]) == 0
    assert (out / ids[1] / "google_16k" / "textured.obj").is_file()
    assert "1 ok, 0 failed" in capsys.readouterr().out
    assert main([*argv[:3], "no_such_object", *argv[4:], "--no-progress"]) == 1
