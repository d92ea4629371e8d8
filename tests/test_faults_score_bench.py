"""Faults in ``scdata score`` and ``scdata bench``: SIGKILL at chosen points, then a rerun gives
the same final outputs as an uninterrupted run; two runs on one output folder: the lock stops
the second with a clear message.

The killed runs are subprocesses (the driver :data:`_DRIVER` below, run by
:func:`tests.test_faults.run_killed`) that patch one function to ``SIGKILL`` themselves at an
exact point, so every scenario is deterministic:

* ``chunk@n``: at the start of the n-th chunk (``n`` chunks finished before it);
* ``replace@n:NAME``: before the n-th rename of a finished temporary onto a file whose name
  contains NAME (the temporary is complete, the file not yet in place);
* ``write@n:NAME``: in the middle of the n-th text write of such a temporary (half of it out).

Compared after the rerun: ``score``: ``scores.csv``, ``summary.json``, ``missing.txt``,
``unknown.txt`` byte for byte. ``bench``: the report's ``scores.csv`` without its ``model_s``
column (a per-sample timing) and ``summary.json`` without timing or timestamp keys (it has none
today: the strip is a guard), byte for byte otherwise; ``failures.csv`` byte for byte.
``timings.json``, ``report.md`` / ``report.html`` (their timings table) and the figures are not
compared. Scenario counts: ``SCORE_KILLS`` and ``BENCH_KILLS``.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tests.test_faults as tf
from scdata.cli.main import main
from scdata.completions import open_completions, sample_key
from scdata.locking import LOCK_NAME, LockError, output_lock
from scdata.metrics.schema import ScoreConfig
from scdata.runs.bench import AdapterRef, BenchConfig, run_bench
from scdata.runs.score import score_split
from scdata.splits import open_split
from tests.conftest import shared_build
from tests.metrics.test_scoring import build_splits
from tests.test_faults import ROOT

# ---------------------------------------------------------------------------------------------
# fixtures and helpers

SCORE_CHUNK = 3
BENCH_SPLITS = "train_views,holdout_views"
SCORE_FILES = ("scores.csv", "summary.json", "missing.txt", "unknown.txt")


def make_data(root: Path) -> tuple[Path, Path]:
    """(split folder, completions .npz) under ``root``: 4 objects x 10 views (train_views: 16
    samples, holdout_views: 4); the completions are the ground truth (object frame) shifted
    2 mm, every 4th sample missing, plus one unknown id."""
    split_dir = build_splits(root, n_objects=4, n_views=10)
    arrays: dict[str, np.ndarray] = {}
    with open_split(split_dir / "train_views.h5") as sp:
        for s in sp:
            if s.index % 4 != 3:
                arrays[sample_key(s.sample_id)] = s.gt_points_object + np.float32(0.002)
    arrays["ghost__0_0_0"] = np.zeros((4, 3), np.float32)
    comps = root / "comps.npz"
    np.savez(comps, **arrays)
    return split_dir, comps


def run_score_ref(data: tuple[Path, Path], out: Path) -> Path:
    with pytest.warns(UserWarning, match="not samples of split"):
        assert main(score_argv(data, out)) == 0
    return out


def run_bench_ref(data: tuple[Path, Path], out: Path) -> Path:
    assert main(bench_argv(data, out)) == 0
    return out


def shared_score_bench_reference(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[tuple[Path, Path], Path, Path]:
    """((split folder, completions), score output, bench output): :func:`make_data` and the
    uninterrupted runs of :func:`score_argv` / :func:`bench_argv` on it, once per test session
    (this module and tests/test_dask.py compare their runs with them); read-only."""

    def build(base: Path) -> None:
        data = make_data(base / "data")
        run_score_ref(data, base / "score_ref")
        run_bench_ref(data, base / "bench_ref")

    base = shared_build(tmp_path_factory, "score_bench_ref", build)
    data = (base / "data" / "splits", base / "data" / "comps.npz")
    return data, base / "score_ref", base / "bench_ref"


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return shared_score_bench_reference(tmp_path_factory)[0]


def score_argv(data: tuple[Path, Path], out: Path) -> list[str]:
    split_dir, comps = data
    return ["score", str(split_dir / "train_views.h5"), str(comps), "--out", str(out),
            "--frame", "object", "--chunk-size", str(SCORE_CHUNK), "--n-boot", "50",
            "--no-plots", "--no-progress", "--fps-points", "0"]  # fmt: skip


def bench_argv(data: tuple[Path, Path], out: Path) -> list[str]:
    split_dir, _ = data
    return ["bench", str(split_dir), "--out", str(out), "--adapter", "partial", "--adapter",
            "oracle", "--splits", BENCH_SPLITS, "--chunk-size", "4", "--batch-size", "2",
            "--no-plots", "--no-progress"]  # fmt: skip


def n_score_samples(data: tuple[Path, Path]) -> int:
    with open_split(data[0] / "train_views.h5", grids=None) as sp:
        return len(sp)


@pytest.fixture(scope="module")
def score_ref(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return shared_score_bench_reference(tmp_path_factory)[1]


@pytest.fixture(scope="module")
def bench_ref(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return shared_score_bench_reference(tmp_path_factory)[2]


def csv_without(path: Path, drop: tuple[str, ...]) -> list[list[str]]:
    """The CSV's cells (strings, exactly as written) without the columns ``drop``."""
    rows = list(csv.reader(io.StringIO(path.read_text())))
    keep = [i for i, c in enumerate(rows[0]) if c not in drop]
    return [[r[i] for i in keep] for r in rows]


def strip_timing(x: Any) -> Any:
    """``x`` without keys that are timings (``*_s``, ``*seconds*``) or timestamps."""
    if isinstance(x, dict):
        return {
            k: strip_timing(v)
            for k, v in x.items()
            if not (
                k.endswith("_s") or any(w in k for w in ("seconds", "utc", "timestamp", "created"))
            )
        }
    if isinstance(x, list):
        return [strip_timing(v) for v in x]
    return x


def without_run_record(path: Path) -> Any:
    """A score file without what records the run itself (its date and command line)."""
    if path.suffix == ".json":
        d = json.loads(path.read_text())
        for k in ("date_utc", "command"):
            d.get("provenance", {}).pop(k, None)
        return d
    return path.read_bytes()


def assert_same_score_dirs(ref: Path, out: Path) -> None:
    for name in SCORE_FILES:
        assert without_run_record(out / name) == without_run_record(ref / name), name


def assert_same_bench_reports(ref: Path, out: Path) -> None:
    a, b = (
        csv_without(ref / "scores.csv", ("model_s",)),
        csv_without(out / "scores.csv", ("model_s",)),
    )
    assert len(a) == len(b) and a[0] == b[0]
    for ra, rb in zip(a, b):
        assert ra == rb
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (ref, out))
    assert strip_timing(sa) == strip_timing(sb)
    assert (ref / "failures.csv").read_bytes() == (out / "failures.csv").read_bytes()


def temporaries(d: Path) -> list[Path]:
    return [p for p in d.rglob("*") if ".tmp-" in p.name]


# The killing driver for tests.test_faults.run_killed (which runs ``_DRIVER`` of its module:
# swapped for this one while it runs). argv: point, n, JSON {"argv": [...], "match": str}.
_DRIVER = r"""
import os, pathlib, signal, sys, json
point, n = sys.argv[1], int(sys.argv[2])
args = json.loads(sys.argv[3])
match = args.get("match") or ""
count = {"k": 0}
def die():
    os.kill(os.getpid(), signal.SIGKILL)
def hit():
    count["k"] += 1
    return count["k"] - 1 == n
if point == "chunk":
    if args["argv"][0] == "score":
        import scdata.runs.score as M
        real_chunk = M._run_chunk
        def chunk(task):
            if hit(): die()
            return real_chunk(task)
        M._run_chunk = chunk
    else:
        import scdata.runs.bench.chunks as B
        real_run = B.run_chunk
        def run(*a, **k):
            if hit(): die()
            return real_run(*a, **k)
        B.run_chunk = run
elif point == "replace":
    real_replace = os.replace
    def replace(a, b):
        if ".tmp-" in str(a) and match in pathlib.Path(b).name and hit(): die()
        return real_replace(a, b)
    os.replace = replace
elif point == "write":
    real_write = pathlib.Path.write_text
    def write(self, data, *a, **k):
        if ".tmp-" in self.name and match in self.name and hit():
            real_write(self, data[: len(data) // 2], *a, **k)
            die()
        return real_write(self, data, *a, **k)
    pathlib.Path.write_text = write
    real_write_bytes = pathlib.Path.write_bytes
    def write_bytes(self, data):
        if ".tmp-" in self.name and match in self.name and hit():
            real_write_bytes(self, data[: len(data) // 2])
            die()
        return real_write_bytes(self, data)
    pathlib.Path.write_bytes = write_bytes
else:
    sys.exit(f"unknown point {point}")
import warnings
warnings.simplefilter("ignore")
from scdata.cli.main import main
main(args["argv"])
sys.exit(3)  # the kill point was never reached
"""


def run_killed(point: str, n: int, argv: list[str], match: str = "") -> None:
    with pytest.MonkeyPatch.context() as m:
        m.setattr(tf, "_DRIVER", _DRIVER)
        tf.run_killed(point, n, {"argv": argv, "match": match})


# ---------------------------------------------------------------------------------------------
# SIGKILL during score

#: (point, n, name filter)
SCORE_KILLS = [
    ("chunk", 0, ""),  # nothing scored yet
    ("chunk", 1, ""),  # one chunk finished
    ("write", 0, "chunk_"),  # first chunk's CSV half written (its NPZ complete)
    ("replace", 3, "chunk_"),  # second chunk's CSV complete as a temporary, not renamed
    ("replace", 0, "scores.csv"),  # all chunks done, scores.csv not yet in place
    ("write", 0, "summary.json"),  # scores.csv written, summary.json half written
]


@pytest.mark.parametrize(
    "point,n,match", SCORE_KILLS, ids=[f"{p}@{n}:{m or '*'}" for p, n, m in SCORE_KILLS]
)
def test_sigkill_during_score_then_rerun_is_identical(
    tmp_path: Path,
    data: tuple[Path, Path],
    score_ref: Path,
    point: str,
    n: int,
    match: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    n_samples = n_score_samples(data)
    assert n_samples >= 3 * SCORE_CHUNK
    out = tmp_path / "out"
    run_killed(point, n, score_argv(data, out), match)
    assert (out / LOCK_NAME).exists()  # the killed run's lock file is left ...
    assert not (out / "summary.json").exists()  # nothing half-written looks complete
    for p in (out / ".partial" / "train_views").glob("chunk_*.csv"):
        start = int(p.stem.split("_")[1])  # finished chunks are whole
        assert p.read_text().count("\n") == 1 + min(SCORE_CHUNK, n_samples - start)
    capsys.readouterr()
    with pytest.warns(UserWarning, match="not samples of split"):
        assert main(score_argv(data, out)) == 0
    assert "took over the stale lock" in capsys.readouterr().err  # ... and taken over
    assert_same_score_dirs(score_ref, out)
    assert not temporaries(out) and not (out / LOCK_NAME).exists()
    assert not (out / ".partial").exists()


# ---------------------------------------------------------------------------------------------
# SIGKILL during bench

BENCH_KILLS = [
    ("chunk", 0, ""),  # nothing run yet
    ("chunk", 1, ""),  # one chunk finished
    ("chunk", 4, ""),  # first (adapter, split) done (4 chunks), killed at the second
    ("chunk", 7, ""),  # first adapter done (5 chunks), killed in the second adapter
    ("write", 1, "chunk_"),  # first chunk's timings written, its CSV half written
    ("replace", 3, "chunk_"),  # second chunk's CSV complete as a temporary, not renamed
    ("write", 0, "summary.json"),  # every chunk done, report's scores.csv written, summary half
]


@pytest.mark.parametrize(
    "point,n,match", BENCH_KILLS, ids=[f"{p}@{n}:{m or '*'}" for p, n, m in BENCH_KILLS]
)
def test_sigkill_during_bench_then_rerun_is_identical(
    tmp_path: Path, data: tuple[Path, Path], bench_ref: Path, point: str, n: int, match: str
) -> None:
    out = tmp_path / "out"
    run_killed(point, n, bench_argv(data, out), match)
    assert (out / LOCK_NAME).exists()
    assert not (out / "summary.json").exists()  # the report is not there, not even in part
    for p in (out / "runs").rglob("chunk_*.csv"):  # finished chunks are whole
        assert p.with_suffix(".json").is_file()
    assert main(bench_argv(data, out)) == 0
    assert_same_bench_reports(bench_ref, out)
    assert not temporaries(out) and not (out / LOCK_NAME).exists()


def test_bench_rerun_resumes_finished_chunks(tmp_path: Path, data: tuple[Path, Path]) -> None:
    """After a kill after 5 chunks, the rerun runs only the remaining ones."""
    out = tmp_path / "out"
    run_killed("chunk", 5, bench_argv(data, out))
    done = sorted(p.relative_to(out) for p in (out / "runs").rglob("chunk_*.csv"))
    assert len(done) == 5
    cfg = BenchConfig(splits=tuple(BENCH_SPLITS.split(",")), chunk_size=4, batch_size=2,
                      gallery=0, progress=False)  # fmt: skip
    res = run_bench([AdapterRef.of("partial"), AdapterRef.of("oracle")], data[0], out, cfg)
    assert sum(r.chunks_resumed for r in res.runs) == 5
    assert sum(r.chunks_total for r in res.runs) == 10  # 16 + 4 samples, 2 adapters


@pytest.mark.parametrize("jobs", [1, 2], ids=["here", "workers"])
def test_bench_redoes_a_damaged_chunk_with_a_warning(
    tmp_path: Path, data: tuple[Path, Path], bench_ref: Path, jobs: int
) -> None:
    """A finished chunk whose CSV was cut short (done marker intact) is redone, here and on
    workers alike (one driver: :func:`scdata.chunks.run_chunks`), with a warning naming it;
    the report is the same."""
    out = tmp_path / "out"
    shutil.copytree(bench_ref, out)
    bad = out / "runs" / "oracle" / "train_views" / "chunk_00000004.csv"
    bad.write_text(bad.read_text()[: len(bad.read_text()) // 2])
    with pytest.warns(UserWarning, match=r"train_views[/\\]chunk_00000004: damaged chunk"):
        assert main([*bench_argv(data, out), "-j", str(jobs)]) == 0
    assert_same_bench_reports(bench_ref, out)
    assert csv_without(bad, ("model_s",)) == csv_without(
        bench_ref / bad.relative_to(out), ("model_s",)
    )


# ---------------------------------------------------------------------------------------------
# two runs at once


def _cli(argv: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "scdata.cli.main", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_second_score_on_same_folder_is_stopped(tmp_path: Path, data: tuple[Path, Path]) -> None:
    split_dir, comps = data
    out = tmp_path / "out"
    out.mkdir()
    with output_lock(out, "score"):
        with pytest.raises(LockError, match=f"in use by pid {os.getpid()} "):
            score_split(split_dir / "train_views.h5", open_completions(comps, frame="object"),
                        out, ScoreConfig(), progress=False, plots=False, warn_unknown=False)  # fmt: skip
        proc = _cli(score_argv(data, out))
        assert proc.returncode == 2, proc.stderr
        assert f"in use by pid {os.getpid()}" in proc.stderr and "score" in proc.stderr
        assert proc.stderr.startswith("scdata: error:") and "Traceback" not in proc.stderr
        # a folder of splits: the folder's lock stops it before any split is scored
        folder = score_argv(data, out)
        folder[1] = str(split_dir)
        proc = _cli(folder)
        assert proc.returncode == 2 and f"in use by pid {os.getpid()}" in proc.stderr
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing written


def test_second_bench_on_same_folder_is_stopped(tmp_path: Path, data: tuple[Path, Path]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with output_lock(out, "bench"):
        with pytest.raises(LockError, match=f"in use by pid {os.getpid()} "):
            run_bench([], data[0], out, BenchConfig(progress=False))
        proc = _cli(bench_argv(data, out))
        assert proc.returncode == 2, proc.stderr
        assert f"in use by pid {os.getpid()}" in proc.stderr and "bench" in proc.stderr
        assert proc.stderr.startswith("scdata: error:") and "Traceback" not in proc.stderr
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing written


# ---------------------------------------------------------------------------------------------
# the task path without Dask: bench chunks in local worker processes (-j 2)


def test_bench_in_local_processes_matches(
    tmp_path: Path, data: tuple[Path, Path], bench_ref: Path
) -> None:
    out = tmp_path / "j2"
    assert main([*bench_argv(data, out), "-j", "2"]) == 0
    assert_same_bench_reports(bench_ref, out)
