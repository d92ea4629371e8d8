"""Render on Dask distributed: a 2-worker LocalCluster (loopback, started here) gives the same
shards as a local run, and a worker killed mid-write gets its object re-run with no corrupt
shard left. Runs in CI (marked ``slow``; needs the ``distributed`` extra)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from scdata.cli.main import main
from scdata.parallel import ExecutorSpec
from scdata.render.pipeline import render_objects, sources_from_paths
from scdata.shard import is_complete_shard
from tests.test_faults import CFG, assert_same_shard_dirs, no_temporaries, write_meshes

distributed = pytest.importorskip("distributed")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("dask_ref")
    meshes = write_meshes(base / "meshes", n=4)
    s = render_objects(sources_from_paths([meshes]), base / "ref", CFG, progress=False)
    assert len(s.done) == 4
    return meshes, base / "ref"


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
