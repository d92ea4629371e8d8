"""Render, score and bench on Dask distributed: a 2-worker LocalCluster (loopback, started here)
gives the same shards / score rows / bench rows as a local run, the tasks really run on the
workers (task stream; bench adapters built on the workers, once per worker), and a worker killed
mid-write gets its work re-run with nothing corrupt left. Runs in CI (marked ``slow``; needs the
``distributed`` extra)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from scdata.cli.main import main
from scdata.parallel import ExecutorSpec
from scdata.render.pipeline import render_objects, sources_from_paths
from scdata.shard import is_complete_shard
from tests.test_faults import CFG, assert_same_shard_dirs, no_temporaries, shared_render_reference

distributed = pytest.importorskip("distributed")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(4 meshes, their shards rendered locally with CFG): tests/test_faults.py's, shared."""
    return shared_render_reference(tmp_path_factory)


def test_local_cluster_matches_local_run(
    tmp_path: Path, reference: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    meshes, ref = reference
    out = tmp_path / "dask"
    argv = ["render", str(meshes), "--out", str(out), "--renderer", CFG.renderer]
    argv += ["--views", CFG.views, "--occupancy-resolution", str(CFG.occupancy_resolution)]
    argv += ["--surface-points", str(CFG.n_surface_points), "--local-cluster", "2"]
    assert main([*argv, "--no-progress"]) == 0
    assert "4 done" in capsys.readouterr().out
    assert_same_shard_dirs(ref, out)  # every dataset and attribute equal


def _install_killer(marker: str) -> str:
    """Runs in a worker: the first shard write anywhere kills this worker process mid-write
    (after half the file is out), once per cluster (``marker`` is created first)."""
    import os
    import signal

    import scdata.shard as S

    real_pack = S.pack_grid
    state = {"writing": False}
    real_write = S.write_shard

    def pack(g: Any) -> Any:
        if state["writing"]:
            try:
                fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                return real_pack(g)
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)
        return real_pack(g)

    def write(path: Any, content: Any) -> Any:
        state["writing"] = True
        try:
            return real_write(path, content)
        finally:
            state["writing"] = False

    import scdata.render.pipeline as P

    S.pack_grid = pack
    P.write_shard = write
    return f"patched {os.getpid()}"


def test_worker_killed_mid_write_is_rerun(tmp_path: Path, reference: tuple[Path, Path]) -> None:
    from distributed import Client, LocalCluster

    meshes, ref = reference
    out = tmp_path / "dask"
    marker = tmp_path / "killed-once"
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        pids_before = set(client.run(lambda: __import__("os").getpid()).values())
        done = client.run(_install_killer, str(marker))
        assert len(done) == 2
        spec = ExecutorSpec(scheduler=cluster.scheduler_address)
        s = render_objects(sources_from_paths([meshes]), out, CFG, progress=False, executor=spec)
        pids_after = set(client.run(lambda: __import__("os").getpid()).values())
    assert marker.exists()  # a worker did die mid-write ...
    assert pids_after != pids_before  # ... and the nanny replaced it
    assert len(s.done) == 4 and not s.failed  # its object was re-run
    for p in out.glob("*.h5"):
        assert is_complete_shard(p)
    assert no_temporaries(out)  # the dead worker's half-written temporary was removed
    assert_same_shard_dirs(ref, out)


# ---------------------------------------------------------------------------------------------
# score and bench


@pytest.fixture(scope="module")
def sb(tmp_path_factory: pytest.TempPathFactory) -> tuple[tuple[Path, Path], Path, Path]:
    """(split folder + completions, local score output, local bench output)."""
    from tests.test_faults_score_bench import shared_score_bench_reference

    return shared_score_bench_reference(tmp_path_factory)


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as c:
        yield c


def test_score_on_local_cluster_matches_local_run(
    tmp_path: Path, sb: tuple[tuple[Path, Path], Path, Path]
) -> None:
    from tests.test_faults_score_bench import assert_same_score_dirs, score_argv

    data, ref, _ = sb
    out = tmp_path / "dask"
    with pytest.warns(UserWarning, match="not samples of split"):
        assert main([*score_argv(data, out), "--local-cluster", "2"]) == 0
    assert_same_score_dirs(ref, out)  # scores.csv, summary.json, ... byte for byte


def test_bench_on_local_cluster_matches_local_run(
    tmp_path: Path, sb: tuple[tuple[Path, Path], Path, Path]
) -> None:
    from tests.test_faults_score_bench import assert_same_bench_reports, bench_argv

    data, _, ref = sb
    out = tmp_path / "dask"
    assert main([*bench_argv(data, out), "--local-cluster", "2"]) == 0
    assert_same_bench_reports(ref, out)  # rows but model_s, summary.json, failures.csv


def test_score_runs_its_chunks_on_the_workers(
    tmp_path: Path, sb: tuple[tuple[Path, Path], Path, Path], cluster: Any
) -> None:
    from distributed import Client, get_task_stream

    from tests.test_faults_score_bench import SCORE_CHUNK, assert_same_score_dirs, score_argv

    data, ref, _ = sb
    out = tmp_path / "dask"
    with Client(cluster) as client, get_task_stream(client) as ts:
        with pytest.warns(UserWarning, match="not samples of split"):
            rc = main([*score_argv(data, out), "--scheduler", cluster.scheduler_address])
        assert rc == 0
    keys = [str(t["key"]) for t in ts.data]
    assert sum(k.startswith("_run_chunk-") for k in keys) == -(-16 // SCORE_CHUNK)  # 6 chunks
    assert_same_score_dirs(ref, out)


def _worker_adapters() -> list[str]:
    """The adapters built on this worker, by reference; ``isolated:`` when its model runs in a
    child process (bench's default: the key is ``("isolated", the reference's key, ...)``)."""
    from scdata.adapters.registry import worker_adapter_keys

    keys = worker_adapter_keys()
    return sorted(f"isolated:{k[1][0]}" if k[0] == "isolated" else k[0] for k in keys)


def test_bench_builds_adapters_on_the_workers(
    tmp_path: Path, sb: tuple[tuple[Path, Path], Path, Path], cluster: Any
) -> None:
    from distributed import Client, get_task_stream

    from scdata.adapters.registry import worker_adapter_keys
    from scdata.report.html import write_report
    from scdata.runs.bench import AdapterRef, BenchConfig, run_bench
    from tests.test_faults_score_bench import BENCH_SPLITS, assert_same_bench_reports

    data, _, ref = sb
    out = tmp_path / "dask"
    cfg = BenchConfig(splits=tuple(BENCH_SPLITS.split(",")), chunk_size=4, batch_size=2,
                      gallery=0, progress=False)  # fmt: skip
    refs = [AdapterRef.of("partial"), AdapterRef.of("oracle")]
    spec = ExecutorSpec(scheduler=cluster.scheduler_address)
    with Client(cluster) as client, get_task_stream(client) as ts:
        res = run_bench(refs, data[0], out, cfg, executor=spec)
        built = client.run(_worker_adapters)
    keys = [str(t["key"]) for t in ts.data]
    assert sum(k.startswith("_run_chunk_task-") for k in keys) == 10  # (16 + 4) / 4 x 2 models
    assert not worker_adapter_keys()  # this process built no model: it only collected
    want = {"isolated:oracle", "isolated:partial"}  # each model in a child of the worker
    for names in built.values():  # each worker built each model at most once, and kept it
        assert len(names) == len(set(names)) and set(names) <= want
    assert set().union(*built.values()) == want
    assert [r.adapter for r in res.runs] == ["partial", "partial", "oracle", "oracle"]
    write_report(res, figures=False)
    assert_same_bench_reports(ref, out)


def test_bench_refuses_adapter_objects_on_dask(
    tmp_path: Path, sb: tuple[tuple[Path, Path], Path, Path]
) -> None:
    from scdata.adapters.registry import load_adapter
    from scdata.runs.bench import BenchConfig, run_bench

    data, _, _ = sb
    with pytest.raises(ValueError, match=r"adapter 'partial': an adapter object .*AdapterRef"):
        run_bench([load_adapter("partial")], data[0], tmp_path / "o", BenchConfig(progress=False),
                  executor=ExecutorSpec(local_cluster=2))  # fmt: skip


def _install_chunk_killer(marker: str) -> str:
    """Runs in a worker: the first bench chunk anywhere kills this worker process after its
    timings file is written and while its rows CSV is half written (once per cluster)."""
    import os
    import pathlib
    import signal

    real_write = pathlib.Path.write_bytes  # scdata.jobs.atomic_write writes through it

    def write(self: Any, data: bytes) -> Any:
        if self.name.startswith(".chunk_") and ".csv.tmp-" in self.name:
            try:
                fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                return real_write(self, data)
            os.close(fd)
            real_write(self, data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)
        return real_write(self, data)

    pathlib.Path.write_bytes = write  # type: ignore[method-assign]
    return f"patched {os.getpid()}"


def test_bench_worker_killed_mid_chunk_is_rerun(
    tmp_path: Path, sb: tuple[tuple[Path, Path], Path, Path], cluster: Any
) -> None:
    from distributed import Client

    from tests.test_faults_score_bench import (
        assert_same_bench_reports,
        bench_argv,
        temporaries,
    )

    data, _, ref = sb
    out = tmp_path / "dask"
    marker = tmp_path / "killed-once"
    with Client(cluster) as client:
        pids_before = set(client.run(os.getpid).values())
        assert len(client.run(_install_chunk_killer, str(marker))) == 2
        rc = main([*bench_argv(data, out), "--scheduler", cluster.scheduler_address])
        pids_after = set(client.run(os.getpid).values())
    assert rc == 0
    assert marker.exists() and pids_after != pids_before  # a worker died mid-write, replaced
    assert_same_bench_reports(ref, out)  # its chunk was re-run; nothing half-written was read
    assert not temporaries(out)  # the dead worker's half-written temporary was removed
