"""Results you can trust (issue 11): stale results on resume, mislabelled comparisons, dishonest
exit codes, missing provenance; and the run-safety items of issue 12 that the job engine owns
(names read from files never become paths unchecked, a run removes only what it wrote, a hung
adapter times out, an adapter's sys.exit does not end the bench).

Each of the four reported problems has a reproduction here (it failed before the fix), and each
input of a fingerprint has a test: change it, rerun into the same folder, and exactly the chunks
it affects are computed again.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

import scdata.runs.bench.chunks as bench_chunks
from scdata.adapters.sampling import SamplerConfig
from scdata.completion import Completion
from scdata.completions import open_completions
from scdata.jobs import ChunkStore, fingerprint, safe_component
from scdata.metrics.schema import ScoreConfig
from scdata.runs.bench import AdapterRef, BenchConfig, run_bench
from scdata.runs.compare import compare_results
from scdata.runs.files import read_rows_csv
from scdata.runs.score import score_split
from scdata.shard import write_shard
from scdata.splits import SplitConfig, make_splits, open_split
from scdata.splits.inspect import SplitMismatchError
from tests.conftest import run_cli
from tests.splits.conftest import make_content

ROOT = Path(__file__).resolve().parents[1]

ADAPTER_FILE = '''
import sys, time
import numpy as np
from scdata.adapters import InputSpec, PointsOutput
from scdata.jobs import sha256_file


class Shift:
    """The partial moved by dx (metres); ``weights``: a file it "loads" (its fingerprint)."""

    input_spec = InputSpec(n_points=64, frame="camera")

    def __init__(self, dx=0.0, weights="", name="shift", mode="ok"):
        if mode == "exit-init":
            sys.exit(0)
        self.name, self.dx, self.weights, self.mode = name, float(dx), weights, mode

    def fingerprint(self):
        return sha256_file(self.weights) if self.weights else ""

    def complete(self, inputs):
        if self.mode == "exit":
            sys.exit(0)
        if self.mode == "hang":
            time.sleep(3600)
        if self.mode == "mostly-bad":
            return [PointsOutput(i.points + np.float32([self.dx, 0, 0]))
                    if i.extras["index"] % 5 == 0 else None for i in inputs]
        return [PointsOutput(i.points + np.float32([self.dx, 0, 0])) for i in inputs]


def Factory(**kw):
    return Shift(**kw)
'''


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("trust")
    for i in range(6):
        write_shard(root / "shards" / f"obj_{i}.h5", make_content(f"obj_{i}", 10, seed=i))
    make_splits(root / "shards", root / "splits", SplitConfig(seed=0, n_val_objects=1))
    (root / "shift_adapter.py").write_text(ADAPTER_FILE)
    return root


def ref(data: Path, **args: Any) -> AdapterRef:
    return AdapterRef.of(f"{data / 'shift_adapter.py'}:Factory", args)


def cfg(**kw: Any) -> BenchConfig:
    base: dict[str, Any] = {
        "splits": ("train_views", "holdout_models"),
        "limit": 12,
        "chunk_size": 4,
        "batch_size": 4,
        "gallery": 0,
        "progress": False,
        "score": ScoreConfig(fps_points=None),
    }
    base.update(kw)
    return BenchConfig(**base)


def resumed(res: Any) -> dict[tuple[str, str], tuple[int, int]]:
    """(adapter, split) -> (chunks resumed, chunks in all)."""
    return {(r.adapter, r.split): (r.chunks_resumed, r.chunks_total) for r in res.runs}


def cli(*argv: str) -> subprocess.CompletedProcess[str]:
    """``scdata ARGV`` run in this process (:func:`tests.conftest.run_cli`): exit status,
    stdout and stderr."""
    return run_cli(list(argv))


def cli_process(*argv: str) -> subprocess.CompletedProcess[str]:
    """``python -m scdata.cli.main ARGV`` in a subprocess: where the process itself is checked
    (its command line recorded in the provenance)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "scdata.cli.main", *argv],
        capture_output=True, text=True, check=False, env=env, timeout=600,
    )  # fmt: skip


# -- 1. stale results on resume ----------------------------------------------------------------
def test_repro_changed_adapter_argument_is_not_resumed(data: Path, tmp_path: Path) -> None:
    """The issue's command: the example adapter with radius 0.45, then 0.2 into the same --out;
    the second run used to print "(1 chunks resumed)" and report the old numbers."""
    out = tmp_path / "B"
    ex = f"{data / 'shift_adapter.py'}:Factory"  # like examples/example_adapter.py, faster
    base = ["bench", str(data / "splits"), "--adapter", ex, "--limit", "4", "--splits",
            "train_views", "--no-plots", "--no-progress", "--out", str(out),
            "--adapter-arg"]  # fmt: skip
    r1 = cli(*base, "dx=0.045")
    assert r1.returncode == 0, r1.stderr
    rows1 = read_rows_csv(out / "scores.csv")
    r2 = cli(*base, "dx=0.02")
    assert r2.returncode == 0, r2.stderr
    assert "resumed" not in r2.stderr
    rows2 = read_rows_csv(out / "scores.csv")
    assert [r["sample_id"] for r in rows1] == [r["sample_id"] for r in rows2]
    assert all(a["chamfer_l1"] != b["chamfer_l1"] for a, b in zip(rows1, rows2))
    r3 = cli(*base, "dx=0.02")  # unchanged: now it is resumed
    assert "(1 chunks resumed)" in r3.stderr
    rows3 = read_rows_csv(out / "scores.csv")
    assert [r["chamfer_l1"] for r in rows3] == [r["chamfer_l1"] for r in rows2]


def test_fingerprint_adapter_arguments_only_that_adapter(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "o"
    a, b = ref(data, dx=0.0, name="a"), ref(data, dx=0.01, name="b")
    first = run_bench([a, b], data / "splits", out, cfg())
    assert all(k == 0 for k, _ in resumed(first).values())
    same = run_bench([a, b], data / "splits", out, cfg())
    assert all(k == n for k, n in resumed(same).values())  # nothing changed: all resumed
    again = run_bench([ref(data, dx=0.02, name="a"), b], data / "splits", out, cfg())
    got = resumed(again)
    assert got[("a", "train_views")][0] == 0 and got[("a", "holdout_models")][0] == 0
    assert all(k == n for (ad, _), (k, n) in got.items() if ad == "b")
    old = {r["sample_id"]: r["chamfer_l1"] for r in first.runs[0].rows}
    new = {r["sample_id"]: r["chamfer_l1"] for r in again.runs[0].rows}
    assert old.keys() == new.keys() and all(old[k] != new[k] for k in old)


def test_fingerprint_adapter_fingerprint_method(data: Path, tmp_path: Path) -> None:
    """An adapter's own fingerprint() (the content of the file it loads) is covered: new
    weights at the same path are evaluated, the other adapter is resumed."""
    w = tmp_path / "weights.bin"
    w.write_bytes(b"v1")
    out = tmp_path / "o"
    a, b = ref(data, weights=str(w), name="a"), ref(data, name="b")
    run_bench([a, b], data / "splits", out, cfg())
    w.write_bytes(b"v2")  # same path, same name, same arguments: new content
    got = resumed(run_bench([a, b], data / "splits", out, cfg()))
    assert all(k == 0 for (ad, _), (k, _n) in got.items() if ad == "a")
    assert all(k == n for (ad, _), (k, n) in got.items() if ad == "b")


def test_hypernet_adapter_fingerprint_hashes_its_checkpoint(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from dataclasses import asdict

    from scdata.adapters.hypernet.adapter import HypernetAdapter
    from scdata.adapters.hypernet.model import Hypernet, get_config
    from scdata.adapters.hypernet.train import CHECKPOINT_FORMAT, CHECKPOINT_VERSION

    def save(path: Path, seed: int) -> None:
        torch.manual_seed(seed)
        m = Hypernet(get_config("tiny"))
        torch.save({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                    "model_config": asdict(m.cfg), "model": m.state_dict()}, path)  # fmt: skip

    ck = tmp_path / "last.pt"
    save(ck, 0)
    a = HypernetAdapter(ck)
    fp0 = a.fingerprint()
    assert a.fingerprint() == fp0  # deterministic
    save(ck, 1)  # a new checkpoint at the same path: same name, another fingerprint
    assert a.fingerprint() != fp0
    a.sampler = {**a.sampler, "n_points": 1000}
    assert a.fingerprint() not in (fp0,)  # the sampler settings count too


def test_fingerprint_split_sha256_only_that_split(data: Path, tmp_path: Path) -> None:
    splits = tmp_path / "splits"
    splits.mkdir()
    for f in (data / "splits").iterdir():
        (splits / f.name).write_bytes(f.read_bytes())
    out = tmp_path / "o"
    a = ref(data)
    run_bench([a], splits, out, cfg())
    with h5py.File(splits / "holdout_models.h5", "a") as f:  # same size class, new content
        f.attrs["edited_by_hand"] = 1
    # the edited file no longer matches the split manifest: refused before any model runs ...
    with pytest.raises(SplitMismatchError, match=r"holdout_models\.h5.*differs"):
        run_bench([a], splits, out, cfg())
    # ... and, scored anyway, only its own chunks are redone
    got = resumed(run_bench([a], splits, out, cfg(verify=False)))
    assert got[("shift", "holdout_models")][0] == 0
    assert got[("shift", "train_views")][0] == got[("shift", "train_views")][1]


@pytest.mark.parametrize(
    "change",
    [
        {"score": ScoreConfig(fps_points=None, taus=(0.01,))},
        {"sampler": SamplerConfig(n_points=5000)},
        {"seed": 1, "limit": None},
    ],
    ids=["scoring-config", "sampler-config", "seed"],
)
def test_fingerprint_run_wide_inputs_redo_every_chunk(
    data: Path, tmp_path: Path, change: dict[str, Any]
) -> None:
    """Scoring config, sampler config and seeds change every chunk's result: all are redone
    (and with nothing changed, all are resumed)."""
    out = tmp_path / "o"
    base = {"limit": None} if "limit" in change else {}
    run_bench([ref(data)], data / "splits", out, cfg(**base))
    assert all(k == n for k, n in resumed(run_bench([ref(data)], data / "splits", out,
                                                    cfg(**base))).values())  # fmt: skip
    got = resumed(run_bench([ref(data)], data / "splits", out, cfg(**change)))
    assert all(k == 0 for k, _ in got.values())


def test_fingerprint_scdata_version(
    data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "o"
    run_bench([ref(data)], data / "splits", out, cfg())
    monkeypatch.setattr(bench_chunks, "__version__", "99.0")
    got = resumed(run_bench([ref(data)], data / "splits", out, cfg()))
    assert all(k == 0 for k, _ in got.values())


def test_score_fingerprint_only_changed_chunks(data: Path, tmp_path: Path) -> None:
    """score: a changed completion redoes its chunk only; a changed split file or scoring
    config redoes all; the scdata version is covered too."""
    split = data / "splits" / "train_views.h5"
    with open_split(split) as sp:
        comps = {s.sample_id: Completion.from_points(s.sample_id, s.gt_points_camera) for s in sp}
        ids = sp.sample_ids()
    kw: dict[str, Any] = {"progress": False, "plots": False, "chunk_size": 5, "n_boot": 50}
    out = tmp_path / "o"
    cfgs = ScoreConfig(fps_points=None)
    import scdata.runs.score as score_mod

    ran: list[int] = []
    real = score_mod._run_chunk

    def counting(task: Any) -> Any:
        ran.append(task.start)
        return real(task)

    # keep the work folder between runs (it is removed after a finished run): stop before the end
    def run(c: dict[str, Completion], conf: ScoreConfig = cfgs) -> list[int]:
        ran.clear()
        with pytest.MonkeyPatch.context() as m:
            m.setattr(score_mod, "_run_chunk", counting)
            m.setattr(score_mod, "write_rows_csv", _stop)
            with pytest.raises(_Stop):
                score_split(split, c, out, conf, **kw)
        return sorted(ran)

    n_chunks = (len(ids) + 4) // 5
    assert run(comps) == list(range(0, len(ids), 5))
    assert run(comps) == []  # unchanged: every chunk resumed
    # a damaged chunk file (done marker intact) is redone, its samples never dropped
    (out / ".partial" / "train_views" / "chunk_0000000005.npz").write_bytes(b"PK\x03 garbage")
    with pytest.warns(UserWarning, match="damaged chunk"):
        full = score_split(split, comps, tmp_path / "o", cfgs, **kw)
    assert len(full.rows) == len(ids) and full.chunks_resumed == n_chunks - 1
    assert run(comps) == list(range(0, len(ids), 5))  # (the finished run removed its chunks)
    changed = dict(comps)
    sid = ids[7]
    changed[sid] = Completion.from_points(sid, comps[sid].points + np.float32(0.01))  # type: ignore[operator]
    assert run(changed) == [5]  # only the chunk holding that sample
    assert len(run(changed, ScoreConfig(fps_points=None, taus=(0.01,)))) == n_chunks


class _Stop(Exception):
    pass


def _stop(*a: Any, **k: Any) -> Any:
    raise _Stop


# -- 2. compare on a multi-adapter bench scores.csv ---------------------------------------------
@pytest.fixture(scope="module")
def bench_csv(data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench") / "b"
    # a real process: test_repro_provenance_in_every_output checks the command it records
    r = cli_process("bench", str(data / "splits"), "--adapter", "partial", "--adapter",
                    "oracle", "--splits", "train_views,holdout_models", "--limit", "6",
                    "--gallery", "0", "--no-progress", "--out", str(out))  # fmt: skip
    assert r.returncode == 0, r.stderr
    return out / "scores.csv"


def test_repro_compare_multi_adapter_csv_is_refused_without_names(bench_csv: Path) -> None:
    r = cli("compare", str(bench_csv), str(bench_csv), "--out", str(bench_csv.parent / "c0"))
    assert r.returncode == 2
    assert "holds 2 runs (partial, oracle)" in r.stderr and "--a NAME" in r.stderr
    with pytest.raises(ValueError, match=r"no run named 'mirror'.*partial, oracle"):
        compare_results(bench_csv, name_a="mirror", name_b="oracle")


def test_compare_by_name_within_one_bench_csv(bench_csv: Path, tmp_path: Path) -> None:
    out = tmp_path / "c"
    r = cli("compare", str(bench_csv), "--a", "oracle", "--b", "partial", "--out", str(out),
            "--no-plots")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "A = oracle, B = partial" in r.stdout
    md = (out / "compare.md").read_text()
    assert "mean oracle | mean partial" in md and "(higher is better)" in md
    assert "(lower is better)" in md  # chamfer
    res = json.loads((out / "compare.json").read_text())
    assert res["label_a"] == "oracle" and res["label_b"] == "partial"
    j = res["comparisons"]["chamfer_l1"]
    assert all(v["favours"] in ("oracle", "neither (CI includes 0)") for v in j.values())
    assert (out / "provenance.json").is_file()
    rows = read_rows_csv(bench_csv)
    n_oracle = {(r["split"], r["sample_id"]) for r in rows if r["adapter"] == "oracle"}
    total = sum(c["n"] for s, c in j.items() if s != "all")
    assert total == len(n_oracle)  # every oracle sample paired with its partial sample


def test_compare_omits_rows_without_pairs(tmp_path: Path) -> None:
    from scdata.runs.compare import compare_markdown, compare_rows

    a = [{"split": "s", "sample_id": f"o/{i}", "chamfer_l1": 0.1 * i} for i in range(4)]
    b = [{"split": "t", "sample_id": f"o/{i}", "chamfer_l1": 0.1} for i in range(4)]
    md = compare_markdown(compare_rows(a, b, ["chamfer_l1"], n_boot=20, label_a="x", label_b="y"))
    assert "| s |" not in md and "| t |" not in md and "No sample has a finite score" in md


# -- 3. honest exits ------------------------------------------------------------------------------
def _points_h5(path: Path, split: Path, ids_map: Any = None, grid: bool = False) -> Path:
    with open_split(split) as sp, h5py.File(path, "w") as f:
        for s in sp:
            sid = ids_map(s.sample_id) if ids_map else s.sample_id
            g = f.create_group(sid)
            if grid:
                g["grid"] = np.zeros((40, 40, 40), bool)
            else:
                g["points"] = s.gt_points_camera
    return path


def test_repro_score_exits_nonzero_when_nothing_scored(data: Path, tmp_path: Path) -> None:
    split = data / "splits" / "holdout_models.h5"
    wrong = _points_h5(tmp_path / "wrong.h5", split, lambda s: "nosuch" + s)
    r = cli("score", str(split), str(wrong), "--out", str(tmp_path / "o1"), "--no-plots",
            "--no-progress", "--n-boot", "20")  # fmt: skip
    assert r.returncode == 1, r.stderr
    assert "no completion id matched" in r.stderr
    grids = _points_h5(tmp_path / "grid.h5", split, grid=True)  # no --grid-convention
    r = cli("score", str(split), str(grids), "--out", str(tmp_path / "o2"), "--no-plots",
            "--no-progress", "--n-boot", "20")  # fmt: skip
    assert r.returncode in (1, 2), r.stderr
    assert "no sample scored ok" in r.stderr or "grid" in r.stderr
    good = _points_h5(tmp_path / "good.h5", split)
    r = cli("score", str(split), str(good), "--out", str(tmp_path / "o3"), "--no-plots",
            "--no-progress", "--n-boot", "20", "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    rec = json.loads(r.stdout)  # --json: data on stdout only
    assert rec["ok"] and rec["splits"]["holdout_models"]["n_ok"] > 0
    assert rec["provenance"]["scdata_version"]
    assert "wrote" in r.stderr and "wrote" not in r.stdout
    # the headline line shows n ok / n total beside the mean
    r = cli("score", str(split), str(good), "--out", str(tmp_path / "o3"), "--no-plots",
            "--no-progress", "--n-boot", "20")  # fmt: skip
    n = rec["splits"]["holdout_models"]["n_samples"]
    assert f"(n {n}/{n})" in r.stdout


def test_repro_bench_exits_nonzero_when_most_samples_fail(data: Path, tmp_path: Path) -> None:
    a = f"{data / 'shift_adapter.py'}:Factory"
    args = ["bench", str(data / "splits"), "--adapter", a, "--adapter-arg", "mode=mostly-bad",
            "--limit", "10", "--no-plots", "--no-progress", "--splits", "train_views"]  # fmt: skip
    r = cli(*args, "--out", str(tmp_path / "o"))
    assert r.returncode == 1, r.stderr
    assert "samples ok" in r.stderr
    n_ok = sum(r["status"] == "ok" for r in read_rows_csv(tmp_path / "o" / "scores.csv"))
    assert 0 < n_ok < 5
    md = (tmp_path / "o" / "report.md").read_text()
    assert "n ok / n" in md and f"| {n_ok} / 10 |" in md  # n ok beside the means
    assert f"(n={n_ok}/10)" in md
    r = cli(*args, "--out", str(tmp_path / "o"), "--min-ok", "0.05", "--json")
    assert r.returncode == 0, r.stderr
    rec = json.loads(r.stdout)  # --json: data on stdout, messages on stderr
    assert rec["runs"][0]["n_ok"] == n_ok and rec["runs"][0]["n_samples"] == 10
    assert rec["runs"][0]["chunks_resumed"] == 1 and "resumed" in r.stderr
    r = cli(*args, "--out", str(tmp_path / "o"), "--min-ok", "0.05", "--strict")
    assert r.returncode == 1 and "samples ok" in r.stderr


def test_verify_json(data: Path) -> None:
    r = cli("verify", str(data / "splits"), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == {"path": str(data / "splits"), "ok": True, "problems": []}


# -- 4. provenance --------------------------------------------------------------------------------
def test_repro_provenance_in_every_output(data: Path, bench_csv: Path, tmp_path: Path) -> None:
    out = bench_csv.parent
    sha = {s: __import__("hashlib").sha256((data / "splits" / f"{s}.h5").read_bytes()).hexdigest()
           for s in ("train_views", "holdout_models")}  # fmt: skip
    prov = json.loads((out / "provenance.json").read_text())
    bench_json = json.loads((out / "runs" / "bench.json").read_text())
    assert bench_json["provenance"]["splits"] == prov["splits"]
    assert {s: v["sha256"] for s, v in prov["splits"].items()} == sha
    assert [a["ref"] for a in prov["adapters"]] == ["partial", "oracle"]
    assert all("args" in a and "type" in a for a in prov["adapters"])
    assert prov["command"][1:3] == ["bench", str(data / "splits")]
    for k in ("scdata_version", "date_utc", "cpu_count", "conventions", "seeds", "renderer"):
        assert k in prov, k
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    tail = md[md.index("## Provenance") :]
    assert "scdata_version: " in tail and sha["train_views"] in tail and "date_utc" in tail
    assert "Provenance" in html and sha["holdout_models"] in html
    # score folders record it too (summary.json, summary.md, provenance.json)
    split = data / "splits" / "holdout_models.h5"
    good = _points_h5(tmp_path / "good.h5", split)
    run = score_split(split, open_completions(good), tmp_path / "s",
                      ScoreConfig(fps_points=None), progress=False, plots=False,
                      n_boot=20)  # fmt: skip
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert s["provenance"]["splits"]["holdout_models"]["sha256"] == sha["holdout_models"]
    assert "## Provenance" in (tmp_path / "s" / "summary.md").read_text()
    assert json.loads((tmp_path / "s" / "provenance.json").read_text()) == run.provenance


# -- issue 12: names from files, removing only what a run wrote, hangs, sys.exit --------------------
@pytest.mark.parametrize("name", ["../../victim", "/tmp/scdata-victim-abs", "..", "a/b", ""])
def test_split_name_from_the_file_never_becomes_a_path(
    data: Path, tmp_path: Path, name: str
) -> None:
    split = tmp_path / "hostile.h5"
    split.write_bytes((data / "splits" / "holdout_models.h5").read_bytes())
    with h5py.File(split, "a") as f:
        f.attrs["split"] = name
    out = tmp_path / "a" / "b" / "out"
    out.mkdir(parents=True)
    (out / "mine.txt").write_text("user data")
    victim = tmp_path / "a" / "victim" if name.startswith("../") else Path(name)
    if name.startswith(("../", "/")):
        victim.mkdir(parents=True, exist_ok=True)
        (victim / "keep.txt").write_text("precious")
    comps = _points_h5(tmp_path / "c.h5", data / "splits" / "holdout_models.h5")
    try:
        r = cli("score", str(split), str(comps), "--out", str(out), "--no-plots",
                "--no-progress")  # fmt: skip
        assert r.returncode == 2, r.stderr
        assert "cannot name a folder" in r.stderr or "split" in r.stderr
        assert (out / "mine.txt").read_text() == "user data"
        assert sorted(p.name for p in out.iterdir()) == ["mine.txt"]
        if name.startswith(("../", "/")):
            assert (victim / "keep.txt").read_text() == "precious"
    finally:
        if name.startswith("/"):
            import shutil

            shutil.rmtree(victim, ignore_errors=True)


def test_safe_component() -> None:
    for ok in ("train_views", "mug-2", "hypernet-tiny", "a.b", "é"):
        assert safe_component(ok) == ok
    for bad in ("", ".", "..", "../x", "/abs", "a\\b", "x\0", "~root", "-rf", " x", "a\n"):
        with pytest.raises(ValueError, match="cannot name a folder"):
            safe_component(bad)


def test_chunk_store_removes_only_its_own_files(tmp_path: Path) -> None:
    s = ChunkStore(tmp_path, ".partial", "train_views")
    s.commit(0, "fp0", {"csv": "a\n"})
    s.commit(5, "fp5", {"csv": "b\n"})
    (s.folder / "notes.txt").write_text("mine")
    (s.folder / "chunk_notes.txt").write_text("mine too")
    (s.folder / ".chunk_0000000010.csv.tmp-1-abcdef").write_text("stale")
    (s.folder / "x.tmp-notours").write_text("a user's file that merely looks like one")
    s2 = ChunkStore(tmp_path, ".partial", "train_views")  # cleans stale temporaries
    assert not (s.folder / ".chunk_0000000010.csv.tmp-1-abcdef").exists()
    assert s2.done(0, "fp0") and not s2.done(0, "other") and s2.done(5, "fp5")
    s2.prune([0])
    assert s2.done(0, "fp0") and not s2.path(5, "csv").exists()
    s2.remove()
    left = sorted(p.name for p in s.folder.iterdir())
    assert left == ["chunk_notes.txt", "notes.txt", "x.tmp-notours"]
    with pytest.raises(ValueError):
        ChunkStore(tmp_path, "..", "x")


def test_bench_batch_timeout(data: Path, tmp_path: Path) -> None:
    res = run_bench([ref(data, mode="hang")], data / "splits", tmp_path / "o",
                    cfg(limit=8, batch_timeout_s=0.5, splits=("train_views",)))  # fmt: skip
    rows = res.runs[0].rows
    assert len(rows) == 8 and all(r["status"] == "failed" for r in rows)
    assert "did not return within 0.5 s" in rows[0]["reason"]
    assert all("timed out" in r["reason"] or "did not return" in r["reason"] for r in rows)
    assert res.problems()


def test_bench_adapter_calling_sys_exit(data: Path, tmp_path: Path) -> None:
    a = f"{data / 'shift_adapter.py'}:Factory"
    base = ["bench", str(data / "splits"), "--adapter", a, "--limit", "4", "--no-plots",
            "--no-progress", "--splits", "train_views", "--adapter-arg"]  # fmt: skip
    r = cli(*base, "mode=exit", "--out", str(tmp_path / "o"))
    assert r.returncode == 1, (r.returncode, r.stderr)  # not 0, and a report
    assert (tmp_path / "o" / "report.md").is_file()
    rows = read_rows_csv(tmp_path / "o" / "scores.csv")
    assert rows and all("sys.exit(0)" in r["reason"] for r in rows)
    r = cli(*base, "mode=exit-init", "--out", str(tmp_path / "o2"))
    assert r.returncode == 2 and "sys.exit(0)" in r.stderr


def test_fingerprint_is_canonical() -> None:
    assert fingerprint({"a": 1, "b": (1, 2)}) == fingerprint({"b": [1, 2], "a": 1})
    assert fingerprint(1, 2) != fingerprint(2, 1)
    assert fingerprint(np.float32(0.5)) == fingerprint(0.5)


def test_cli_holds_no_logic() -> None:
    """The verbs parse arguments and call the library: no run code is defined in cli/."""
    for f in (ROOT / "scdata" / "cli").glob("*.py"):
        text = f.read_text()
        assert "def _score_folder" not in text and "def run_demo" not in text, f
        assert "def _table" not in text and "def _train_hypernet" not in text, f
